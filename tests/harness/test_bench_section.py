"""The report's throughput section (harness/report/sections/bench.py): table, targets, gate and scaling plot
from a bench.json registered in results.json "sections"."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from harness.bench import gate
from harness.report.sections import bench as section
from harness.results import register_section


def _bench_json() -> dict[str, Any]:
    benches = []
    for count in (1, 10, 100, 1000):
        for cfg in ("1", "all"):
            t = 1e-3 * count ** 0.3
            benches.append({"name": f"test_throughput[closest-hit[{count}]-{cfg}]", "stats": {"min": 0.1},
                            "extra_info": {"benchmark": f"closest-hit[{count}]", "thread_config": cfg,
                                           "threads": 1 if cfg == "1" else 2, "clock": "cpu", "kernel": "closest-hit",
                                           "objects": count, "rays": 32768, "dtype": "float32", "bytes_per_ray": 32,
                                           "input_hash": "h", "base_input_hash": "h", "head_s": [t] * 5,
                                           "base_s": [t * 1.01] * 5, "peer_s": [2 * t] * 3, "peer": "mitsuba",
                                           "check": {"ok": True, "head": {}},
                                           "bound": {"bytes_per_s": 5e9, "llc_bytes": 1 << 25}}})
    data: dict[str, Any] = {"benchmarks": benches, "datetime": "2026-01-01T00:00:00"}
    table = gate.rows(data)
    block = gate.summary(data, table, {"ref": "abc", "commit": "abc123", "tree_id": "t", "subject": "s"})
    block["config"] = "quick"
    rec = {"schema": "rtbench.bench-history/1", "cpu": "X", "cores": 2, "config": "quick", "dirty": False,
           "figures": {"closest-hit[10]@1": {"mrays": 5.0}}}
    block["history"] = {"path": "h.jsonl", "records": [{**rec, "commit": "aaaa"}, {**rec, "commit": "bbbb"}]}
    data["rtbench"] = block
    return data


def test_section_absent_without_bench_json(tmp_path: Path) -> None:
    assert section.context(tmp_path, {"sections": {}}) is None


def test_section_context_and_plot(tmp_path: Path) -> None:
    (tmp_path / "bench.json").write_text(json.dumps(_bench_json()))
    ctx = section.context(tmp_path, {"sections": {"bench": "bench.json"}})
    assert ctx is not None
    assert len(ctx["rows"]) == 8
    assert ctx["plot"] == "plot-bench-scaling.svg" and ctx["trend"] == "plot-bench-trend.svg"
    assert (tmp_path / ctx["plot"]).read_text().lstrip().startswith(("<?xml", "<svg"))
    assert ctx["failed"] is False
    assert all(r["status"] == "ok" and r["gated"] and r["x_peer"] == 2.0 and r["peer"] == "mitsuba"
               for r in ctx["rows"])
    assert any(t["figure"].startswith("1 000 spheres") and t["met"] for t in ctx["targets"])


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
    assert "closest-hit[1000]" in html and "plot-bench-trend.svg" in html and "(gated)" in html


def test_register_section(tmp_path: Path) -> None:
    assert not register_section(tmp_path, "bench", "bench.json")
    (tmp_path / "results.json").write_text(json.dumps({"schema": "rtbench.results", "sections": {"sweep": "s.json"}}))
    assert register_section(tmp_path, "bench", "bench.json")
    assert json.loads((tmp_path / "results.json").read_text())["sections"] == {"sweep": "s.json",
                                                                               "bench": "bench.json"}


def test_section_reads_a_bench_json_of_before_the_registry_peers(tmp_path: Path) -> None:
    """bench.json files written before the peers came from the registry name the peer figures x_mitsuba,
    x_mitsuba_spread and x_povray: the section reads them as x_peer and x_frame_peer."""
    data = _bench_json()
    for r in data["rtbench"]["rows"]:
        r["x_mitsuba"], r["x_mitsuba_spread"], r["x_povray"] = r.pop("x_peer"), r.pop("x_peer_spread"), 1.5
        r.pop("x_frame_peer")
        r.pop("peer")
    (tmp_path / "bench.json").write_text(json.dumps(data))
    ctx = section.context(tmp_path, {"sections": {"bench": "bench.json"}})
    assert ctx is not None
    assert all(r["x_peer"] == 2.0 and r["x_peer_q25"] == 2.0 and r["x_frame_peer"] == 1.5 for r in ctx["rows"])
    assert ctx["peer"] == "peer"


def _mesh_bench(triangles: int, kind: str, cfg: str, head: float, peer: float | None, emb: float | None,
                build: float | None) -> dict[str, Any]:
    label = {1280: "1.3k", 20480: "20k", 327680: "330k"}[triangles]
    info: dict[str, Any] = {"benchmark": f"mesh[{label}-{kind}]", "thread_config": cfg, "threads": 1, "clock": "cpu",
                            "kernel": "mesh-closest", "objects": triangles, "rays": 1_000_000, "dtype": "float32",
                            "input_hash": "h", "base_input_hash": "h", "head_s": [head] * 5, "base_s": [head] * 5,
                            "check": {"ok": True, "head": {}}}
    if peer:
        info.update(peer_s=[peer] * 5, peer="mitsuba")
    if emb:
        info["embreex_s"] = [emb] * 5
    if build is not None:
        info.update(head_build_s=build, head_packed_bytes=101 * triangles)
    return {"name": info["benchmark"], "extra_info": info}


def test_mesh_scaling_plot_draws_each_engine_against_triangles_and_the_build_time(tmp_path: Path) -> None:
    """Mrays/s of the reference, the peer (head Mrays/s ÷ × peer) and embreex per ray kind against the triangle
    count, and the reference's build time beside it; the console table's build column carries the bytes."""
    benches = [_mesh_bench(n, kind, "1", head=0.1 * (1 + k), peer=0.05 * (1 + k), emb=0.2 * (1 + k),
                           build=1e-6 * n)
               for k, n in enumerate((1280, 20480, 327680)) for kind in ("coherent", "incoherent")]
    benches.append(_mesh_bench(20480, "coherent", "all", head=0.05, peer=None, emb=None, build=None))
    data: dict[str, Any] = {"benchmarks": benches, "datetime": "2026-01-01T00:00:00"}
    table = gate.rows(data)
    r = next(x for x in table if x.name == "mesh[20k-coherent]@1")
    assert r.build_s == pytest.approx(1e-6 * 20480) and r.packed_bytes == 101 * 20480
    data["rtbench"] = gate.summary(data, table, None)
    (tmp_path / "bench.json").write_text(json.dumps(data))
    ctx = section.context(tmp_path, {"sections": {"bench": "bench.json"}})
    assert ctx is not None and ctx["mesh_plot"] == "plot-bench-mesh-scaling.svg"
    assert (tmp_path / ctx["mesh_plot"]).read_text().lstrip().startswith(("<?xml", "<svg"))
    series, style, build = section.mesh_scaling_series(ctx["rows"])
    ref = series["reference coherent (1 thr.)"]
    assert [n for n, _ in ref] == [1280, 20480, 327680]
    assert ref[0][1] == pytest.approx(10.0)  # 1 M rays in 0.1 s
    assert series["mitsuba coherent (1 thr.)"][0][1] == pytest.approx(20.0)  # twice as fast: × peer 0.5
    assert series["embreex incoherent (1 thr.)"][2][1] == pytest.approx(1e6 / 0.6 / 1e6)
    assert "mitsuba coherent (all thr.)" not in series and "reference coherent (all thr.)" in series
    assert style["mitsuba coherent (1 thr.)"] == "--" and style["embreex coherent (1 thr.)"] == ":"
    assert build == {1280: pytest.approx(1.28e-3), 20480: pytest.approx(2.048e-2), 327680: pytest.approx(0.32768)}
    assert section.mesh_scaling_plot([], tmp_path / "none.svg") is None
