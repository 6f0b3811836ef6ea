"""results.json / results.csv: schema, strict JSON, atomic replacement, flat CSV."""

from __future__ import annotations

import csv
import json
import math
import os

import numpy as np
import pytest

from harness import results as R


def _doc():
    doc = R.new_document(R.provenance(["rtbench", "compare"], jobs=1, render_threads=2, executor="local"),
                         ["reference", "povray"])
    doc["scenes"] = {"b": {}, "a": {}}
    doc["records"] = [
        {"scene": "a", "renderer": "povray", "status": "fail", "reason": "x",
         "metrics": {"psnr": math.inf, "rmse": np.float32(0.5), "max_abs_pixel": (3, 4)},
         "deviations": [{"feature": "f1"}], "matched_deviations": ["f1"],
         "timing": {"render_s": {"median": 1.0}}, "cache": {"key": "k", "reused": True}},
        {"scene": "b", "renderer": "reference", "status": "pass", "reason": "reference", "metrics": None},
    ]
    return doc


def test_provenance_fields():
    p = R.provenance(["rtbench"], 2, 1, "local")
    for k in ("rtbench_version", "rtbench_commit", "date", "cpu", "threads", "command", "python", "platform",
              "hosts", "engines"):
        assert k in p
    assert p["cpu"]


def test_provenance_commit_is_rtbench_s_own(tmp_path):
    from harness import version

    assert R.provenance(["rtbench"], 1, 1, "local")["rtbench_commit"] == version.commit()
    assert version.checkout_commit(tmp_path) is None  # no git: null, no error


def test_jsonable_makes_strict_json():
    x = R.jsonable({"a": np.float64(1.5), "b": np.arange(3), "c": (1, 2), "d": math.nan, "e": math.inf})
    assert x == {"a": 1.5, "b": [0, 1, 2], "c": [1, 2], "d": None, "e": None}
    json.dumps(x, allow_nan=False)


def test_write_results_json_and_csv(tmp_path):
    doc = _doc()
    R.write_results(tmp_path, doc)
    back = R.load_results(tmp_path / "results.json")
    assert back["schema"] == "rtbench.results" and back["schema_version"] == 2
    assert [r["scene"] for r in back["records"]] == ["b", "a"]  # scene order of doc["scenes"]
    assert back["records"][1]["metrics"]["psnr"] is None
    rows = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert rows[1]["metrics.max_abs_x"] == "3" and rows[1]["metrics.max_abs_y"] == "4"
    assert rows[1]["deviations"] == "f1" and rows[1]["cache.reused"] == "True"
    assert rows[1]["timing.render_s.median"] == "1.0"
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]  # no temporary files left


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    p = tmp_path / "results.json"
    R.write_json(p, {"ok": 1})
    with pytest.raises(TypeError):
        R.atomic_write_text(p, None)  # type: ignore[arg-type]  - fails mid-write
    assert json.loads(p.read_text()) == {"ok": 1}
    assert os.listdir(tmp_path) == ["results.json"]


def test_load_reads_version_1_and_upgrades_its_statuses(tmp_path):
    v1 = {"schema": "rtbench.results", "schema_version": 1, "records": [
        {"scene": "a", "renderer": "reference", "status": "pass", "reason": "reference", "metrics": None},
        {"scene": "a", "renderer": "mitsuba-physical", "status": "pass", "reason": "measured, not gated",
         "metrics": {"psnr": -5.4}},
        {"scene": "a", "renderer": "povray", "status": "pass", "reason": "within thresholds",
         "metrics": {"psnr": 90.0}}]}
    (tmp_path / "results.json").write_text(json.dumps(v1))
    back = R.load_results(tmp_path / "results.json")
    assert back["schema_version"] == 2
    assert [r["status"] for r in back["records"]] == ["reference", "measured", "pass"]
    assert all(r["reproduce"] is None and r["worst_pixel"] is None for r in back["records"])
    counts = R.headline_counts(back["records"])
    assert counts == {"pass": 1, "measured": 1}
    assert R.format_counts(counts) == "1 pass · 1 measured"
    assert R.format_counts({"pass": 23, "expected-deviation": 1, "measured": 12}) == (
        "23 pass · 1 expected deviation · 12 measured")


def test_load_rejects_other_schema(tmp_path):
    (tmp_path / "x.json").write_text('{"schema": "other"}')
    with pytest.raises(ValueError):
        R.load_results(tmp_path / "x.json")
