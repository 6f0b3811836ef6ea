"""A worker that dies is handled the same way in compare, sweep and stability (they share one scheduler):
the cell whose render kills the worker — and only that one — is an ``error`` saying the worker died, the run
goes on, and what finished is on disk. The reference tracer is the real one (numba, a small image); the dying
engine is ``fake_adapters.FakeCrashOn`` standing in for POV-Ray, killing its worker (os._exit or SIGKILL) on
the scenes whose name contains ``$RTBENCH_TEST_CRASH_ON``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(HERE.parent))  # fake_adapters (spawned workers inherit sys.path)

from harness.run.scheduler import DIED  # noqa: E402

pytest.importorskip("reference_tracer")
F = "fake_adapters:"
SCENES = [ROOT / "scenes" / "hard-shadows.toml", ROOT / "scenes" / "ambient-diffuse.toml"]


@pytest.fixture(params=["exit", "kill"])
def crash_on_ambient(request, monkeypatch) -> str:
    monkeypatch.setenv("RTBENCH_TEST_CRASH_ON", "ambient")
    monkeypatch.setenv("RTBENCH_TEST_CRASH_HOW", request.param)
    return request.param


def test_compare(tmp_path: Path, crash_on_ambient: str) -> None:
    from harness.suite import Suite, SuiteOptions, exit_code

    opts = SuiteOptions(outdir=tmp_path, renderers=["reference", "povray"], repeat=1, jobs=2, size_scale=0.1,
                        adapters={"povray": F + "FakeCrashOn"})
    doc = Suite(opts).run(SCENES)
    by = {(r["scene"], r["renderer"]): r for r in doc["records"]}
    assert by[("ambient-diffuse", "povray")]["status"] == "error"
    assert by[("ambient-diffuse", "povray")]["reason"] == DIED
    assert by[("ambient-diffuse", "reference")]["status"] == "reference"
    assert by[("hard-shadows", "reference")]["status"] == "reference"
    assert by[("hard-shadows", "povray")]["status"] in ("pass", "warn", "fail")  # judged, not lost
    assert exit_code(doc) == 1
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert len(on_disk["records"]) == 4 and on_disk["suite"]["complete"]


def test_sweep(tmp_path: Path, crash_on_ambient: str) -> None:
    from harness.sweep import Sweep, SweepOptions, load_scenes

    opts = SweepOptions(outdir=tmp_path, renderers=["reference", "povray"], repeat=1, jobs=2, size_scale=0.1,
                        budget_s=None, physical_truth_spp=4, one_at_a_time=False,
                        adapters={"povray": F + "FakeCrashOn", "mitsuba-physical": F + "FakeNoisy"})
    doc = Sweep(opts).run(load_scenes(SCENES, 0.1))
    povray = {name: c for name, s in doc["scenes"].items() for c in s["cells"] if c["renderer"] == "povray"}
    assert povray["ambient-diffuse"]["status"] == "error" and povray["ambient-diffuse"]["reason"] == DIED
    assert povray["hard-shadows"]["status"] == "ok"
    reference = [c for s in doc["scenes"].values() for c in s["cells"] if c["renderer"] == "reference"]
    assert reference and all(c["status"] == "ok" for c in reference)
    assert json.loads((tmp_path / "sweep.json").read_text())["schema"] == "rtbench.sweep"


def test_stability(tmp_path: Path, crash_on_ambient: str, monkeypatch) -> None:
    """A variant's cases go to one worker as one task; when one case kills it, only that case is lost."""
    from harness.stability.runner import Variant, run_stability

    monkeypatch.setenv("RTBENCH_TEST_CRASH_ON", "stab-scale-1ep0")
    variants = [Variant("reference", "float64/robust/scale-aware", "float64", "robust", "scale-aware"),
                Variant("povray")]
    doc = run_stability(tmp_path, ["reference", "povray"], quick=True, jobs=2, executor="local",
                        variants=variants, write_images=False, adapters={"povray": F + "FakeCrashOn"})
    pov = {r["case"]: r for r in doc["results"] if r["engine"] == "povray"}
    assert pov["scale-1e+00"]["status"] == "error" and DIED in pov["scale-1e+00"]["reason"]
    assert [c for c, r in pov.items() if r["status"] == "error"] == ["scale-1e+00"]
    ref = [r for r in doc["results"] if r["engine"] == "reference"]
    assert ref and all(r["status"] == "pass" for r in ref), [(r["case"], r["reason"]) for r in ref
                                                             if r["status"] != "pass"]
    assert json.loads((tmp_path / "stability.json").read_text())["results"]


STABILITY_SCRIPT = """
import json, sys
sys.path.insert(0, {here!r})
from harness.stability.runner import Variant, run_stability
if __name__ == "__main__":  # the pool's spawned workers import this file
    doc = run_stability({out!r}, ["povray", "mitsuba"], quick=True, jobs=2, executor="local", write_images=False,
                        variants=[Variant("povray"), Variant("mitsuba")],
                        adapters={{"povray": "fake_adapters:FakeExact", "mitsuba": "fake_adapters:{slow}"}})
    print(json.dumps(doc["provenance"]["cache"]))
"""


def test_an_interrupted_stability_run_keeps_its_finished_variants(tmp_path: Path) -> None:
    """SIGKILL while one variant still renders: the finished variant's renders are in OUT/.cache (complete
    entries only), and the rerun renders only the variant that was cut off."""
    import os
    import signal
    import subprocess
    import time

    out = tmp_path / "out"
    script = tmp_path / "run.py"
    script.write_text(STABILITY_SCRIPT.format(here=str(HERE.parent), out=str(out), slow="FakeSlow"))
    p = subprocess.Popen([sys.executable, str(script)], start_new_session=True, stdout=subprocess.PIPE)
    render = out / ".cache" / "render"

    def complete() -> int:
        return sum((d / "meta.json").is_file() for d in render.iterdir()) if render.is_dir() else 0

    from harness.stability.cases import select

    n = len(select(quick=True))  # the fast variant's quick cases (every one is rendered)
    deadline = time.time() + 90
    while time.time() < deadline and complete() < n:
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=30)
    assert complete() == n
    assert not (out / "stability.json").exists()
    script.write_text(STABILITY_SCRIPT.format(here=str(HERE.parent), out=str(out), slow="FakeExact"))
    done = subprocess.run([sys.executable, str(script)], check=True, timeout=180, capture_output=True, text=True)
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {"rendered": n, "reused": n}
    assert len(json.loads((out / "stability.json").read_text())["results"]) == 2 * n
