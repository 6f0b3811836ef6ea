"""The pytest plugin of ``rtbench bench``: the ``bench`` marker, the run's options and the ``ab`` fixture.

``rtbench bench`` runs pytest-benchmark on the benchmark cases of this package, by path, with this plugin and
pytest-benchmark's named on the command line (:func:`harness.bench.gate.run_pytest`)::

    python -m pytest <harness/bench>/cases.py -c <harness/bench>/pytest.ini -p pytest_benchmark.plugin
           -p harness.bench.pytest_plugin -m bench --rtbench-config quick --rtbench-head-tree DIR ...

so the run needs no repository and no ``tests/`` folder, and depends on no configuration around the installed
package (``pytest.ini`` beside this file is the whole configuration; plugin autoload is off). The plugin
registers everything the cases rely on: the ``bench`` marker (the cases are marked with it and selected by
``-m bench``; ``--strict-markers`` needs it declared) and the run's options:

    --rtbench-config quick|full     the configuration (sizes, rounds; quick is the CI gate's)
    --rtbench-head-tree DIR         the directory holding the head's ``reference_tracer`` (default: the one
                                    beside this ``harness``: the checkout, or site-packages of an install)
    --rtbench-base-tree DIR         the directory holding the base commit's ``reference_tracer`` (none: no base)
    --rtbench-numba-cache DIR       where materialised trees keep their numba caches (``DIR/<tree id>``)
    --rtbench-peers                 also time the registry's benchmark peers on the same work (information)
    --rtbench-threads 1,all|1|all   the thread configurations to run

Directories must be absolute (the workers run in another directory); a relative one is a usage error.

pytest-benchmark's ``commit_info`` is rtbench's own (:func:`pytest_benchmark_generate_commit_info`): the
commit of the checkout this ``harness`` runs from, none for an installed rtbench — never the commit of some
repository that happens to hold the working directory or the virtual environment.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

#: the directory holding ``harness/`` and ``reference_tracer/`` (the default head tree)
ROOT = Path(__file__).resolve().parents[2]
MARKER = "bench: a throughput benchmark of rtbench bench (harness/bench/cases.py, timed by pytest-benchmark)"
CONFIGS = ("quick", "full")
THREAD_CONFIGS = ("1", "all")


@dataclass(frozen=True)
class Settings:
    """One run's options (module docstring): ``threads`` the thread configurations in order, e.g. ("1", "all")."""

    config: str
    head_tree: Path
    base_tree: Path | None
    numba_cache: Path | None
    peers: bool
    threads: tuple[str, ...]


SETTINGS = pytest.StashKey[Settings]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("rtbench", "rtbench bench (harness.bench.pytest_plugin)")
    group.addoption("--rtbench-config", choices=CONFIGS, default="quick",
                    help="the benchmark configuration: quick (the CI gate's) or full (the targets')")
    group.addoption("--rtbench-head-tree", metavar="DIR", default=None,
                    help="the directory holding the head's reference_tracer (default: the one beside harness)")
    group.addoption("--rtbench-base-tree", metavar="DIR", default=None,
                    help="the directory holding the baseline commit's reference_tracer (default: no base)")
    group.addoption("--rtbench-numba-cache", metavar="DIR", default=None,
                    help="the numba caches of materialised trees (DIR/<tree id>)")
    group.addoption("--rtbench-peers", action="store_true", default=False,
                    help="also time the registry's benchmark peers on the same work (information)")
    group.addoption("--rtbench-threads", default="1,all", metavar="1,all|1|all",
                    help="the thread configurations: one thread (CPU time) and/or all cores (wall clock)")


def _directory(config: pytest.Config, option: str) -> Path | None:
    raw = config.getoption(option)
    if not raw:
        return None
    path = Path(raw)
    if not path.is_absolute():
        raise pytest.UsageError(f"--{option.replace('_', '-')} {raw}: expected an absolute directory (the bench "
                                "workers run in another working directory)")
    return path


def _threads(raw: str) -> tuple[str, ...]:
    configs = tuple(c.strip() for c in raw.split(",") if c.strip())
    if not configs or any(c not in THREAD_CONFIGS for c in configs):
        raise pytest.UsageError(f"--rtbench-threads: expected '1', 'all' or '1,all', got {raw!r}")
    return configs


def pytest_configure(config: pytest.Config) -> None:
    """Register the ``bench`` marker and read the options into :class:`Settings` (:func:`settings`)."""
    config.addinivalue_line("markers", MARKER)
    config.stash[SETTINGS] = Settings(
        config=config.getoption("rtbench_config"),
        head_tree=_directory(config, "rtbench_head_tree") or ROOT,
        base_tree=_directory(config, "rtbench_base_tree"),
        numba_cache=_directory(config, "rtbench_numba_cache"),
        peers=bool(config.getoption("rtbench_peers")),
        threads=_threads(config.getoption("rtbench_threads")))


def settings(config: pytest.Config) -> Settings:
    """This run's :class:`Settings` (for ``pytest_generate_tests`` of the cases)."""
    return config.stash[SETTINGS]


@pytest.hookimpl(tryfirst=True, optionalhook=True)
def pytest_benchmark_generate_commit_info(config: pytest.Config) -> dict[str, object]:
    """rtbench's version and the commit of the checkout it runs from (``id`` None for an installed rtbench: no
    git is run then); ``dirty``: ``reference_tracer/`` differs from that commit
    (:func:`harness.bench.ref.head_commit`)."""
    from harness import __version__
    from harness.bench.ref import head_commit

    commit, dirty = head_commit(ROOT)
    return {"id": commit, "dirty": dirty, "project": "rtbench", "rtbench_version": __version__, "branch": None,
            "time": None, "author_time": None}


@pytest.fixture(scope="session")
def bench_settings(request: pytest.FixtureRequest) -> Settings:
    """This run's :class:`Settings`."""
    return settings(request.config)


@pytest.fixture(scope="session")
def ab(bench_settings: Settings) -> Iterator[object]:
    """The head/base/peer workers of this run (:class:`harness.bench.driver.ABSession`)."""
    from harness.bench import driver

    s = bench_settings
    session = driver.ABSession(s.config, s.head_tree, s.base_tree, peers=s.peers, numba_cache=s.numba_cache)
    try:
        yield session
    finally:
        session.close()
