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
    v = evaluate({"psnr": psnr, "flip_mean": 0.0, "fail_fraction": 0.0}, thresholds_for("povray"))
    assert v.level == level


def test_identical_psnr_passes_and_missing_metrics_are_ignored():
    assert evaluate({"psnr": None, "identical": True}, thresholds_for("mitsuba")).level == "pass"
    assert evaluate({}, thresholds_for("mitsuba")).level == "pass"


def test_classify_rules():
    t = thresholds_for("povray")
    failing = evaluate({"psnr": 50.0}, t)
    ok = evaluate({"psnr": 90.0}, t)
    assert classify(None, [SPEC]).status == "pass" and classify(None, []).reason == "measured, not gated"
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
