"""Every verb that writes results defaults to ./reports/latest of the working directory (never rtbench's own
folder: from a wheel that is site-packages), and says so in its --help."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
FAKES = ROOT / "tests" / "harness"


def rtbench(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(FAKES), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=timeout)


@pytest.mark.parametrize("verb", ["compare", "sweep", "selftest", "stability", "bench", "render"])
def test_help_names_the_working_directory_as_the_default_output(verb: str, tmp_path: Path) -> None:
    p = rtbench(verb, "--help", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "of the working directory" in " ".join(p.stdout.split())


def test_compare_without_output_writes_into_the_working_directory(tmp_path: Path) -> None:
    """Run from a directory that is not the checkout, by canonical name, with fake engines: results.json lands in
    ./reports/latest there, and the checkout's reports/ gets nothing."""
    ours = ROOT / "reports" / "latest" / "results.json"
    before = ours.stat().st_mtime_ns if ours.exists() else None
    p = rtbench("compare", "hard-shadows", "--renderers", "reference,povray", "--size-scale", "0.1", "--repeat",
                "1", "--no-report", "--adapter=reference=fake_adapters:FakeReference",
                "--adapter=povray=fake_adapters:FakeExact", cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    doc = json.loads((tmp_path / "reports" / "latest" / "results.json").read_text())
    assert doc["scenes"]["hard-shadows"]["file"] == str(ROOT / "scenes" / "hard-shadows.toml")
    assert {r["renderer"]: r["status"] for r in doc["records"]} == {"reference": "reference", "povray": "pass"}
    assert (ours.stat().st_mtime_ns if ours.exists() else None) == before


def test_stability_parses_no_output_as_the_working_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import argparse

    from harness.commands import stability
    from harness.locations import default_output_dir

    parser = argparse.ArgumentParser()
    stability.add_arguments(parser)
    monkeypatch.chdir(tmp_path)
    assert parser.parse_args([]).output is None and default_output_dir() == tmp_path / "reports" / "latest"
