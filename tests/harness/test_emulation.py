"""Emulation edits (harness.emulation) and the deviations the converters declare with them."""

from __future__ import annotations

from pathlib import Path

import pytest

from harness.emulation import EmulationError, apply_emulation, emulated_features, emulation_edits, unemulated_causes
from harness.engines.base import RenderSettings
from harness.engines.mitsuba import converter as mitsuba_dict
from harness.engines.povray import converter as povray_sdl
from harness.scene import load_scene, scene_from_dict

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def test_edits_apply_to_a_copy_in_order():
    d = load_scene(SCENES / "attenuation.toml").to_dict()
    out = apply_emulation(d, [{"light": 1, "set": {"attenuation_law": "unclamped"}},
                              {"material": "wall", "set": {"kd": 0.5}},
                              {"object": 0, "replace": {"type": "polygon", "material": "floor",
                                                        "vertices": [[0, 0, 0], [1, 0, 0], [1, 0, -1]]}}])
    assert out["light"][1]["attenuation_law"] == "unclamped" and "attenuation_law" not in d["light"][1]
    assert out["material"]["wall"]["kd"] == 0.5 and d["material"]["wall"]["kd"] == 0.3
    assert len(out["object"][0]["vertices"]) == 3


@pytest.mark.parametrize("edit, says", [
    ({"light": 7, "set": {"attenuation_law": "unclamped"}}, r"emulate\[0\]\.light: expected a light index"),
    ({"light": 0, "set": {"intensity": [2, 2, 2]}}, r"emulate\[0\]\.set\.intensity: expected one of"),
    ({"light": 0, "set": {"attenuation_law": "cubic"}}, r"emulate\[0\]\.set\.attenuation_law"),
    ({"material": "nope", "set": {"kd": 1}}, r"emulate\[0\]\.material: expected one of"),
    ({"object": 0, "replace": {"type": "polygon"}}, r"emulate\[0\]\.replace: expected an object dict"),
    ({"light": 0, "material": "wall", "set": {}}, r"expected exactly one of light, object, material"),
])
def test_bad_edits_name_the_edit_field_and_expectation(edit, says):
    d = load_scene(SCENES / "attenuation.toml").to_dict()
    with pytest.raises(EmulationError, match=says):
        apply_emulation(d, [edit])


def test_povray_attenuation_deviations_are_scoped_per_light_and_emulated():
    scene = load_scene(SCENES / "attenuation.toml")
    devs = [d.to_dict() for d in povray_sdl.convert(scene).deviations]
    att = [d for d in devs if d["feature"] == "attenuation"]
    # light 0 (c1 only) is exact: no deviation; lights 1 and 2 clamp: the unclamped lecture law, own light
    assert [d["scope"] for d in att] == [{"lights": [1]}, {"lights": [2]}]
    assert emulation_edits(att) == [{"light": 1, "set": {"attenuation_law": "unclamped"}},
                                    {"light": 2, "set": {"attenuation_law": "unclamped"}}]
    assert emulated_features(devs) == ["attenuation"] and unemulated_causes(devs) == []


def test_povray_two_term_fit_is_emulated_by_the_fitted_fade():
    d = load_scene(SCENES / "attenuation.toml").to_dict()
    d["light"][1]["attenuation"] = [1.0, 0.2, 0.05]
    dev = [x for x in povray_sdl.convert(scene_from_dict(d)).deviations if x.scope == {"lights": [1]}][0]
    (edit,) = dev.emulation
    assert edit["set"]["attenuation_law"] == "povray-fade" and len(edit["set"]["attenuation"]) == 3


