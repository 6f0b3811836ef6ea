"""The two phases of ``tools/run-tests`` (``--phase``, tests/conftest.py): together they run every test once."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GATE_TESTS = "tests/harness/bench/test_gate.py"


def _collected(*args: str) -> set[str]:
    proc = subprocess.run([sys.executable, "-m", "pytest", GATE_TESTS, "--collect-only", "-q", "-p",
                           "no:cacheprovider", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return {line for line in proc.stdout.splitlines() if "::" in line}


def test_the_phases_split_the_suite_on_the_timing_marker() -> None:
    every = _collected()
    parallel = _collected("--phase", "parallel")
    serial = _collected("--phase", "serial")
    assert serial and parallel
    assert parallel | serial == every and not parallel & serial
    assert all("test_gate_catches" in t for t in serial)  # the same-run A/B proofs run alone
    assert not any("test_gate_catches" in t for t in parallel)


def test_the_phase_option_rejects_unknown_values() -> None:
    proc = subprocess.run([sys.executable, "-m", "pytest", GATE_TESTS, "--collect-only", "-q", "--phase", "x"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "--phase" in proc.stderr
