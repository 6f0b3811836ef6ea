"""Session-wide hooks of the test suite."""

from __future__ import annotations

import os
import time

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    """``--phase``: ``tools/run-tests`` runs the suite in two phases. ``parallel`` (on pytest-xdist workers, one
    per core) deselects the tests marked ``timing`` (a same-run A/B timing would measure the other worker's
    load); ``serial`` runs only them, alone on the machine. Without it: every test. An option, not an
    environment variable, so the pytest that ``rtbench bench`` runs inside a test does not inherit it."""
    parser.addoption("--phase", choices=("all", "parallel", "serial"), default="all",
                     help="rtbench: which tests of tools/run-tests' two phases to run (default: all)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Keep the items of this ``--phase``; the others are deselected, not skipped."""
    phase = config.getoption("--phase")
    if phase == "all":
        return
    keep, dropped = [], []
    for item in items:
        (keep if (item.get_closest_marker("timing") is not None) == (phase == "serial") else dropped).append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = keep


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """Under ``tools/run-tests``: the throughput gate's share of the whole test command's wall time."""
    gate = os.environ.get("RTBENCH_GATE_SECONDS")
    start = os.environ.get("RTBENCH_TESTS_START")
    if not gate or not start or terminalreporter.config.getoption("--phase") == "parallel":
        return
    total = max(1.0, time.time() - float(start))
    verdict = "passed" if os.environ.get("RTBENCH_GATE_EXIT") == "0" else "FAILED"
    terminalreporter.write_line(f"throughput gate ({verdict}): {float(gate):.0f} s of the test command's "
                                f"{total:.0f} s so far ({float(gate) / total:.0%})")