def test_nested_transmissive_objects_of_any_kind_are_declared():
    base = load_scene(SCENES / "glass-sphere.toml").to_dict()
    assert povray_sdl.nested_transmissive(scene_from_dict(base)) == []
    # a glass sphere inside a glass cube (closed polygon solid, other material)
    d = dict(base)
    d["material"] = {**base["material"], "cube": {**base["material"]["glass"], "ior": 1.3}}
    # two opposite faces of a cube around the sphere are enough for the box test
    cube = [[[-2, -0.5, 2], [2, -0.5, 2], [2, 3, 2], [-2, 3, 2]], [[-2, -0.5, -2], [-2, 3, -2], [2, 3, -2],
                                                                   [2, -0.5, -2]]]
    d["object"] = [*base["object"], *({"type": "polygon", "vertices": v, "material": "cube"} for v in cube)]
    sc = scene_from_dict(d)
    assert povray_sdl.nested_transmissive(sc) == [(0, len(base["object"]))]
    devs = povray_sdl.refraction_deviations(sc, sc.max_depth)
    nested = [x for x in devs if x.feature == "refraction-nested"][0]
    assert nested.emulation is None and nested.scope == {"objects": [0, len(base["object"])]}
    # a glass sphere dipping into a glass plane's half-space
    d2 = dict(base)
    d2["object"] = [*base["object"], {"type": "plane", "point": [0, 0.5, 0], "normal": [0, 1, 0],
                                      "material": "glass"}]
    assert povray_sdl.nested_transmissive(scene_from_dict(d2))


def test_mitsuba_finite_plane_is_emulated_by_its_rectangle():
    d = load_scene(SCENES / "hard-shadows.toml").to_dict()
    planes = [k for k, o in enumerate(d["object"]) if o["type"] == "plane"]
    assert planes, "hard-shadows has a floor plane"
    ms = mitsuba_dict.lecture_scene(scene_from_dict(d), RenderSettings())
    devs = {x.feature: x for x in ms.deviations}
    fp = devs["finite-plane"]
    assert fp.scope == {"objects": planes} and [e["object"] for e in fp.emulation] == planes
    poly = fp.emulation[0]["replace"]
    assert poly["type"] == "polygon" and len(poly["vertices"]) == 4
    scene_from_dict(apply_emulation(d, fp.emulation))  # a valid scene (the polygon's normal = the plane's)
    emu = apply_emulation(d, fp.emulation)
    from reference_tracer.pack import newell_normal

    n = newell_normal(emu["object"][planes[0]]["vertices"])
    assert n == pytest.approx(d["object"][planes[0]]["normal"], abs=1e-12)
    # float32 is a note: it has no terms and no emulation, so it can never excuse anything
    assert devs["float32"].terms == () and devs["float32"].emulation is None
    assert "float32" not in unemulated_causes([x.to_dict() for x in ms.deviations])


def test_mitsuba_cone_is_emulated_by_its_tessellation_and_cylinders_are_exact():
    """open-cones: every cone (unequal radii) is declared with its scope and replaced by the very triangles of its
    PLY as one mesh object; the emulated scene validates and the reference renders it (nothing else changes)."""
    d = load_scene(SCENES / "open-cones.toml").to_dict()
    cones = [k for k, o in enumerate(d["object"]) if o["type"] == "cone"]
    ms = mitsuba_dict.lecture_scene(scene_from_dict(d), RenderSettings())
    dev = {x.feature: x for x in ms.deviations}["cone-tessellation"]
    assert dev.scope == {"objects": cones} and [e["object"] for e in dev.emulation] == cones
    emu = apply_emulation(d, dev.emulation)
    assert [o["type"] for o in emu["object"]] == ["mesh" if k in cones else o["type"] for k, o in
                                                  enumerate(d["object"])]
    again = scene_from_dict(emu)
    assert sum(o.geometry.triangle_count for _, o in again.meshes()) == sum(len(e["replace"]["triangles"])
                                                                            for e in dev.emulation)
    cyl = load_scene(SCENES / "open-cylinders.toml")
    assert "cone-tessellation" not in {x.feature for x in mitsuba_dict.lecture_scene(cyl, RenderSettings()).deviations}
