"""harness.results_diff: two compare runs' verdicts, cell by cell."""

from __future__ import annotations

import copy
import json
from pathlib import Path

from harness import results_diff


def _doc(version: int = 2) -> dict:
    ref_status = "reference" if version >= 2 else "pass"
    measured = "measured" if version >= 2 else "pass"
    return {"schema": "rtbench.results", "schema_version": version, "renderers": ["reference", "povray", "x"],
            "records": [
                {"scene": "s", "renderer": "reference", "status": ref_status, "reason": "reference",
                 "metrics": None, "timing": {"render_s": {"median": 0.1}}, "cache": {"reused": False}},
                {"scene": "s", "renderer": "povray", "status": "pass", "reason": "psnr 80.1 ≥ 75",
                 "metrics": {"psnr": 80.125, "ssim": 0.99, "max_abs_pixel": [3, 4]}, "deviations": [],
                 "timing": {"render_s": {"median": 0.7}}, "host": "a", "images": {"png": "images/s/p.png"}},
                {"scene": "s", "renderer": "x", "status": measured, "reason": "measured, not gated",
                 "metrics": {"psnr": float("nan")}},
            ]}


def test_same_verdicts_ignore_timings_hosts_and_paths() -> None:
    a, b = _doc(), _doc()
    b["records"][1]["timing"] = {"render_s": {"median": 9.0}}
    b["records"][1]["host"] = "b"
    b["records"][1]["images"] = {"png": "elsewhere.png"}
    b["records"][0]["cache"] = {"reused": True}
    assert results_diff.verdict_diff(a, b) == []


def test_a_changed_metric_status_or_missing_cell_is_reported() -> None:
    a, b = _doc(), _doc()
    b["records"][1]["metrics"]["psnr"] = 80.12500001
    assert results_diff.verdict_diff(a, b) == ["s × povray: metrics.psnr: 80.125 → 80.12500001"]
    assert results_diff.verdict_diff(a, b, rtol=1e-9) == []
    c = copy.deepcopy(a)
    c["records"][1]["status"] = "fail"
    del c["records"][2]
    diffs = results_diff.verdict_diff(a, c)
    assert "s × povray: status: 'pass' → 'fail'" in diffs
    assert "s × x: only in the first file" in diffs


def test_schema_v1_and_v2_compare_equal(tmp_path: Path) -> None:
    (tmp_path / "v1").mkdir()
    (tmp_path / "v2").mkdir()
    (tmp_path / "v1" / "results.json").write_text(json.dumps(_doc(1)))
    (tmp_path / "v2" / "results.json").write_text(json.dumps(_doc(2)))
    assert results_diff.main([str(tmp_path / "v1"), str(tmp_path / "v2" / "results.json")]) == 0
    changed = _doc(2)
    changed["records"][2]["metrics"]["psnr"] = 1.0
    (tmp_path / "v2" / "results.json").write_text(json.dumps(changed))
    assert results_diff.main([str(tmp_path / "v1"), str(tmp_path / "v2")]) == 1
    assert results_diff.main([str(tmp_path / "nothing"), str(tmp_path / "v2")]) == 2


def test_stability_documents(tmp_path: Path) -> None:
    def doc(status: str) -> dict:
        return {"schema": "rtbench.stability", "schema_version": 1,
                "results": [{"engine": "reference", "variant": "float64/robust/scale-aware", "case": "c1",
                             "status": status, "error": 1e-9, "render_s": 0.5, "image": "a.png"}],
                "degenerate": [{"case": "degenerate-x", "status": "pass"}]}

    a, b = doc("pass"), doc("pass")
    b["results"][0]["render_s"] = 3.0
    assert results_diff.stability_diff(a, b) == []
    assert results_diff.stability_diff(a, doc("fail")) == [
        "results reference × float64/robust/scale-aware × c1: status: 'pass' → 'fail'"]
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "stability.json").write_text(json.dumps(a))
    (tmp_path / "b.json").write_text(json.dumps(b))
    assert results_diff.main([str(tmp_path / "a"), str(tmp_path / "b.json")]) == 0


def test_sweep_documents() -> None:
    def doc(flip: float) -> dict:
        cell = {"id": "s|povray|antialias=off|cell", "renderer": "povray", "label": "antialias=off",
                "knobs": {"antialias": None}, "axis": "main", "role": "cell", "status": "ok",
                "errors": {"lecture": {"flip_mean": flip}}, "time": {"median": 0.1}, "on_front": {"lecture": True}}
        return {"schema": "rtbench.sweep", "schema_version": 1, "config": {"axes": {}},
                "engines": {"povray": {"knobs": [], "cost_model": {"a_s": 0.1},
                                       "info": {"version": "3.7", "details": {"cached_probe": True}}}},
                "scenes": {"s": {"cells": [cell], "truths": {}, "delta_bsdfs": []}},
                "notes": ["povray max_trace_level: values above the scene's max_depth 1 (2) not swept"]}

    a, b = doc(0.01), doc(0.01)
    b["scenes"]["s"]["cells"][0]["time"] = {"median": 7.0}
    b["scenes"]["s"]["cells"][0]["on_front"] = {"lecture": False}
    b["engines"]["povray"]["cost_model"] = {"a_s": 0.2}
    b["engines"]["povray"]["info"]["details"]["cached_probe"] = False  # the engine's probe cache: run-specific
    assert results_diff.sweep_diff(a, b) == []
    assert results_diff.sweep_diff(a, doc(0.02)) == [
        "cell s|povray|antialias=off|cell: errors.lecture.flip_mean: 0.01 → 0.02"]
    # a tight tolerance absorbs an engine's last-digit noise (Mitsuba's ptracer splats atomically), not a change
    assert results_diff.sweep_diff(a, doc(0.01 * (1 + 1e-10)), rtol=1e-8) == []
    assert results_diff.sweep_diff(a, doc(0.0101), rtol=1e-8) != []
    c = doc(0.01)
    c["notes"] = []
    assert results_diff.sweep_diff(a, c) == ["notes: 1 items → 0 items"]
