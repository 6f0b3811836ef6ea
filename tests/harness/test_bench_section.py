"""The report's throughput section (harness/report/sections/bench.py): table, targets, gate and scaling plot
from a bench.json registered in results.json "sections"."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from harness import bench
from harness.report.sections import bench as section


def _bench_json() -> dict[str, Any]:
    benches = []
    for engine, base in (("reference", 10.0), ("mitsuba", 5.0)):
        for count in (1, 10, 100, 1000):
            benches.append({"name": f"test_scaling_{engine}[{count}]", "stats": {"min": 0.01, "median": 0.01},
                            "extra_info": {"engine": engine, "kernel": "closest-hit", "objects": count,
                                           "rays": 32768, "dtype": "float32", "mrays_per_s": base / count ** 0.3,
                                           "fraction_of_bound": 0.01, "threads": 1, "config": "quick"}})
    benches.append({"name": "test_sphere[robust-float32]", "stats": {"min": 0.001, "median": 0.001},
                    "extra_info": {"engine": "reference", "kernel": "sphere-robust", "objects": 1, "rays": 131072,
                                   "mrays_per_s": 400.0, "fraction_of_bound": 0.5, "ratio_to_mitsuba": 3.5}})
    data = {"benchmarks": benches, "datetime": "2026-01-01T00:00:00"}
    base = {"schema": bench.BASELINE_SCHEMA, "schema_version": 1, "config": "quick",
            "benchmarks": {"test_sphere[robust-float32]": {"value": 0.5, "threshold": 0.2, "gated": True}}}
    data["rtbench"] = bench.summary(data, bench.compare(data, base), "baseline.json")
    return data


def test_section_absent_without_bench_json(tmp_path: Path) -> None:
    assert section.context(tmp_path, {"sections": {}}) is None


def test_section_context_and_plot(tmp_path: Path) -> None:
    (tmp_path / "bench.json").write_text(json.dumps(_bench_json()))
    ctx = section.context(tmp_path, {"sections": {"bench": "bench.json"}})
    assert ctx is not None
    assert len(ctx["rows"]) == 9
    assert ctx["plot"] == "plot-bench-scaling.svg"
    assert (tmp_path / ctx["plot"]).read_text().lstrip().startswith(("<?xml", "<svg"))
    assert ctx["comparison"]["failed"] is False
    assert any(t["figure"].startswith("ray/sphere") and t["met"] for t in ctx["targets"])


def test_section_renders_in_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole page with the section appended to the registry (as the report package docstring describes)."""
    from harness import report
    from harness.report import sections

    (tmp_path / "bench.json").write_text(json.dumps(_bench_json()))
    results = {"schema": "rtbench.results", "schema_version": 1, "provenance": {}, "scenes": {},
               "renderers": [], "records": [], "sections": {"bench": "bench.json"}}
    (tmp_path / "results.json").write_text(json.dumps(results))
    if section not in sections.SECTIONS:
        monkeypatch.setattr(sections, "SECTIONS", [*sections.SECTIONS, section])
    index = report.build_report(tmp_path, strict=True)
    html = index.read_text()
    assert 'id="sec-bench"' in html
    assert "plot-bench-scaling.svg" in html
    assert "test_scaling_mitsuba[1000]" in html


def test_register_section(tmp_path: Path) -> None:
    assert not bench.register_section(tmp_path)
    (tmp_path / "results.json").write_text(json.dumps({"schema": "rtbench.results", "sections": {"sweep": "s.json"}}))
    assert bench.register_section(tmp_path)
    assert json.loads((tmp_path / "results.json").read_text())["sections"] == {"sweep": "s.json",
                                                                               "bench": "bench.json"}
