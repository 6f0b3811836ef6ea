"""Scene → POV-Ray SDL: what is emitted, the attenuation mapping, deviations, and injection safety."""

from __future__ import annotations

import copy
import math
import shutil
from dataclasses import replace

import pytest

from harness.engines.povray import converter as povray_sdl
from harness.engines.povray.converter import IOR_ONE, KT_ONE, convert, convert_attenuation, num, world_scale
from harness.scene import Material, scene_from_dict

BASE = {
    "scene": {"name": "x", "description": "d", "max_depth": 1, "ambient": [0.2, 0.2, 0.2]},
    "camera": {"eye": [1.0, 2.0, 7.0], "look_at": [0.3, 0.6, 0.0], "up": [0.0, 1.0, 0.0], "fov": 38.0,
               "width": 64, "height": 40},
    "light": [{"position": [4.0, 7.0, 5.0], "intensity": [1.0, 1.0, 1.0]}],
    "material": {"red": {"color": [0.8, 0.15, 0.1], "ka": 0.2, "kd": 0.7, "ks": 0.0},
                 "floor": {"color": [0.6, 0.65, 0.7], "ka": 0.1, "kd": 0.8, "ks": 0.0}},
    "object": [{"type": "sphere", "center": [-1.2, 1.0, 0.0], "radius": 1.0, "material": "red"},
               {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "floor"}],
}


def scene(**changes):
    d = copy.deepcopy(BASE)
    for section, values in changes.items():
        if isinstance(d.get(section), dict) and isinstance(values, dict):
            for k, v in values.items():
                if isinstance(d[section].get(k), dict):
                    d[section][k].update(v)
                else:
                    d[section][k] = v
        else:
            d[section] = values
    return scene_from_dict(d, "t")


def test_emits_only_what_the_scene_uses():
    text = convert(scene()).text
    assert "interior" not in text and "ior" not in text.replace("prior", "")
    assert "reflection" not in text and "rgbt" not in text and "fade" not in text
    assert "max_trace_level 1" in text and "adc_bailout 0" in text and "assumed_gamma 1.0" in text
    assert "ambient_light rgb <0.2, 0.2, 0.2>" in text
    assert "phong" not in text and "radiosity" not in text and "photons" not in text
    # explicit finish values (POV defaults ambient 0.1, diffuse 0.6 are never relied on)
    assert "finish { ambient 0.2 diffuse 0.7 specular 0 emission 0 }" in text


def test_reflection_only_with_kr_and_depth():
    s = scene(scene={"max_depth": 3}, material={"red": {"kr": 0.5, "ks": 0.2, "n": 25.0}})
    text = convert(s).text
    assert "reflection { 0.5 }" in text and "max_trace_level 3" in text
    assert "specular 0.2 roughness 0.04" in text
    assert "reflection" not in convert(s, max_depth=1).text


def test_transmission_compensates_ambient_and_diffuse():
    s = scene(scene={"max_depth": 4}, material={"red": {"kt": 0.5, "ior": 1.5, "ks": 0.3, "n": 10.0}})
    text = convert(s).text
    assert "rgbt <0.8, 0.15, 0.1, 0.5>" in text
    assert "ambient 0.4 diffuse 1.4 specular 0.3" in text  # ka, kd / (1 − kt); ks untouched
    assert "interior { ior 1.5 }" in text
    assert "interior" not in convert(s, max_depth=1).text  # shadows need no interior


def test_kt_one_and_ior_one():
    s = scene(scene={"max_depth": 4}, material={"red": {"kt": 1.0, "ior": 1.0}})
    c = convert(s)
    assert f"0.1, {num(KT_ONE)}>" in c.text
    assert f"ambient {num(0.2 * 2 ** 20)}" in c.text
    assert f"ior {num(IOR_ONE)}" in c.text
    assert c.deviations == []


def test_left_handed_mirror_and_camera():
    text = convert(scene()).text
    assert "location <1.0, 2.0, -7.0>" in text
    assert "sphere { <-1.2, 1.0, 0>, 1.0" in text
    assert "plane { <0, 1.0, 0>, 0" in text
    assert "perspective" in text and "angle" not in text


def test_polygon_is_closed():
    s = scene(object=[{"type": "polygon", "material": "red",
                       "vertices": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0.5, 0.3, 0], [0, 1, 0]]},
                      BASE["object"][1]])  # the plane keeps the world unscaled
    text = convert(s).text
    assert "polygon { 6, <0, 0, 0>, <1.0, 0, 0>, <1.0, 1.0, 0>, <0.5, 0.3, 0>, <0, 1.0, 0>, <0, 0, 0>" in text


