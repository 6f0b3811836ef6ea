"""``rtbench compare`` end to end through the CLI: usage errors (exit 2), a run with fake engines (files,
table, exit codes), a bad scene file, and, with the real engines, a missing binary, a parse error and a
timeout."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
FAKES = ROOT / "tests" / "harness"
SCENE = ROOT / "scenes" / "hard-shadows.toml"
FAKE_REF = "--adapter=reference=fake_adapters:FakeReference"


def rtbench(*args: str, env: dict[str, str] | None = None,
            timeout: float = 300) -> subprocess.CompletedProcess:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(FAKES), e.get("PYTHONPATH", "")])
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "harness.cli", "compare", *args], capture_output=True,
                          text=True, env=e, timeout=timeout, cwd=ROOT)


@pytest.mark.parametrize("args", [["--renderers", "nope"], ["--repeat", "0"], ["--timeout", "-1"],
                                  ["--executor", "carrier-pigeon"], ["does-not-exist.toml"],
                                  ["--size-scale", "0"], ["--adapter", "x"]])
def test_usage_errors_exit_2(args):
    p = rtbench(*args, "--no-report")
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr


def test_run_with_fake_engines(tmp_path):
    out = tmp_path / "out"
    p = rtbench(str(SCENE), "--renderers", "reference,povray,mitsuba", "--output", str(out), "--size-scale",
                "0.1", "--repeat", "1", FAKE_REF, "--adapter=povray=fake_adapters:FakeExact",
                "--adapter=mitsuba=fake_adapters:FakeSpecularBias", "--no-report")
    assert p.returncode == 1, p.stdout + p.stderr  # the biased engine fails
    assert "hard-shadows" in p.stdout and "fail" in p.stdout and "results:" in p.stdout
    doc = json.loads((out / "results.json").read_text())
    assert {r["renderer"]: r["status"] for r in doc["records"]} == {"reference": "reference", "povray": "pass",
                                                                    "mitsuba": "fail"}
    assert "1 pass · 1 fail  |" in p.stdout  # judged cells only: the reference row is not counted
    assert (f"reproduce: rtbench compare {SCENE} --renderers mitsuba --force --size-scale 0.1 --adapter "
            "reference=fake_adapters:FakeReference --adapter mitsuba=fake_adapters:FakeSpecularBias") in p.stdout
    assert "worst pixel: (" in p.stdout
    assert doc["provenance"]["command"].startswith("rtbench compare")
    assert (out / "results.csv").exists()
    # warm rerun with the passing engines only: exit 0, all reused
    p = rtbench(str(SCENE), "--renderers", "reference,povray", "--output", str(out), "--size-scale", "0.1",
                "--repeat", "1", FAKE_REF, "--adapter=povray=fake_adapters:FakeExact")
    assert p.returncode == 0, p.stdout + p.stderr
    doc = json.loads((out / "results.json").read_text())
    assert all(r["cache"]["reused"] for r in doc["records"])
    assert "report:" in p.stdout


def test_bad_scene_file_exit_2_and_rest_runs(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scene]\nname = 'bad'\n[camera]\nfov = 400\n")
    out = tmp_path / "out"
    p = rtbench(str(bad), str(SCENE), "--renderers", "reference", "--output", str(out), "--size-scale", "0.1",
                "--repeat", "1", FAKE_REF, "--no-report")
    assert p.returncode == 2
    assert f"{bad}: camera.fov" in p.stderr
    doc = json.loads((out / "results.json").read_text())
    assert [r["status"] for r in doc["records"] if r["scene"] == "hard-shadows"] == ["reference"]


def _have_reference() -> bool:
    return (ROOT / "harness" / "engines" / "reference" / "adapter.py").exists()


needs_reference = pytest.mark.skipif(not _have_reference(),
                                     reason="harness/engines/reference/adapter.py not written yet")


@pytest.mark.povray
@needs_reference
def test_real_povray_missing_binary_is_skipped(tmp_path):
    p = rtbench(str(SCENE), "--renderers", "reference,povray", "--output", str(tmp_path),
                "--size-scale", "0.1",
                "--repeat", "1", "--no-report", env={"PATH": str(Path(sys.executable).parent)})
    doc = json.loads((tmp_path / "results.json").read_text())
    pov = [r for r in doc["records"] if r["renderer"] == "povray"][0]
    assert pov["status"] == "skipped" and "install" in pov["reason"], pov["reason"]
    ref = [r for r in doc["records"] if r["renderer"] == "reference"][0]
    assert ref["status"] == "reference"
    assert p.returncode == 0


@pytest.mark.povray
@needs_reference
@pytest.mark.skipif(shutil.which("povray") is None, reason="povray not installed")
def test_real_povray_timeout_is_error(tmp_path):
    p = rtbench(str(SCENE), "--renderers", "reference,povray", "--output", str(tmp_path),
                "--size-scale", "0.1",
                "--repeat", "1", "--timeout", "0.01", "--no-report")
    doc = json.loads((tmp_path / "results.json").read_text())
    pov = [r for r in doc["records"] if r["renderer"] == "povray"][0]
    assert pov["status"] == "error" and "timed out" in pov["reason"], pov["reason"]
    assert p.returncode == 1
