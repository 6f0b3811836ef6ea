"""Thresholds: defaults, scene overrides (keeping the warn margin), verdicts and the cell status rules."""

from __future__ import annotations

import pytest

from harness.thresholds import DEFAULTS, classify, evaluate, thresholds_for

SPEC = {"feature": "highlight", "terms": ["specular"]}
GEOM = {"feature": "plane-as-box", "terms": ["geometry"]}


def test_defaults_per_renderer():
    pov = thresholds_for("povray")
    assert pov["psnr"] == 75.0 and pov["psnr_warn"] > pov["psnr"]
    assert thresholds_for("mitsuba")["psnr"] == 100.0
    assert thresholds_for("mitsuba-physical") is None  # measured, not gated
    assert thresholds_for("reference") is None


def test_scene_override_keeps_warn_margin():
    t = thresholds_for("povray", {"povray": {"psnr": 70.0}})
    assert t["psnr"] == 70.0
    margin = DEFAULTS["povray"]["psnr_warn"] - DEFAULTS["povray"]["psnr"]
    assert t["psnr_warn"] == pytest.approx(70.0 + margin)
    t = thresholds_for("povray", {"povray": {"psnr": 70.0, "psnr_warn": 71.0, "flip_mean": 0.1}})
    assert t["psnr_warn"] == 71.0 and t["flip_mean_warn"] == pytest.approx(0.05)


def test_scene_can_gate_the_physical_renderer():
    t = thresholds_for("mitsuba-physical", {"mitsuba-physical": {"psnr": 30.0}})
    assert t == {"psnr": 30.0}


@pytest.mark.parametrize("psnr,level", [(90.0, "pass"), (76.0, "warn"), (60.0, "fail")])
def test_evaluate_levels(psnr, level):
    v = evaluate({"psnr": psnr, "flip_mean": 0.0, "fail_fraction": 0.0, "delta_e2000_mean": 0.0},
                 thresholds_for("povray"))
    assert v.level == level


OK = {"flip_mean": 0.0, "fail_fraction": 0.0, "delta_e2000_mean": 0.0}


def test_identical_psnr_passes_and_missing_metrics_fail():
    assert evaluate({**OK, "psnr": None, "identical": True}, thresholds_for("mitsuba")).level == "pass"
    # a metric that could not be computed is not a pass (issue 13: NaN metrics were skipped)
    v = evaluate({}, thresholds_for("mitsuba"))
    assert v.level == "fail" and set(v.broken) == {"psnr", "flip_mean", "fail_fraction", "delta_e2000_mean"}
    v = evaluate({**OK, "psnr": None, "identical": False}, thresholds_for("mitsuba"))
    assert v.failing == ["psnr"] and "not computed" in v.notes[-1]
    assert classify(v, [SPEC], ["specular"]).status == "fail"  # a declared deviation does not excuse it


def _one_nan_pixel_metrics():
    import numpy as np

    from harness.metrics import compute_metrics

    a = np.full((12, 16, 3), 0.4, dtype=np.float32)
    b = a.copy()
    b[7, 3, 1] = np.nan  # one NaN pixel at x = 3, y = 7; every other pixel exact
    return compute_metrics(a, b, pixel_threshold=0.001)[0].to_json()


@pytest.mark.parametrize("renderer", ["povray", "mitsuba", "mitsuba-physical"])
def test_one_nan_pixel_fails_gated_or_not(renderer):
    """Issue 13: an image exact except for NaN pixels was `pass` for POV-Ray and Mitsuba."""
    m = _one_nan_pixel_metrics()
    v = evaluate(m, thresholds_for(renderer))
    assert v.level == "fail" and "nonfinite" in v.broken
    c = classify(v, [SPEC, GEOM], [])
    assert c.status == "fail" and "1 non-finite pixel" in c.reason and "(3, 7)" in c.reason


def test_ungated_cell_is_measured():
    ok = {**OK, "psnr": -5.4, "fail_fraction": 0.98}
    v = evaluate(ok, None)
    assert not v.gated and v.level == "pass"
    c = classify(v, [])
    assert c.status == "measured" and c.reason == "measured, not gated"


def test_classify_rules():
    t = thresholds_for("povray")
    failing = evaluate({**OK, "psnr": 50.0}, t)
    ok = evaluate({**OK, "psnr": 90.0}, t)
    assert classify(None, [SPEC]).status == "measured" and classify(None, []).reason == "measured, not gated"
    assert classify(ok, [SPEC]).status == "pass"
    assert classify(failing, []).status == "fail"
    # declared deviation, no diagnosis: expected-deviation naming all declared features
    c = classify(failing, [SPEC])
    assert c.status == "expected-deviation" and c.matched_deviations == ["highlight"]
    # diagnosis: failing term covered → expected-deviation; uncovered → fail
    c = classify(failing, [SPEC], ["specular"])
    assert c.status == "expected-deviation" and c.matched_deviations == ["highlight"]
    c = classify(failing, [SPEC], ["specular", "diffuse"])
    assert c.status == "fail" and "diffuse" in c.reason
    # no single term fails: fail unless a global (geometry/sampling) deviation is declared
    assert classify(failing, [SPEC], []).status == "fail"
    assert classify(failing, [GEOM], []).status == "expected-deviation"
    # a geometry deviation does not excuse a failing shading term
    assert classify(failing, [GEOM, SPEC], ["diffuse"]).status == "fail"
    c = classify(failing, [GEOM, SPEC], ["specular"])
    assert c.status == "expected-deviation" and c.matched_deviations == ["highlight"]
