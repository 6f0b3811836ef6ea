"""The pytest plugin of ``rtbench bench``: the ``bench`` marker and the ``ab`` fixture of :mod:`harness.bench.cases`.

``rtbench bench`` runs ``pytest -p harness.bench.pytest_plugin harness/bench/cases.py`` (see
:func:`harness.bench.gate.run_pytest`); pytest-benchmark, a plugin too, records the run. The benchmarks are
marked ``bench`` and are *skipped* unless ``RTBENCH_BENCH=1`` is set (``rtbench bench`` sets it).
``rtbench bench`` passes the rest of the run's settings in the environment:

    RTBENCH_BENCH_CONFIG      quick | full
    RTBENCH_BENCH_HEAD_TREE   the directory holding the head's ``reference_tracer`` (default: this checkout)
    RTBENCH_BENCH_BASE_TREE   the directory holding the base commit's ``reference_tracer`` (unset: no base)
    RTBENCH_BENCH_NUMBA_CACHE where materialised trees keep their numba caches
    RTBENCH_BENCH_PEERS       1: time Mitsuba (and POV-Ray for the frame) on the same work, as information
    RTBENCH_BENCH_THREADS     the thread configurations to run: "1,all" (default), "1" or "all"
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
#: the directory holding ``harness/`` and ``reference_tracer/`` (the default head tree)
ROOT = HERE.parents[1]
MARKER = "bench: a pytest-benchmark benchmark (run by rtbench bench)"


def pytest_configure(config: pytest.Config) -> None:
    """Register the ``bench`` marker (``--strict-markers`` runs need it declared)."""
    config.addinivalue_line("markers", MARKER)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip this package's benchmarks unless ``RTBENCH_BENCH=1`` (only items under harness/bench: the hook sees
    the whole session's items)."""
    if os.environ.get("RTBENCH_BENCH") == "1":
        return
    skip = pytest.mark.skip(reason="benchmark: run by `rtbench bench` (RTBENCH_BENCH=1)")
    for item in items:
        if item.get_closest_marker("bench") is not None and HERE in Path(str(item.path)).resolve().parents:
            item.add_marker(skip)


def bench_config() -> str:
    """The run's configuration, quick | full (``RTBENCH_BENCH_CONFIG``)."""
    value = os.environ.get("RTBENCH_BENCH_CONFIG", "quick")
    if value not in ("quick", "full"):
        raise ValueError(f"RTBENCH_BENCH_CONFIG: expected quick or full, got {value!r}")
    return value


@pytest.fixture(scope="session")
def ab() -> Iterator[object]:
    """The head/base/peer workers of this run (:class:`harness.bench.driver.ABSession`)."""
    from harness.bench import driver

    head = Path(os.environ.get("RTBENCH_BENCH_HEAD_TREE") or ROOT)
    base_raw = os.environ.get("RTBENCH_BENCH_BASE_TREE", "")
    session = driver.ABSession(bench_config(), head, Path(base_raw) if base_raw else None,
                               peers=os.environ.get("RTBENCH_BENCH_PEERS") == "1")
    try:
        yield session
    finally:
        session.close()