def test_world_scaled_by_a_power_of_two_without_planes():
    """POV-Ray drops hits nearer than 1e-4: a plane-free world is written ×2^k (extent ≈ 1e4, exact)."""
    assert world_scale(scene()) == 1.0  # an infinite plane: POV's far cut-off 1e7 must not move
    s = scene(object=[BASE["object"][0]],
              light=[{"position": [4.0, 7.0, 5.0], "intensity": [1.0, 1.0, 1.0], "attenuation": [1.0, 0.5, 0.0]}])
    ws = world_scale(s)
    assert ws == 2.0 ** 10  # extent 7 → 1e4/7 ≈ 1428 → 2^10
    text = convert(s).text
    assert f"location <{num(ws)}, {num(2 * ws)}, {num(-7 * ws)}>" in text
    assert f"sphere {{ <{num(-1.2 * ws)}, {num(ws)}, 0>, {num(ws)}" in text
    assert f"fade_distance {num(2.0 * ws)} fade_power 1.0" in text  # (c1/c2)·ws


@pytest.mark.parametrize("att", [(1.0, 0.1, 0.0), (1.0, 0.0, 0.05), (2.0, 0.3, 0.0), (0.0, 0.0, 0.5),
                                 (0.0, 0.5, 0.0), (0.5, 0.0, 0.0), (3.0, 0.0, 0.0)])
def test_exact_attenuation_mapping(att):
    s = scene(light=[{"position": [0.0, 5.0, 0.0], "intensity": [1.0, 1.0, 1.0], "attenuation": list(att)}])
    fade, dev = convert_attenuation(s.lights[0], s, 0)
    assert dev is None
    for d in (3.2, 3.7, 10.0, 55.0):  # ≥ the nearest light–surface distance (3.18)
        pov = fade.scale * (1.0 if fade.power is None else 2.0 / (1.0 + (d / fade.distance) ** fade.power))
        assert pov == pytest.approx(s.lights[0].f_att(d), rel=1e-6)


def test_inexact_attenuation_deviations():
    s = scene(light=[{"position": [0.0, 5.0, 0.0], "intensity": [1.0, 1.0, 1.0],
                      "attenuation": [1.0, 0.1, 0.01]}])
    c = convert(s)
    assert [d.feature for d in c.deviations] == ["attenuation"]
    assert c.deviations[0].terms == ("attenuation",) and "%" in c.deviations[0].expected_effect
    s = scene(light=[{"position": [0.0, 2.5, 0.0], "intensity": [1.0, 1.0, 1.0],
                      "attenuation": [0.2, 0.5, 0.0]}])
    assert "clamps" in convert(s).deviations[0].why


def test_total_internal_reflection_is_no_deviation():
    """POV-Ray's TIR (one unfiltered mirror ray of weight 1, no kr·I_r at that hit) is the team's rule."""
    glass = {"color": [1, 1, 1], "ka": 0.0, "kd": 0.0, "ks": 0.0, "kt": 0.9, "ior": 1.5}
    lone = scene(scene={"max_depth": 5}, material={"glass": glass},
                 object=[{"type": "sphere", "center": [0, 1, 0], "radius": 1.0, "material": "glass"}])
    assert convert(lone).deviations == []
    bubble = scene(scene={"max_depth": 5}, material={"glass": dict(glass, ior=0.7)},
                   object=[{"type": "sphere", "center": [0, 1, 0], "radius": 1.0, "material": "glass"}])
    assert convert(bubble).deviations == []  # ior < 1: TIR inside the bubble, expressed exactly
    pane = scene(scene={"max_depth": 5}, material={"glass": glass},
                 object=[{"type": "polygon", "material": "glass",
                          "vertices": [[0, 0, 1], [1, 0, 1], [1, 1, 1]]}])
    assert "refraction-interface" in [d.feature for d in convert(pane).deviations]


def test_closed_glass_polygons_share_one_interior():
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]  # tetrahedron, outward faces
    faces = [[v[0], v[2], v[1]], [v[0], v[1], v[3]], [v[0], v[3], v[2]], [v[1], v[2], v[3]]]
    glass = {"color": [1, 1, 1], "ka": 0.0, "kd": 0.0, "ks": 0.0, "kt": 0.9, "ior": 1.5}
    s = scene(scene={"max_depth": 5}, material={"glass": glass},
              object=[{"type": "polygon", "material": "glass", "vertices": f} for f in faces])
    c = convert(s)
    assert c.text.count("union {") == 1 and c.text.count("interior {") == 2  # one #declare, one use
    assert c.deviations == []
    inward = scene(scene={"max_depth": 5}, material={"glass": glass},
                   object=[{"type": "polygon", "material": "glass", "vertices": f[::-1]} for f in faces])
    assert "refraction-interface" in [d.feature for d in convert(inward).deviations]


