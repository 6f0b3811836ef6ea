"""Thresholds: defaults, scene overrides (keeping the warn margin), verdicts and the cell status rules."""

from __future__ import annotations

import pytest

from harness import engines
from harness.thresholds import EmulationCheck, check_rays, classify, evaluate, thresholds_for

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
    margin = engines.thresholds("povray")["psnr_warn"] - engines.thresholds("povray")["psnr"]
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
    # a declared deviation without an emulation excuses nothing, diagnosed or not: a probable cause
    for terms in (None, ["specular"], []):
        c = classify(failing, [SPEC], terms)
        assert c.status == "fail" and "probable cause: highlight" in c.reason and c.matched_deviations == []
    assert classify(failing, [GEOM], []).status == "fail"  # no "global" excuse for "no single term fails"


FADE = {"feature": "attenuation", "terms": ["attenuation"], "scope": {"lights": [1]},
        "emulation": [{"light": 1, "set": {"attenuation_law": "unclamped"}}]}
F32 = {"feature": "float32", "terms": [], "emulation": None}


def test_classify_needs_the_emulated_image():
    t = thresholds_for("povray")
    failing = evaluate({**OK, "psnr": 50.0}, t)
    # declared with an emulation, but the emulated image was not rendered (or failed): not proven
    assert classify(failing, [FADE]).status == "fail"
    assert "not proven" in classify(failing, [FADE]).reason
    c = classify(failing, [FADE], None, EmulationCheck(["attenuation"], None, error="boom"))
    assert c.status == "fail" and "boom" in c.reason
    # the engine also fails against the emulated image: the size of the error is checked
    bad = evaluate({**OK, "psnr": 60.0}, t)
    c = classify(failing, [FADE, SPEC], ["attenuation"], EmulationCheck(["attenuation"], bad, psnr=60.0))
    assert c.status == "fail" and "emulated image" in c.reason and "probable cause: highlight" in c.reason
    # passes against the emulated image: expected-deviation naming the image and both distances
    good = evaluate({**OK, "psnr": 95.0}, t)
    c = classify(failing, [FADE, F32], ["attenuation"],
                 EmulationCheck(["attenuation"], good, psnr=95.0, image="images/a/povray.emulated-reference.exr"),
                 lecture_psnr=50.0)
    assert c.status == "expected-deviation" and c.matched_deviations == ["attenuation"]
    assert "PSNR 50.0 dB" in c.reason and "PSNR 95.0 dB" in c.reason and "povray.emulated-reference.exr" in c.reason
    # the float32 note alone excuses nothing
    c = classify(failing, [F32])
    assert c.status == "fail" and "excuse nothing" in c.reason


def test_ray_counts_are_gated_exactly():
    t = thresholds_for("mitsuba")
    ref = {"primary": 100, "shadow": 80, "reflected": 10, "refracted": 0, "total": 190}
    v = check_rays(evaluate({**OK, "psnr": None, "identical": True}, t), dict(ref), ref)
    assert v.level == "pass"
    # reflection rays spawned where kr = 0: the right image, the wrong work
    v = check_rays(evaluate({**OK, "psnr": None, "identical": True}, t), {**ref, "reflected": 30}, ref)
    assert v.failing == ["rays"] and "reflected 30 ≠ 10" in v.notes[-1]
    assert classify(v, [F32]).status == "fail"
    assert check_rays(evaluate({**OK, "psnr": 120.0}, t), None, ref).failing == ["rays"]


def test_finite_plane_does_not_cover_a_tir_bug():
    """Issue 13: an engine adding kr·I_r at total internal reflection was "covered by finite-plane" (no
    single-term variant failed). Now: the kr+kt variant fails, and against the emulated rectangle the engine
    still fails, so the cell fails with the emulated distance in the reason."""
    t = thresholds_for("mitsuba")
    plane = {"feature": "finite-plane", "terms": ["geometry"], "scope": {"objects": [0]},
             "emulation": [{"object": 0, "replace": {"type": "polygon", "material": "floor", "vertices": []}}]}
    lecture = evaluate({**OK, "psnr": 62.0}, t)
    against_emulated = evaluate({**OK, "psnr": 62.0}, t)
    c = classify(lecture, [plane, F32], ["reflection+refraction"],
                 EmulationCheck(["finite-plane"], against_emulated, psnr=62.0))
    assert c.status == "fail" and "reflection+refraction" in c.reason and "emulated image" in c.reason
    # the same failure with no diagnosis at all (it could not run) is still not excused
    assert classify(lecture, [plane, F32], None, None).status == "fail"
