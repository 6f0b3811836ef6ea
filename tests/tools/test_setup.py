"""The README's two set-up commands: tools/bootstrap.sh is idempotent, names what it cannot install, and
tools/run-suite runs the suite and writes the report (here reduced: reference only, 1/10 size)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _run(cmd: list[str], env: dict[str, str] | None = None, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def test_bootstrap_twice_does_nothing_the_second_time() -> None:
    first = _run(["bash", "tools/bootstrap.sh"])
    assert first.returncode == 0, first.stdout + first.stderr
    second = _run(["bash", "tools/bootstrap.sh"])
    assert second.returncode == 0, second.stdout + second.stderr
    assert "nothing to do" in second.stdout
    assert (ROOT / ".venv" / "bin" / "rtbench").exists()


def test_bootstrap_names_what_it_cannot_install(tmp_path: Path) -> None:
    fake = tmp_path / "bin"
    fake.mkdir()
    # every package looks missing and apt-get refuses: each one gets its own line with the fixing command
    (fake / "dpkg-query").write_text("#!/bin/sh\nexit 1\n")
    (fake / "apt-get").write_text("#!/bin/sh\necho 'E: refused' >&2\nexit 100\n")
    for f in fake.iterdir():
        f.chmod(0o755)
    proc = _run(["bash", "tools/bootstrap.sh"], env={"PATH": f"{fake}:{os.environ['PATH']}"})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for pkg in ("povray", "libllvm19", "chromium", "chromium-driver"):
        assert f"could not install {pkg} with apt-get; fix: sudo apt-get install -y {pkg}" in proc.stdout


def test_run_suite_writes_results_and_report_and_reruns_from_cache(tmp_path: Path) -> None:
    out = tmp_path / "suite"
    args = ["bash", "tools/run-suite", "--renderers", "reference", "--size-scale", "0.1", "--repeat", "1",
            "--output", str(out)]
    env = {"RTBENCH_SUITE": "compare"}
    first = _run(args, env=env)
    assert first.returncode == 0, first.stdout + first.stderr
    results = json.loads((out / "results.json").read_text())
    scenes = {p.stem for p in (ROOT / "scenes").glob("*.toml")}
    assert {r["scene"] for r in results["records"]} == scenes
    assert (out / "index.html").is_file()
    second = _run(args, env=env)
    assert second.returncode == 0, second.stdout + second.stderr
    again = json.loads((out / "results.json").read_text())
    assert all(r["cache"]["reused"] for r in again["records"])