EVIL = ['x"; #system("touch /tmp/pwned")', '#include "/etc/passwd"', "a\n#declare X = 1;", "} } #fopen"]


@pytest.mark.parametrize("evil", EVIL)
def test_scene_strings_never_reach_the_sdl(evil):
    s = scene(scene={"description": evil})
    # bypass validation too: hostile material names and scene name
    mats = {evil: replace(s.materials["red"], name=evil), "floor": s.materials["floor"]}
    objs = (replace(s.objects[0], material=evil), s.objects[1])
    hostile = replace(s, name=evil, materials=mats, objects=objs)
    text = convert(hostile).text
    for bad in ("#system", "#include", "#fopen", "passwd", "#declare X", "pwned"):
        assert bad not in text
    assert "rtb_tex0" in text


def test_non_finite_numbers_refused():
    with pytest.raises(ValueError):
        num(math.inf)
    with pytest.raises(ValueError):
        povray_sdl.vec((0.0, math.nan, 1.0))


def test_material_roughness_for_zero_exponent():
    s = scene()
    s = replace(s, materials={**s.materials, "red": Material(name="red", color=(1, 0, 0), ks=0.5, n=0.0)})
    assert "roughness 1000000000000.0" in convert(s).text


@pytest.mark.povray
@pytest.mark.skipif(shutil.which("povray") is None, reason="povray not installed")
def test_hostile_scene_renders_safely(tmp_path):
    from harness.engines.base import RenderSettings
    from harness.engines.povray.adapter import PovRayAdapter

    s = scene(scene={"description": EVIL[0]}, camera={"width": 16, "height": 10})
    out = PovRayAdapter().render(s, RenderSettings(threads=1))
    assert out.image.shape == (10, 16, 3)


# ---------------------------------------------------------------------------------------------------------
# Open cylinders and cones (issue 26)

CYL = {"type": "cylinder", "base": [0.5, 0.0, -1.0], "apex": [0.5, 1.5, -2.0], "radius": 0.4, "material": "red"}
CONE = {"type": "cone", "base": [-1.0, 0.0, 1.0], "base_radius": 0.6, "apex": [-1.0, 1.0, 1.5], "apex_radius": 0.0,
        "material": "red"}


def test_cylinder_and_cone_are_open_and_mirrored_in_z():
    sc = scene(object=[CYL, CONE, BASE["object"][1]])
    text = convert(sc).text
    ws = world_scale(sc)
    assert ws == 1.0  # a plane: no world scale
    assert "cylinder { <0.5, 0, 1.0>, <0.5, 1.5, 2.0>, 0.4 open texture { rtb_tex0 } }" in text
    assert "cone { <-1.0, 0, -1.0>, 0.6, <-1.0, 1.0, -1.5>, 0 open texture { rtb_tex0 } }" in text
    equal = scene(object=[{**CONE, "apex_radius": 0.6}])  # a cone with equal radii: POV-Ray's cylinder
    assert "cylinder {" in convert(equal).text and "cone {" not in convert(equal).text


def test_transmissive_open_cylinder_bending_light_is_an_interface_deviation_ior_one_is_not():
    mats = {"glass": {"color": [1.0, 1.0, 1.0], "ka": 0.0, "kd": 0.1, "ks": 0.0, "kt": 0.7, "ior": 1.5}}
    obj = {**CYL, "material": "glass"}
    bending = convert(scene(material=mats, object=[obj], scene={"max_depth": 4})).deviations
    assert [d.feature for d in bending] == ["refraction-interface"] and "open cylinders" in bending[0].why
    assert not bending[0].emulation  # cannot be emulated: excuses nothing
    mats["glass"]["ior"] = 1.0
    assert convert(scene(material=mats, object=[obj], scene={"max_depth": 4})).deviations == []


def test_light_distance_to_an_open_cone():
    sc = scene(object=[CYL])
    cyl = sc.objects[0]
    # a point on the axis at mid-height is one radius from the wall; beyond the rim, the distance to the rim
    assert povray_sdl.cone_distance((0.5, 0.75, -1.5), cyl) == pytest.approx(0.4)
    assert povray_sdl.cone_distance((0.5 + 0.4, 0.0, -1.0), cyl) == pytest.approx(0.0, abs=1e-12)
