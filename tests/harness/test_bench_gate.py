"""The benchmark CI gate (harness/bench.py): unit tests of the comparison and baseline logic, and end to end:
the committed baseline passes a clean quick run and fails a deliberate 2× slowdown (RTBENCH_BENCH_SLOWDOWN=2).

The end-to-end tests run real benchmarks (marked ``slow``; they are part of ``pytest tests/``): the clean one
is the CI gate itself (``rtbench bench --quick --compare tests/bench/baseline.json``, < 2 min), the slowdown
one runs a subset of the quick configuration with every kernel doing its work twice.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from harness import bench

ROOT = Path(__file__).resolve().parents[2]
BASELINE = ROOT / "tests" / "bench" / "baseline.json"


def _run(figs: dict[str, float], engine: str = "reference") -> dict[str, Any]:
    return {"benchmarks": [{"name": n, "stats": {"min": 1e-3, "median": 1e-3},
                            "extra_info": {"engine": engine, "fraction_of_bound": v, "mrays_per_s": 100 * v}}
                           for n, v in figs.items()]}


def _baseline(values: dict[str, float], threshold: float = 0.2, gated: bool = True) -> dict[str, Any]:
    return {"schema": bench.BASELINE_SCHEMA, "schema_version": bench.BASELINE_VERSION, "config": "quick",
            "benchmarks": {n: {"figure": bench.GATED, "value": v, "threshold": threshold, "gated": gated}
                           for n, v in values.items()}}


def test_same_figures_pass() -> None:
    base = _baseline({"a": 0.5, "b": 0.1})
    rows = bench.compare(_run({"a": 0.5, "b": 0.1}), base)
    assert [r.status for r in rows] == ["ok", "ok"]
    assert not bench.gate_failed(rows)


def test_halved_figure_fails() -> None:
    rows = bench.compare(_run({"a": 0.25, "b": 0.1}), _baseline({"a": 0.5, "b": 0.1}))
    status = {r.name: r.status for r in rows}
    assert status == {"a": "regressed", "b": "ok"}
    assert bench.gate_failed(rows)


def test_threshold_edge() -> None:
    base = _baseline({"a": 1.0}, threshold=0.2)
    assert not bench.gate_failed(bench.compare(_run({"a": 0.81}), base))
    assert bench.gate_failed(bench.compare(_run({"a": 0.79}), base))
    assert bench.compare(_run({"a": 1.3}), base)[0].status == "improved"


def test_missing_fails_unless_partial_or_ungated() -> None:
    base = _baseline({"a": 0.5, "b": 0.1})
    assert bench.gate_failed(bench.compare(_run({"a": 0.5}), base))
    assert not bench.gate_failed(bench.compare(_run({"a": 0.5}), base, partial=True))
    assert not bench.gate_failed(bench.compare(_run({"a": 0.01}), _baseline({"a": 0.5}, gated=False)))


def test_peers_are_never_gated() -> None:
    rows = bench.compare(_run({"m": 0.01}, engine="mitsuba"), _baseline({}))
    assert rows == []


def test_baseline_threshold_from_noise() -> None:
    runs = [_run({"a": v}) for v in (1.0, 0.98, 1.02, 0.97, 1.01, 0.99, 1.0, 1.03, 0.96, 1.0)]
    base = bench.make_baseline(runs, quick=True)
    entry = base["benchmarks"]["a"]
    assert entry["value"] == pytest.approx(1.0)
    assert entry["threshold"] == pytest.approx(bench.FLOOR)  # small noise → the floor
    assert entry["gated"]
    noisy = bench.make_baseline([_run({"a": v}) for v in (1.0, 0.6, 1.4, 0.7, 1.3)], quick=True)
    assert noisy["benchmarks"]["a"]["threshold"] > bench.MAX_THRESHOLD
    assert not noisy["benchmarks"]["a"]["gated"]


def test_least_noisy_figure_is_gated_with_fallback() -> None:
    def run(frac: float, mi: float | None) -> dict[str, Any]:
        info: dict[str, Any] = {"engine": "reference", "fraction_of_bound": frac}
        if mi is not None:
            info["ratio_to_mitsuba"] = mi
        return {"benchmarks": [{"name": "a", "stats": {}, "extra_info": info}]}

    fracs = (0.5, 0.3, 0.45, 0.6, 0.35, 0.5, 0.55, 0.4, 0.5, 0.3)  # noisy
    mis = (2.0, 2.02, 1.98, 2.01, 1.99, 2.0, 2.03, 1.97, 2.0, 2.01)  # steady
    base = bench.make_baseline([run(f, m) for f, m in zip(fracs, mis, strict=True)], quick=True)
    entry = base["benchmarks"]["a"]
    assert entry["figure"] == "ratio_to_mitsuba" and entry["gated"]
    assert entry["figures"]["fraction_of_bound"]["threshold"] > entry["threshold"]
    # a 2× slowdown halves every ratio
    (row,) = bench.compare(run(0.25, 1.0), base)
    assert row.status == "regressed" and row.figure == "ratio_to_mitsuba"
    # without Mitsuba the gate falls back to the next figure (here too noisy to gate: reported, not failed)
    (row,) = bench.compare(run(0.25, None), base)
    assert row.figure == "fraction_of_bound" and row.status == "ungated"


def test_consensus_vetoes_a_single_yardstick_hiccup() -> None:
    base = {"schema": bench.BASELINE_SCHEMA, "schema_version": 1, "config": "quick", "benchmarks": {"a": {
        "figure": "ratio_to_mitsuba", "value": 1.0, "threshold": 0.1, "gated": True,
        "figures": {"ratio_to_mitsuba": {"value": 1.0, "threshold": 0.1},
                    "ratio_to_compute": {"value": 2.0, "threshold": 0.12},
                    "fraction_of_bound": {"value": 0.3, "threshold": 0.2},
                    "noisy": {"value": 1.0, "threshold": 0.9}}}}}

    def run(mi: float, comp: float, frac: float) -> dict[str, Any]:
        return {"benchmarks": [{"name": "a", "stats": {}, "extra_info": {
            "engine": "reference", "ratio_to_mitsuba": mi, "ratio_to_compute": comp, "fraction_of_bound": frac,
            "noisy": 0.01}}]}

    # the copy was slowed by memory traffic: the compute ratios fell, the bound ratio rose → no regression
    (row,) = bench.compare(run(0.4, 0.74, 0.42), base)
    assert row.status == "ok" and set(row.confirmations) == {"ratio_to_mitsuba", "ratio_to_compute",
                                                             "fraction_of_bound"}
    # a 2× slowdown: every ratio halves (the ungateable "noisy" figure is ignored) → regressed
    (row,) = bench.compare(run(0.5, 1.0, 0.15), base)
    assert row.status == "regressed" and row.figure == "ratio_to_mitsuba" and row.change == pytest.approx(-0.5)


def test_committed_baseline_is_valid() -> None:
    base = bench.load_baseline(BASELINE)
    assert base["config"] == "quick"
    gated = {n: e for n, e in base["benchmarks"].items() if e["gated"]}
    assert gated, "the committed baseline gates nothing"
    for name, entry in gated.items():
        # a gated threshold must let a 2× slowdown (−50 %) through as a failure, with margin
        assert bench.FLOOR <= entry["threshold"] <= bench.MAX_THRESHOLD < 0.5, name


def test_slowdown_env_is_validated(monkeypatch: pytest.MonkeyPatch) -> None:
    sys.path.insert(0, str(ROOT / "tests" / "bench"))
    import benchkit

    monkeypatch.setenv("RTBENCH_BENCH_SLOWDOWN", "2")
    assert benchkit.slowdown() == 2
    monkeypatch.setenv("RTBENCH_BENCH_SLOWDOWN", "0")
    with pytest.raises(ValueError):
        benchkit.slowdown()


def _rtbench(args: list[str], env: dict[str, str], tmp_path: Path) -> tuple[int, dict[str, Any], str]:
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "bench", *args, "--json", str(out),
                           "--output", str(tmp_path / "report")],
                          cwd=ROOT, capture_output=True, text=True, env={**os.environ, **env}, timeout=600)
    data = json.loads(out.read_text()) if out.is_file() else {}
    return proc.returncode, data, proc.stdout + proc.stderr


#: the subset the slowdown test runs: one float32 sphere kernel, the triangle and the 1 000-sphere BVH
SLOWDOWN_SUBSET = "robust and float32 or triangle or reference and 1000"


@pytest.mark.slow
def test_gate_fails_on_2x_slowdown(tmp_path: Path) -> None:
    """End to end: every kernel under test does its work twice → the gate must fail (exit 1) on each one."""
    rc, data, log = _rtbench(["--quick", "--compare", str(BASELINE), "-k", SLOWDOWN_SUBSET],
                             {"RTBENCH_BENCH_SLOWDOWN": "2"}, tmp_path)
    assert rc == 1, log
    rows = {r["name"]: r for r in data["rtbench"]["comparison"]["rows"]}
    ran = [n for n, r in rows.items() if r["current"] is not None and r["status"] != "ungated"]
    assert len(ran) >= 3, log
    for name in ran:
        assert rows[name]["status"] == "regressed", (name, rows[name], log)
        assert rows[name]["change"] < -rows[name]["threshold"]


@pytest.mark.slow
def test_gate_passes_clean_quick_run(tmp_path: Path) -> None:
    """The CI gate: ``rtbench bench --quick --compare tests/bench/baseline.json`` on a clean tree passes."""
    rc, data, log = _rtbench(["--quick", "--compare", str(BASELINE)], {}, tmp_path)
    assert rc == 0, log
    assert not data["rtbench"]["comparison"]["failed"]
    for b in data["benchmarks"]:
        assert {"mrays_per_s", "fraction_of_bound"} <= set(b["extra_info"]), b["name"]
