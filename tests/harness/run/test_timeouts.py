"""A render that outlasts its timeout is an ``error`` naming the timeout for that scene only, and the run goes
on — in compare, sweep and stability alike (one cell path: harness.run.cell's SIGALRM backstop in the worker,
the scheduler's watchdog behind it). The slow engine is ``fake_adapters.FakeSlowOn`` standing in for POV-Ray
(it sleeps on the scenes whose name contains ``$RTBENCH_TEST_SLOW_ON``); the reference is a fake too."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(HERE.parent))  # fake_adapters (spawned workers inherit sys.path)

F = "fake_adapters:"
SCENES = [ROOT / "scenes" / "hard-shadows.toml", ROOT / "scenes" / "ambient-diffuse.toml"]
FAKES = {"reference": F + "FakeReference", "povray": F + "FakeSlowOn", "mitsuba-physical": F + "FakeNoisy"}


def test_compare(tmp_path: Path, monkeypatch) -> None:
    from harness.suite import Suite, SuiteOptions

    monkeypatch.setenv("RTBENCH_TEST_SLOW_ON", "ambient")
    opts = SuiteOptions(outdir=tmp_path, renderers=["reference", "povray"], repeat=1, size_scale=0.1,
                        timeout_s=0.3, adapters=FAKES)
    by = {(r["scene"], r["renderer"]): r for r in Suite(opts).run(SCENES)["records"]}
    assert by[("ambient-diffuse", "povray")]["status"] == "error"
    assert by[("ambient-diffuse", "povray")]["reason"] == "timed out after 0.3 s"
    assert by[("hard-shadows", "povray")]["status"] == "pass"


def test_sweep(tmp_path: Path, monkeypatch) -> None:
    from harness.sweep import Sweep, SweepOptions, load_scenes

    monkeypatch.setenv("RTBENCH_TEST_SLOW_ON", "ambient")
    opts = SweepOptions(outdir=tmp_path, renderers=["reference", "povray"], repeat=1, size_scale=0.1,
                        timeout_s=0.3, budget_s=None, physical_truth_spp=4, one_at_a_time=False, adapters=FAKES)
    doc = Sweep(opts).run(load_scenes(SCENES, 0.1))
    povray = {name: c for name, s in doc["scenes"].items() for c in s["cells"] if c["renderer"] == "povray"}
    assert povray["ambient-diffuse"]["status"] == "error"
    assert povray["ambient-diffuse"]["reason"] == "timed out after 0.3 s"
    assert povray["hard-shadows"]["status"] == "ok"


def test_stability(tmp_path: Path, monkeypatch) -> None:
    import harness.stability.runner as runner
    from harness.stability.runner import Variant, run_stability

    monkeypatch.setenv("RTBENCH_TEST_SLOW_ON", "stab-scale-1ep0")
    monkeypatch.setattr(runner, "RENDER_TIMEOUT_S", 0.3)
    doc = run_stability(tmp_path, ["povray"], quick=True, executor="local", variants=[Variant("povray")],
                        write_images=False, adapters={"povray": F + "FakeSlowOn"})
    res = {r["case"]: r for r in doc["results"]}
    assert res["scale-1e+00"]["status"] == "error"
    assert res["scale-1e+00"]["reason"] == "RenderError: timed out after 0.3 s"
    assert [c for c, r in res.items() if r["status"] == "error"] == ["scale-1e+00"]
