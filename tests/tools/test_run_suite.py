"""The main job's own command lines (tools/run-suite), run as a newcomer runs them: from a copy of the repository,
with run-suite's relative ``--output``, every step on the tiny configuration (``RTBENCH_SUITE=tiny``).

Issue 25: on a fresh clone the self-test step scored 0 / 10 because a child process was handed a relative
path; the tests passed because they all gave absolute temporary paths. This test fails when any step of the
main job fails, so the README's test command catches a broken main job.

The copy holds the repository's files (tracked and untracked, not ignored) and a link to this checkout's
``.venv``: its ``rtbench`` is this checkout's code (an editable install), run with the copy as working
directory, which is what a relative path is relative to.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.slow, pytest.mark.povray, pytest.mark.mitsuba]


def _copy_repository(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, check=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    (dest / ".venv").symlink_to(ROOT / ".venv")


def test_the_main_job_on_the_tiny_configuration_passes_every_step_from_a_copy(tmp_path: Path) -> None:
    if not (ROOT / ".venv" / "bin" / "rtbench").exists():
        pytest.skip("no .venv: run tools/bootstrap.sh first")
    repo = tmp_path / "rtbench"
    _copy_repository(repo)
    out = "reports/tiny"  # relative, as run-suite's own default
    env = {**os.environ, "RTBENCH_SUITE": "tiny", "RTBENCH_OUTPUT": out, "RTBENCH_NO_BOOTSTRAP": "1"}
    proc = subprocess.run(["bash", "tools/run-suite"], cwd=repo, env=env, capture_output=True, text=True,
                          timeout=900)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-6000:]
    assert "rtbench suite: every step passed" in proc.stdout, log[-6000:]
    results = repo / out
    for name in ("results.json", "stability.json", "sweep.json", "selftest.json", "index.html"):
        assert (results / name).is_file(), f"{name} missing from {results}: {sorted(os.listdir(results))}"
    records = json.loads((results / "results.json").read_text())["records"]
    assert {r["scene"] for r in records} == {"hard-shadows", "glass-sphere"}
    assert all(r["status"] in ("pass", "reference", "warn") for r in records), \
        [(r["scene"], r["renderer"], r["status"], r.get("reason")) for r in records]
    selftest = json.loads((results / "selftest.json").read_text())
    assert selftest["mutants"] and all(m["caught"] for m in selftest["mutants"]), selftest["mutants"]
    assert all(c["ok"] for c in selftest["clean"]), selftest["clean"]
    # nothing beneath a child's own working directory: the selftest's runs are where the parent reads them
    assert not list(results.glob("selftest-runs/**/reports")), "a child wrote beneath its own cwd"


def test_a_failing_step_makes_the_main_job_fail(tmp_path: Path) -> None:
    """run-suite's verdict is every step's: a step that fails names itself and makes the exit code non-zero."""
    if not (ROOT / ".venv" / "bin" / "rtbench").exists():
        pytest.skip("no .venv: run tools/bootstrap.sh first")
    repo = tmp_path / "rtbench"
    _copy_repository(repo)
    # each later step given an option it does not have (a usage error, exit 2) stands for a step that fails
    script = (repo / "tools" / "run-suite").read_text()
    tiny = script[script.index('if [ "$SUITE" = tiny ]; then'):script.index("else")]
    broken = tiny
    for step in ("stability", "sweep", "bench", "selftest"):
        assert f"    {step}_args=(" in broken, step
        broken = broken.replace(f"    {step}_args=(", f"    {step}_args=(--no-such-option ")
    (repo / "tools" / "run-suite").write_text(script.replace(tiny, broken))
    env = {**os.environ, "RTBENCH_SUITE": "tiny", "RTBENCH_OUTPUT": "reports/tiny", "RTBENCH_NO_BOOTSTRAP": "1"}
    proc = subprocess.run(["bash", "tools/run-suite", "--renderers", "reference"], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "these steps reported a failure: stability sweep bench selftest" in proc.stdout, proc.stdout
