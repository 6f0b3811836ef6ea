"""Per-term variants are valid scenes with only one term left; the summary names the carrier."""

from __future__ import annotations

from pathlib import Path

from harness.diagnose import summarize, variant_dicts, variant_scenes
from harness.scene import load_scene
from harness.thresholds import thresholds_for

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def test_variants_of_a_local_scene():
    scene = load_scene(SCENES / "hard-shadows.toml")
    v = variant_scenes(scene)
    assert set(v) == {"ambient", "diffuse", "specular"}  # no reflection/refraction in this scene
    for term, s in v.items():
        assert s.camera == scene.camera and s.objects == scene.objects
        for m in s.materials.values():
            kept = {"ambient": "ka", "diffuse": "kd", "specular": "ks"}[term]
            for k in ("ka", "kd", "ks", "kr", "kt"):
                if k != kept:
                    assert getattr(m, k) == 0.0, (term, k)
        assert s.max_depth == 1


def test_variants_of_a_glass_scene():
    scene = load_scene(SCENES / "glass-sphere.toml")
    d = variant_dicts(scene)
    assert {"refraction"} <= set(d)
    for m in d["refraction"]["material"].values():
        if m["kt"] > 0:
            assert m["ka"] == m["kd"] == m["ks"] == m["kr"] == 0
        else:
            assert m["kt"] == m["kr"] == 0
    if scene.uses_transparent_shadows:
        assert d["shadow"]["scene"]["max_depth"] == 1
        assert any(m["kt"] > 0 for m in d["shadow"]["material"].values())
    variant_scenes(scene)  # all validate


#: the gated metrics a real metrics dict always has (a missing gated metric fails)
OK = {"flip_mean": 0.0, "fail_fraction": 0.0, "delta_e2000_mean": 0.0}


def test_summarize_names_the_carrier():
    t = thresholds_for("povray")
    entries, failing, summary = summarize(
        {"ambient": {**OK, "psnr": None, "identical": True}, "diffuse": {**OK, "psnr": 90.0},
         "specular": {**OK, "psnr": 50.0, "rmse": 0.003}, "reflection": None},
        t, {"reflection": "boom"})
    assert failing == ["specular", "reflection"]  # a variant that could not render counts as failing
    assert [e["term"] for e in entries if e["carrier"]] == ["specular"]
    assert "specular" in summary and "50.0" in summary
    assert [e for e in entries if e["term"] == "reflection"][0]["reason"] == "boom"


def test_a_variant_that_errors_is_never_no_single_term_fails():
    """Issue 13: a diagnosis that could not run was read as "no single term fails"."""
    t = thresholds_for("mitsuba")
    entries, failing, summary = summarize({"diffuse": {**OK, "psnr": 130.0}, "refraction": None}, t,
                                          {"refraction": "worker died"})
    assert failing == ["refraction"] and "no single term fails" not in summary
    assert "refraction" in summary and "failed to render" in summary


def test_combination_variants():
    """kr and kt together on one material (where TIR with kr > 0 happens) and a transparent blocker in front
    of a mirror: what the single-term variants (each zeroing the other coefficient) cannot show."""
    scene = load_scene(SCENES / "glass-sphere.toml")  # glass with kr 0.05 and kt 0.85
    d = variant_dicts(scene)
    both = d["reflection+refraction"]
    glass = both["material"]["glass"]
    assert glass["kr"] > 0 and glass["kt"] > 0 and glass["ka"] == glass["kd"] == glass["ks"] == 0
    assert all(m["kr"] == m["kt"] == 0 for n, m in both["material"].items() if n != "glass")
    assert both["scene"]["max_depth"] == scene.max_depth
    assert "shadow+reflection" not in d  # no mirror in this scene
    w = load_scene(SCENES / "whitted-1980.toml")
    if w.uses_transparent_shadows and any(m.kr > 0 and m.kt == 0 for m in w.used_materials()):
        sr = variant_dicts(w)["shadow+reflection"]
        for m in sr["material"].values():
            assert sum(m[k] > 0 for k in ("ka", "kd", "ks", "kr", "kt")) <= 1
    variant_scenes(scene)


def test_summarize_without_thresholds_reports_largest():
    entries, failing, summary = summarize({"diffuse": {**OK, "psnr": 30.0}, "specular": {**OK, "psnr": 20.0}}, None)
    assert failing == [] and "specular" in summary


def test_attenuation_off_variant_and_attribution():
    scene = load_scene(SCENES / "attenuation.toml")
    d = variant_dicts(scene)
    assert "attenuation" in d and all(li["attenuation"] == [1.0, 0.0, 0.0] for li in d["attenuation"]["light"])
    assert d["attenuation"]["material"] == scene.to_dict()["material"]  # every other term intact
    t = thresholds_for("povray")
    entries, failing, summary = summarize(
        {"diffuse": {**OK, "psnr": 20.0}, "specular": {**OK, "psnr": 90.0}, "attenuation": {**OK, "psnr": 90.0}}, t)
    assert failing == ["attenuation"] and "attenuation" in summary
    assert [e["term"] for e in entries if e["carrier"]] == ["attenuation"]
    # the difference stays without attenuation: not attributed to it
    entries, failing, summary = summarize({"diffuse": {**OK, "psnr": 20.0}, "attenuation": {**OK, "psnr": 20.0}}, t)
    assert failing == ["diffuse"]
