"""Session-wide hooks of the test suite."""

from __future__ import annotations

import os
import time

import pytest


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """Under ``tools/run-tests``: the throughput gate's share of the whole test command's wall time."""
    gate = os.environ.get("RTBENCH_GATE_SECONDS")
    start = os.environ.get("RTBENCH_TESTS_START")
    if not gate or not start:
        return
    total = max(1.0, time.time() - float(start))
    verdict = "passed" if os.environ.get("RTBENCH_GATE_EXIT") == "0" else "FAILED"
    terminalreporter.write_line(f"throughput gate ({verdict}): {float(gate):.0f} s of the test command's "
                                f"{total:.0f} s so far ({float(gate) / total:.0%})")
