"""The pytest run of ``rtbench bench`` (harness/bench/gate.py ``pytest_command``, harness/bench/pytest_plugin.py):
it collects the installed cases by path with its own configuration, from any working directory, whatever
pytest options or plugins the caller's environment names; its options are checked."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from harness.bench import catalogue, gate


def _collect(tmp_path: Path, settings: gate.RunSettings, *extra: str) -> subprocess.CompletedProcess:
    cmd = [*gate.pytest_command(settings, tmp_path / "bench.json"), "--collect-only", *extra]
    return subprocess.run(cmd, cwd=gate.ROOT, capture_output=True, text=True, timeout=120, env=gate.pytest_env())


def test_the_cases_are_collected_by_path_with_their_marker_and_options(tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    # what a user's environment could add must not reach the benchmark run
    monkeypatch.setenv("PYTEST_ADDOPTS", "--no-such-option")
    monkeypatch.setenv("PYTEST_PLUGINS", "no_such_plugin")
    quick = _collect(tmp_path, gate.RunSettings(threads="1"))
    assert quick.returncode == 0, quick.stdout + quick.stderr
    collected = [line for line in quick.stdout.splitlines() if "::test_throughput[" in line]
    assert len(collected) == len(catalogue.benchmarks("quick")), quick.stdout
    assert all(line.endswith("-1]") for line in collected)
    full = _collect(tmp_path, gate.RunSettings(config="full"))
    assert full.returncode == 0, full.stdout + full.stderr
    assert full.stdout.count("::test_throughput[") == 2 * len(catalogue.benchmarks("full"))
    assert not (tmp_path / ".pytest_cache").exists()


def test_bad_options_are_usage_errors(tmp_path: Path) -> None:
    relative = _collect(tmp_path, gate.RunSettings(), "--rtbench-head-tree=some/tree")
    assert relative.returncode == 4 and "expected an absolute directory" in relative.stderr, relative.stderr
    threads = _collect(tmp_path, gate.RunSettings(threads="2"))
    assert threads.returncode == 4 and "--rtbench-threads" in threads.stderr, threads.stderr


def test_the_command_names_only_absolute_paths(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("RTBENCH_CACHE_DIR", "relative-cache")
    cmd = gate.pytest_command(gate.RunSettings(head_tree=Path("h"), base_tree=Path("b")), Path("out.json"))
    options = ("--benchmark-json=", "--rtbench-head-tree=", "--rtbench-base-tree=", "--rtbench-numba-cache=")
    paths = [a.split("=", 1)[1] for a in cmd if a.startswith(options)]
    assert len(paths) == 4 and all(Path(p).is_absolute() for p in paths), cmd
    assert f"--rtbench-numba-cache={tmp_path / 'relative-cache' / 'numba'}" in cmd
    assert gate.PYTEST_INI.is_file() and str(gate.PYTEST_INI) in cmd and str(gate.CASES) in cmd


def test_the_bench_run_does_not_inherit_an_enclosing_pytest_runs_variables(monkeypatch: pytest.MonkeyPatch) -> None:
    """Run from inside a pytest-xdist worker (the wheel and run-suite tests do), an inherited PYTEST_XDIST_WORKER
    made pytest-benchmark disable every benchmark and write no JSON."""
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw0")
    monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", "2")
    monkeypatch.setenv("PYTEST_CURRENT_TEST", "x.py::t (call)")
    monkeypatch.setenv("PYTEST_ADDOPTS", "-x")
    env = gate.pytest_env()
    assert not [k for k in env if k.startswith(("PYTEST_XDIST_", "PYTEST_CURRENT_TEST", "PYTEST_ADDOPTS"))]
    assert env["PYTEST_DISABLE_PLUGIN_AUTOLOAD"] == "1"
