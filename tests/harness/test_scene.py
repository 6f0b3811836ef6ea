"""Scene model and validation: every error class names the file, the field and what was expected."""

from __future__ import annotations

import copy
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from harness.scene import (
    MAX_COORDINATE,
    MAX_RADIANCE,
    MAX_SCALAR,
    READERS,
    SCENE_PATTERNS,
    FieldError,
    Light,
    Polygon,
    Scene,
    SceneError,
    collect_scene_files,
    dict_to_toml,
    load_scene,
    parse_scene,
    radiance_bound,
    scene_files_in,
    scene_from_dict,
)

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
LABEL = "test.toml"

REQUIRED_SCENES = {"ambient-diffuse", "blinn-phong-exponents", "hard-shadows", "coloured-lights",
                   "attenuation", "facing-mirrors", "glass-sphere", "transparent-shadow",
                   "total-internal-reflection", "tir-reflective-prism", "polygons", "cornell-box",
                   "whitted-1980", "facing-mirrors-attenuated", "concave-gear"}


def base() -> dict[str, Any]:
    """A small valid scene with one object of every type."""
    return {
        "scene": {"name": "t", "description": "d", "max_depth": 3, "ambient": [0.1, 0.1, 0.1],
                  "background": [0.0, 0.0, 0.0]},
        "camera": {"eye": [0.0, 1.0, 5.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                   "width": 32, "height": 24, "samples": 1},
        "light": [{"position": [2.0, 5.0, 3.0], "intensity": [1.0, 1.0, 1.0],
                   "attenuation": [1.0, 0.0, 0.0]}],
        "material": {"m": {"color": [0.5, 0.5, 0.5], "ka": 0.1, "kd": 0.7, "ks": 0.2, "n": 20.0, "kr": 0.0,
                           "kt": 0.0, "ior": 1.0}},
        "object": [
            {"type": "sphere", "center": [0.0, 1.0, 0.0], "radius": 1.0, "material": "m"},
            {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "m"},
            {"type": "polygon", "material": "m",
             "vertices": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]},
        ],
    }


def errors_of(d: dict[str, Any]) -> list[FieldError]:
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, LABEL)
    return info.value.errors


def errors_of_text(text: str) -> list[FieldError]:
    with pytest.raises(SceneError) as info:
        parse_scene(text, LABEL)
    return info.value.errors


def set_path(d: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """Copy of ``d`` with ``a.b[2].c`` set (value ``DELETE`` removes the key)."""
    d = copy.deepcopy(d)
    parts: list[Any] = []
    for part in path.split("."):
        if "[" in part:
            name, idx = part[:-1].split("[")
            parts += [name, int(idx)]
        else:
            parts.append(part)
    node: Any = d
    for p in parts[:-1]:
        node = node[p]
    if value is DELETE:
        del node[parts[-1]]
    else:
        node[parts[-1]] = value
    return d


DELETE = object()


def assert_one_error(errors: list[FieldError], field: str, *words: str) -> FieldError:
    """Exactly the expected field is reported; the message says what was expected."""
    matching = [e for e in errors if e.field == field]
    assert matching, f"no error for {field!r}; got {[str(e) for e in errors]}"
    e = matching[0]
    assert e.file == LABEL
    assert str(e).startswith(f"{LABEL}: {field}: ")
    assert any(w in e.message for w in ("expected", "must")), e.message
    for w in words:
        assert w in e.message, (w, e.message)
    return e


# ---------------------------------------------------------------------------------------------------------
# Valid scenes


def test_base_scene_is_valid() -> None:
    s = scene_from_dict(base(), LABEL)
    assert s.name == "t" and len(s.objects) == 3 and s.camera.width == 32
    assert isinstance(s.objects[2], Polygon) and s.objects[2].normal == pytest.approx((0.0, 0.0, 1.0))


def test_scene_without_lights_is_valid() -> None:
    d = base()
    del d["light"]
    s = scene_from_dict(d, LABEL)
    assert s.lights == () and not s.uses_transparent_shadows
    d["light"] = []
    assert scene_from_dict(d, LABEL).lights == ()


def test_defaults_kr_is_ks_and_name_from_file_stem(tmp_path: Path) -> None:
    d = base()
    del d["material"]["m"]["kr"]
    del d["scene"]["name"]
    p = tmp_path / "from-stem.toml"
    p.write_text(dict_to_toml(_fill(d)), encoding="utf-8")
    s = load_scene(p)
    assert s.name == "from-stem" and s.materials["m"].kr == 0.2 and s.source == p


def _fill(d: dict[str, Any]) -> dict[str, Any]:
    d = copy.deepcopy(d)
    d.setdefault("scene", {})
    return d


def test_concave_polygon_is_valid() -> None:
    arrow = [[0, 0, 0], [2, 0, 0], [2, 2, 0], [1, 1, 0], [0, 2, 0]]
    d = set_path(base(), "object[2].vertices", arrow)
    assert isinstance(scene_from_dict(d, LABEL).objects[2], Polygon)


def test_f_att_clamps_at_one() -> None:
    li = Light(position=(0, 0, 0), intensity=(1, 1, 1), attenuation=(0.25, 0.25, 0.0))
    assert li.f_att(1.0) == 1.0  # denominator 0.5 < 1: min(1, 2) = 1
    assert li.f_att(7.0) == pytest.approx(0.5)


def test_plane_normal_is_normalised() -> None:
    d = set_path(base(), "object[1].normal", [0.0, 3.0, 0.0])
    assert scene_from_dict(d, LABEL).objects[1].normal == (0.0, 1.0, 0.0)


# ---------------------------------------------------------------------------------------------------------
# Unknown keys


@pytest.mark.parametrize("path", ["bogus", "scene.bogus", "camera.bogus", "light[0].bogus",
                                  "material.m.bogus", "object[0].bogus", "object[1].radius",
                                  "object[2].center", "thresholds.povray.bogus"])
def test_unknown_keys(path: str) -> None:
    d = base()
    d["thresholds"] = {"povray": {"psnr": 40.0}}
    e = assert_one_error(errors_of(set_path(d, path, 1.0)), path, "unknown key", "expected one of")
    assert e.message


# ---------------------------------------------------------------------------------------------------------
# Wrong types


@pytest.mark.parametrize("path, value, field", [
    ("camera.fov", "40", "camera.fov"),
    ("camera.fov", True, "camera.fov"),
    ("camera.width", 32.0, "camera.width"),
    ("camera.samples", "2", "camera.samples"),
    ("camera.eye", [0.0, 1.0], "camera.eye"),
    ("camera.eye", "origin", "camera.eye"),
    ("camera.eye", [0.0, "1", 5.0], "camera.eye[1]"),
    ("camera.up", [0.0, True, 0.0], "camera.up[1]"),
    ("scene.max_depth", 3.5, "scene.max_depth"),
    ("scene.name", 7, "scene.name"),
    ("scene.description", ["x"], "scene.description"),
    ("scene.ambient", 0.1, "scene.ambient"),
    ("material.m.kd", "0.7", "material.m.kd"),
    ("material.m.color", [1, 1, 1, 1], "material.m.color"),
    ("material.m", 3, "material.m"),
    ("light[0].position", [1, 2, 3, 4], "light[0].position"),
    ("light[0]", "lamp", "light[0]"),
    ("light", {"position": [1, 2, 3]}, "light"),
    ("object", {"type": "sphere"}, "object"),
    ("object[0]", 5, "object[0]"),
    ("object[0].type", "cube", "object[0].type"),
    ("object[0].type", 1, "object[0].type"),
    ("object[0].radius", "1", "object[0].radius"),
    ("object[0].material", 1, "object[0].material"),
    ("object[2].vertices", [[0, 0, 0], [1, 0, 0]], "object[2].vertices"),
    ("object[2].vertices", [[0, 0, 0], [1, 0, 0], [1, 1]], "object[2].vertices[2]"),
    ("object[2].vertices", "square", "object[2].vertices"),
    ("camera", [1, 2], "camera"),
    ("thresholds", 3, "thresholds"),
    ("thresholds", {"povray": {"psnr": "high"}}, "thresholds.povray.psnr"),
])
def test_wrong_types(path: str, value: Any, field: str) -> None:
    assert_one_error(errors_of(set_path(base(), path, value)), field, "expected")


def test_unknown_material() -> None:
    e = assert_one_error(errors_of(set_path(base(), "object[0].material", "gold")), "object[0].material",
                         "unknown material 'gold'", "m")
    assert "expected one of" in e.message


def test_bad_material_is_not_also_reported_unknown() -> None:
    d = set_path(base(), "material.m.kd", -1.0)
    fields = [e.field for e in errors_of(d)]
    assert fields == ["material.m.kd"]


def test_similar_material_name_error_does_not_hide_unknown_material() -> None:
    d = base()
    d["material"]["mm"] = {"color": [1, 1, 1], "kd": -1.0}
    d = set_path(d, "object[0].material", "m2")  # undefined; "material.mm.kd" must not mask it
    d["material"]["m2x"] = {"color": [1, 1, 1]}
    fields = [e.field for e in errors_of(d)]
    assert "object[0].material" in fields


# ---------------------------------------------------------------------------------------------------------
# Non-finite numbers (TOML spells nan, inf; 1e400 overflows to inf in tomllib)


@pytest.mark.parametrize("literal", ["nan", "inf", "-inf", "+inf", "1e400", "-1e400"])
@pytest.mark.parametrize("where", ["fov", "eye"])
def test_non_finite_numbers(literal: str, where: str) -> None:
    text = dict_to_toml(base())
    if where == "fov":
        text = text.replace("fov = 40.0", f"fov = {literal}")
        field = "camera.fov"
    else:
        text = text.replace("eye = [0.0, 1.0, 5.0]", f"eye = [0.0, {literal}, 5.0]")
        field = "camera.eye[1]"
    assert_one_error(errors_of_text(text), field, "finite")


@pytest.mark.parametrize("key", ["ka", "kd", "ks", "n", "kr", "kt", "ior"])
def test_non_finite_material_coefficients(key: str) -> None:
    text = dict_to_toml(set_path(base(), f"material.m.{key}", 0.123456789))
    assert text.count("0.123456789") == 1
    errors = errors_of_text(text.replace("0.123456789", "nan"))
    assert [e.field for e in errors] == [f"material.m.{key}"]
    assert_one_error(errors, f"material.m.{key}", "finite")


# ---------------------------------------------------------------------------------------------------------
# Upper bounds: a valid scene renders to a finite image in every engine (POV-Ray's half-float EXR included)


def test_huge_background_is_rejected_with_field() -> None:
    """The fuzzed scene of issue 13: background = [1e308]*3 validated and rendered to ±inf."""
    errors = errors_of(set_path(base(), "scene.background", [1e308, 1e308, 1e308]))
    assert_one_error(errors, "scene.background[0]", "≤", f"{MAX_SCALAR:g}")


@pytest.mark.parametrize("path, value, field", [
    ("camera.eye", [0.0, 2e9, 5.0], "camera.eye[1]"),
    ("light[0].position", [-1e300, 0.0, 0.0], "light[0].position[0]"),
    ("object[0].radius", 1e12, "object[0].radius"),
    ("object[0].center", [0.0, 0.0, 1e10], "object[0].center[2]"),
    ("light[0].intensity", [1.0, 1e7, 1.0], "light[0].intensity[1]"),
    ("material.m.ka", 1e308, "material.m.ka"),
    ("material.m.ior", 1e9, "material.m.ior"),
])
def test_per_field_bounds(path: str, value: Any, field: str) -> None:
    assert_one_error(errors_of(set_path(base(), path, value)), field, "≤")


def test_radiance_bound_follows_the_lecture_formula() -> None:
    s = scene_from_dict(base(), LABEL)
    # local = I_a·ka·max(O_d) + I_p·(kd·max(O_d) + ks) = 0.1·0.1·0.5 + 1·(0.7·0.5 + 0.2); kr = 0: no recursion
    assert radiance_bound(s)[0] == pytest.approx(0.005 + 0.55)
    mirror = set_path(set_path(base(), "material.m.kr", 2.0), "scene.max_depth", 3)
    g = radiance_bound(scene_from_dict(mirror, LABEL))[0]
    assert g == pytest.approx(0.555 * (1 + 2 + 4))  # G_3 = local + 2·(local + 2·local)


def test_radiance_bound_rejects_a_scene_that_would_overflow_half_float() -> None:
    # every field is within its own bound, but 32 generations of kr = 2 reach 0.555·(2³² − 1) ≈ 2.4e9
    d = set_path(set_path(base(), "material.m.kr", 2.0), "scene.max_depth", 32)
    e = assert_one_error(errors_of(d), "scene", f"{MAX_RADIANCE:g}", "65 504", "material.m")
    assert "max_depth" in e.message
    # many bright lights: also rejected, at generation 1
    lights = [{"position": [0.0, 5.0, 0.0], "intensity": [1e5, 1e5, 1e5]}]
    assert_one_error(errors_of(set_path(base(), "light", lights)), "scene", "radiance")
    # the background alone, within MAX_SCALAR but above MAX_RADIANCE
    e = assert_one_error(errors_of(set_path(base(), "scene.background", [2e4, 0, 0])), "scene")
    assert "scene.background" in e.message


def _fuzz_value(rng: Any) -> Any:
    kind = rng.integers(0, 9)
    if kind == 0:
        return float(rng.choice([1e308, -1e308, 1e-308, 0.0, -0.0, 1e9, 1e10, 65504.0, 1e6, 1e4]))
    if kind == 1:
        return [float(x) for x in rng.choice([1e308, -1e300, 0.0, 1.0, 1e5, 2e9, -1.0], size=3)]
    if kind == 2:
        return int(rng.integers(-5, 100))
    if kind == 3:
        return "x"
    if kind == 4:
        return [float(rng.normal()) for _ in range(int(rng.integers(0, 5)))]
    if kind == 5:
        return bool(rng.integers(0, 2))
    return float(10.0 ** rng.uniform(-12, 12) * rng.choice([-1, 1]))


def _fuzz_paths(d: dict[str, Any]) -> list[str]:
    out = []
    for table in ("scene", "camera"):
        out += [f"{table}.{k}" for k in d[table]]
    out += [f"light[0].{k}" for k in d["light"][0]]
    out += [f"material.m.{k}" for k in d["material"]["m"]]
    for i, o in enumerate(d["object"]):
        out += [f"object[{i}].{k}" for k in o if k != "type"]
    return out


def test_fuzzed_scene_dicts_raise_only_scene_errors_and_valid_ones_stay_bounded() -> None:
    """Random mutations (1–3 fields) of a valid scene: validation never raises anything but SceneError, every
    error names a field, and every scene that validates has a finite lecture radiance ≤ MAX_RADIANCE."""
    import numpy as np

    rng = np.random.default_rng(13)
    paths = _fuzz_paths(base())
    valid = 0
    for _ in range(2000):
        d = base()
        for _ in range(int(rng.integers(1, 4))):
            d = set_path(d, str(rng.choice(paths)), _fuzz_value(rng))
        try:
            s = scene_from_dict(d, LABEL)
        except SceneError as exc:
            assert exc.errors and all(e.file == LABEL and e.message for e in exc.errors)
            continue
        valid += 1
        g = radiance_bound(s)[0]
        assert math.isfinite(g) and g <= MAX_RADIANCE
        for v in [*s.background, *s.ambient, s.camera.fov, *s.camera.eye]:
            assert math.isfinite(v) and abs(v) <= MAX_COORDINATE
    assert valid > 50  # the fuzzer also exercises the valid side


def test_non_finite_threshold() -> None:
    d = base()
    d["thresholds"] = {"povray": {"psnr": math.inf}}
    assert_one_error(errors_of(d), "thresholds.povray.psnr", "finite")


# ---------------------------------------------------------------------------------------------------------
# Geometry


@pytest.mark.parametrize("radius", [0.0, 0])
def test_radius_must_be_positive(radius: float) -> None:
    assert_one_error(errors_of(set_path(base(), "object[0].radius", radius)), "object[0].radius", "> 0")


NFF_NEGATIVE = "NFF's negative radii (inside-only surfaces) are not supported"


def with_object(obj: dict[str, Any]) -> dict[str, Any]:
    d = base()
    d["object"] = [obj]
    return d


CYLINDER = {"type": "cylinder", "base": [0.0, 0.0, 0.0], "apex": [0.0, 2.0, 0.0], "radius": 0.5, "material": "m"}
CONE = {"type": "cone", "base": [0.0, 0.0, 0.0], "base_radius": 1.0, "apex": [0.0, 2.0, 0.0], "apex_radius": 0.0,
        "material": "m"}


def test_cylinder_and_cone_are_valid_and_round_trip() -> None:
    from harness.scene import Cone, Cylinder

    d = base()
    d["object"] += [CYLINDER, CONE, {**CONE, "apex_radius": 1.0}]
    s = scene_from_dict(d, LABEL)
    cyl, cone, equal = s.objects[-3:]
    assert isinstance(cyl, Cylinder) and (cyl.base_radius, cyl.apex_radius) == (0.5, 0.5)
    assert isinstance(cone, Cone) and cone.apex_radius == 0.0
    assert isinstance(equal, Cone)  # equal radii stay a cone (design-26)
    objs = s.to_dict()["object"][-3:]
    assert objs[0] == CYLINDER and objs[1] == CONE and objs[2]["type"] == "cone"
    again = parse_scene(s.to_toml(), LABEL)
    assert again.content_hash() == s.content_hash() and again.objects == s.objects
    moved = scene_from_dict(set_path(d, "object[3].radius", 0.5000001), LABEL)
    assert moved.content_hash() != s.content_hash()


@pytest.mark.parametrize(("obj", "path"), [(CYLINDER, "object[0].radius"), (CONE, "object[0].base_radius"),
                                           (CONE, "object[0].apex_radius")])
def test_negative_radii_are_refused_with_the_nff_message(obj: dict[str, Any], path: str) -> None:
    d = set_path(with_object(obj), path, -0.5)
    assert_one_error(errors_of(d), path, NFF_NEGATIVE, "≥ 0")


def test_negative_sphere_radius_gets_the_nff_message() -> None:
    assert_one_error(errors_of(set_path(base(), "object[0].radius", -1.0)), "object[0].radius", NFF_NEGATIVE)


def test_cone_radii_not_both_zero_and_cylinder_radius_positive() -> None:
    assert_one_error(errors_of(with_object({**CONE, "base_radius": 0.0})), "object[0].base_radius", "not both 0")
    assert_one_error(errors_of(with_object({**CYLINDER, "radius": 0.0})), "object[0].radius", "> 0")


@pytest.mark.parametrize("obj", [CYLINDER, CONE])
def test_coincident_base_and_apex(obj: dict[str, Any]) -> None:
    assert_one_error(errors_of(with_object({**obj, "apex": [0.0, 0.0, 0.0]})), "object[0].apex", "coincides")
    # 1e-13 of the coordinates' scale is below the coincidence tolerance (1e-12), 1e-11 is not
    far = {**obj, "base": [1e6, 0.0, 0.0]}
    assert_one_error(errors_of(with_object({**far, "apex": [1e6 + 1e-7, 0.0, 0.0]})), "object[0].apex")
    scene_from_dict(with_object({**far, "apex": [1e6 + 1e-5, 0.0, 0.0]}), LABEL)


@pytest.mark.parametrize(("obj", "path", "value"), [
    (CYLINDER, "object[0].radius", 2e9), (CONE, "object[0].apex_radius", 2e9), (CYLINDER, "object[0].base[1]", 2e9),
    (CONE, "object[0].apex", [0.0, 1.0]), (CONE, "object[0].base_radius", "1"), (CYLINDER, "object[0].bogus", 1.0),
    (CONE, "object[0].radius", 1.0), (CYLINDER, "object[0].apex_radius", 1.0)])
def test_cylinder_and_cone_field_errors(obj: dict[str, Any], path: str, value: Any) -> None:
    assert_one_error(errors_of(set_path(with_object(obj), path, value)), path)


@pytest.mark.parametrize(("obj", "key"), [(CYLINDER, "radius"), (CYLINDER, "apex"), (CONE, "base_radius"),
                                          (CONE, "base")])
def test_cylinder_and_cone_required_fields(obj: dict[str, Any], key: str) -> None:
    d = with_object({k: v for k, v in obj.items() if k != key})
    assert_one_error(errors_of(d), f"object[0].{key}", "missing")


def test_zero_normal() -> None:
    d = set_path(base(), "object[1].normal", [0, 0, 0])
    assert_one_error(errors_of(d), "object[1].normal", "non-zero")


def test_non_planar_polygon() -> None:
    verts = [[0, 0, 0], [1, 0, 0], [1, 1, 0.1], [0, 1, 0]]
    assert_one_error(errors_of(set_path(base(), "object[2].vertices", verts)), "object[2].vertices",
                     "non-planar")


@pytest.mark.parametrize("verts", [
    [[0, 0, 0], [1, 1, 1], [2, 2, 2]],  # collinear
    [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]],  # collinear quad
    [[0, 0, 0], [1, 0, 0], [0.5, 1e-14, 0]],  # zero area up to rounding
])
def test_degenerate_polygon(verts: list[list[float]]) -> None:
    assert_one_error(errors_of(set_path(base(), "object[2].vertices", verts)), "object[2].vertices",
                     "degenerate", "zero area")


@pytest.mark.parametrize("verts", [
    [[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0]],  # consecutive
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]],  # first == last (closed by hand)
    [[0, 0, 0], [2, 0, 0], [1, 1, 0], [2, 2, 0], [0, 2, 0], [1, 1, 0]],  # non-consecutive repeat
    [[1, 1, 1], [1, 1, 1], [1, 1, 1]],  # all the same point
])
def test_coincident_vertices(verts: list[list[float]]) -> None:
    assert_one_error(errors_of(set_path(base(), "object[2].vertices", verts)), "object[2].vertices",
                     "coincide")


def test_self_intersecting_polygon() -> None:
    bow_tie = [[0, 0, 0], [3, 0, 0], [0, 1, 0], [1, 2, 0]]  # edges 1–2 and 3–0 cross; Newell area 1
    assert_one_error(errors_of(set_path(base(), "object[2].vertices", bow_tie)), "object[2].vertices",
                     "self-intersecting")


def test_polygon_vertex_errors_name_the_vertex() -> None:
    verts = [[0, 0, 0], [1, 0, 0], [1, math.nan, 0]]
    assert_one_error(errors_of(set_path(base(), "object[2].vertices", verts)), "object[2].vertices[2][1]",
                     "finite")


# ---------------------------------------------------------------------------------------------------------
# Camera


def test_zero_length_up() -> None:
    assert_one_error(errors_of(set_path(base(), "camera.up", [0, 0, 0])), "camera.up", "non-zero")


@pytest.mark.parametrize("up", [[0.0, -1.0, -5.0], [0.0, 2.0, 10.0]])
def test_up_parallel_to_view(up: list[float]) -> None:
    assert_one_error(errors_of(set_path(base(), "camera.up", up)), "camera.up", "parallel")


def test_eye_equals_look_at() -> None:
    assert_one_error(errors_of(set_path(base(), "camera.look_at", [0.0, 1.0, 5.0])), "camera.look_at",
                     "camera.eye")


@pytest.mark.parametrize("fov", [0.0, 180.0, -10.0, 200.0])
def test_fov_range(fov: float) -> None:
    assert_one_error(errors_of(set_path(base(), "camera.fov", fov)), "camera.fov", "0 < fov < 180")


@pytest.mark.parametrize("path, value", [
    ("camera.width", 0), ("camera.width", -5), ("camera.width", 16385), ("camera.height", 0),
    ("camera.height", 100000), ("camera.samples", 0), ("camera.samples", 65), ("scene.max_depth", 0),
    ("scene.max_depth", 33),
])
def test_integer_ranges(path: str, value: int) -> None:
    assert_one_error(errors_of(set_path(base(), path, value)), path, "integer in [")


# ---------------------------------------------------------------------------------------------------------
# Coefficients


@pytest.mark.parametrize("path, field", [
    ("material.m.ka", "material.m.ka"), ("material.m.kd", "material.m.kd"),
    ("material.m.ks", "material.m.ks"), ("material.m.kr", "material.m.kr"),
    ("material.m.kt", "material.m.kt"),
    ("material.m.n", "material.m.n"), ("material.m.ior", "material.m.ior"),
])
def test_negative_coefficients(path: str, field: str) -> None:
    assert_one_error(errors_of(set_path(base(), path, -0.5)), field, "expected a number")


@pytest.mark.parametrize("path, field", [
    ("material.m.color", "material.m.color[1]"), ("light[0].intensity", "light[0].intensity[1]"),
    ("light[0].attenuation", "light[0].attenuation[1]"), ("scene.ambient", "scene.ambient[1]"),
    ("scene.background", "scene.background[1]"),
])
def test_negative_colours_and_attenuation(path: str, field: str) -> None:
    assert_one_error(errors_of(set_path(base(), path, [0.5, -0.1, 0.5])), field, "≥ 0")


@pytest.mark.parametrize("key", ["n", "ior"])
def test_n_and_ior_must_be_positive(key: str) -> None:
    d = set_path(base(), f"material.m.{key}", 0.0)
    if key == "ior":  # ior 0 is accepted where kt = 0 (unused there; NFF/SPD write it), refused where kt > 0
        scene_from_dict(d)
        d = set_path(d, "material.m.kt", 0.5)
    assert_one_error(errors_of(d), f"material.m.{key}", "> 0")
    assert_one_error(errors_of(set_path(base(), f"material.m.{key}", -1.0)), f"material.m.{key}", "")


def test_kt_at_most_one() -> None:
    assert_one_error(errors_of(set_path(base(), "material.m.kt", 1.5)), "material.m.kt", "kt ≤ 1")


def test_all_zero_attenuation() -> None:
    assert_one_error(errors_of(set_path(base(), "light[0].attenuation", [0, 0, 0])), "light[0].attenuation",
                     "not all zero")


# ---------------------------------------------------------------------------------------------------------
# Names


@pytest.mark.parametrize("name", ["Hard-Shadows", "hard shadows", "hard_shadows", "", "abc\n", "ünï"])
def test_bad_scene_name(name: str) -> None:
    assert_one_error(errors_of(set_path(base(), "scene.name", name)), "scene.name", "[a-z0-9-]+")


@pytest.mark.parametrize("name", ["a b", "red\n", "x.y"])
def test_bad_material_name(name: str) -> None:
    d = base()
    d["material"][name] = d["material"]["m"]
    errors = errors_of(d)
    assert any(e.field == f"material.{name}" and "letters" in e.message for e in errors)


def test_missing_name_without_stem() -> None:
    d = set_path(base(), "scene.name", DELETE)
    assert_one_error(errors_of(d), "scene.name", "missing")


# ---------------------------------------------------------------------------------------------------------
# Missing required fields


@pytest.mark.parametrize("path, field", [
    ("camera", "camera"), ("camera.eye", "camera.eye"), ("camera.look_at", "camera.look_at"),
    ("camera.fov", "camera.fov"), ("camera.width", "camera.width"), ("camera.height", "camera.height"),
    ("material", "material"), ("material.m.color", "material.m.color"), ("object", "object"),
    ("object[0].type", "object[0].type"), ("object[0].material", "object[0].material"),
    ("object[0].center", "object[0].center"), ("object[0].radius", "object[0].radius"),
    ("object[1].point", "object[1].point"), ("object[1].normal", "object[1].normal"),
    ("object[2].vertices", "object[2].vertices"), ("light[0].position", "light[0].position"),
])
def test_missing_required(path: str, field: str) -> None:
    e = assert_one_error(errors_of(set_path(base(), path, DELETE)), field)
    assert "missing" in e.message


def test_empty_object_list() -> None:
    assert_one_error(errors_of(set_path(base(), "object", [])), "object", "at least one")


# ---------------------------------------------------------------------------------------------------------
# Files, collection of errors


def test_every_error_of_a_file_is_reported() -> None:
    d = base()
    d = set_path(d, "camera.fov", -1.0)
    d = set_path(d, "object[0].radius", 0.0)
    d = set_path(d, "material.m.ka", -1.0)
    d = set_path(d, "scene.bogus", 1)
    fields = {e.field for e in errors_of(d)}
    assert {"camera.fov", "object[0].radius", "material.m.ka", "scene.bogus"} <= fields
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, LABEL)
    assert str(info.value).count(f"{LABEL}: ") == len(info.value.errors)
    assert info.value.file == LABEL


def test_file_not_found(tmp_path: Path) -> None:
    with pytest.raises(SceneError) as info:
        load_scene(tmp_path / "nope.toml")
    assert "file not found" in str(info.value) and "nope.toml" in info.value.file


def test_invalid_toml(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("[scene\nname = 1", encoding="utf-8")
    with pytest.raises(SceneError) as info:
        load_scene(p)
    assert str(p) in str(info.value) and "not valid TOML" in str(info.value)


def test_not_utf8(tmp_path: Path) -> None:
    p = tmp_path / "latin1.toml"
    p.write_bytes(b"[scene]\ndescription = \"caf\xe9\"\n")
    with pytest.raises(SceneError) as info:
        load_scene(p)
    assert "cannot read" in str(info.value)


# ---------------------------------------------------------------------------------------------------------
# Scene files: the suffix decides the reader, directories collect every format's files


def test_unknown_suffix_names_the_file_and_the_suffixes(tmp_path: Path) -> None:
    p = tmp_path / "scene.txt"
    p.write_text(dict_to_toml(base()), encoding="utf-8")  # valid TOML: the suffix alone decides
    with pytest.raises(SceneError) as info:
        load_scene(p)
    assert info.value.file == str(p) and str(info.value).startswith(f"{p}: not a scene file")
    assert all(suffix in str(info.value) for suffix in READERS) and "'.txt'" in str(info.value)
    (tmp_path / "SHOUT.TOML").write_text(dict_to_toml(base()), encoding="utf-8")
    assert load_scene(tmp_path / "SHOUT.TOML").name == "t"  # suffixes match in any case


def test_load_scene_dispatches_on_the_suffix(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A format is one line of the table: load_scene hands that reader the text, label, stem and path."""
    from harness.scene import files

    assert READERS[".toml"] is parse_scene and SCENE_PATTERNS == tuple(f"*{s}" for s in READERS)
    seen = []

    def reader(text: str, label: str, default_name: str | None = None, source: Path | None = None) -> Scene:
        seen.append((text, label, default_name, source))
        return scene_from_dict(base(), label, default_name=default_name, source=source)

    monkeypatch.setitem(files.READERS, ".fmt", reader)
    p = tmp_path / "odd.fmt"
    p.write_text("whatever the format says", encoding="utf-8")
    assert load_scene(p).source == p
    assert seen == [("whatever the format says", str(p), "odd", p)]


def test_collect_scene_files(tmp_path: Path) -> None:
    for name in ("b.toml", "a.toml", "rtbench.toml", "notes.txt"):
        (tmp_path / name).write_text(dict_to_toml(base()), encoding="utf-8")
    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "c.toml").write_text("", encoding="utf-8")
    named = tmp_path / "sub" / "named.txt"  # a file named directly is taken as given (load_scene judges it)
    # sorted; neither the project file nor a folder; not recursive
    assert scene_files_in(tmp_path) == [tmp_path / "a.toml", tmp_path / "b.toml"]
    assert collect_scene_files([tmp_path, str(named)]) == [tmp_path / "a.toml", tmp_path / "b.toml", named]


# ---------------------------------------------------------------------------------------------------------
# Serialisation


def _strip(s: Scene) -> Scene:
    return replace(s, source=None)


def test_to_toml_round_trip_base() -> None:
    d = base()
    d["thresholds"] = {"povray": {"psnr": 40.0, "flip_mean": 0.02}}
    d["scene"]["description"] = 'quotes " and \\ backslash, tab\t, ünïcode'
    s = scene_from_dict(d, LABEL)
    again = parse_scene(s.to_toml(), "again")
    assert _strip(again) == _strip(s)
    assert again.content_hash() == s.content_hash()


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_to_toml_round_trip_canonical(path: Path) -> None:
    s = load_scene(path)
    again = parse_scene(s.to_toml(), "again")
    assert _strip(again) == _strip(s)
    assert again.to_dict() == s.to_dict()


def test_content_hash_stable_under_reformatting() -> None:
    a = parse_scene(dict_to_toml(base()), "a")
    # the same content: reordered tables and keys, comments, inline tables, other number spellings
    text = """
# a comment
[[object]]
material = "m"
type = "sphere"
radius = 1         # integer spelling
center = [0, 1.0, 0e0]

[[object]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
material = "m"

[[object]]
type = "polygon"
material = "m"
vertices = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]

[material.m]
ior = 1.0
kt = 0.0
kr = 0.0
n = 2e1
ks = 0.2
kd = 0.7
ka = 0.1
color = [0.5, 0.5, 0.5]

[camera]
samples = 1
height = 24
width = 32
fov = 40
up = [0, 1, 0]
look_at = [0, 0, 0]
eye = [0, 1, 5]

[[light]]
position = [2, 5, 3]
intensity = [1, 1, 1]

[scene]
background = [0.0, 0.0, 0.0]
ambient = [1e-1, 0.1, 0.1]
max_depth = 3
description = "d"
name = "t"

[thresholds.povray]
psnr = 30.0
"""
    b = parse_scene(text, "b")
    assert b.content_hash() == a.content_hash()  # thresholds are not content


@pytest.mark.parametrize("path, value", [
    ("object[0].radius", 1.0000001), ("material.m.kd", 0.71), ("camera.width", 33), ("light[0].position",
                                                                                    [2.0, 5.0, 3.5]),
    ("scene.description", "other"), ("scene.max_depth", 4),
])
def test_content_hash_changes_with_content(path: str, value: Any) -> None:
    a = scene_from_dict(base(), LABEL).content_hash()
    b = scene_from_dict(set_path(base(), path, value), LABEL).content_hash()
    assert a != b and len(a) == 64


def test_content_hash_changes_with_object_order() -> None:
    d = base()
    d["object"] = list(reversed(d["object"]))
    assert scene_from_dict(d, LABEL).content_hash() != scene_from_dict(base(), LABEL).content_hash()


# ---------------------------------------------------------------------------------------------------------
# The canonical scenes


def test_canonical_scene_set() -> None:
    names = {p.stem for p in SCENES}
    assert len(SCENES) >= 12
    assert REQUIRED_SCENES <= names


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_canonical_scene_validates(path: Path) -> None:
    s = load_scene(path)
    assert s.name == path.stem
    assert s.description and "\n" not in s.description
    assert (s.camera.width, s.camera.height) == (320, 240)
    assert s.max_depth <= 5 or s.name.startswith("facing-mirrors")
    assert len(s.objects) <= 80  # the checkerboards stay ≤ 64 quads
    for m in s.materials.values():  # kr never falls back to ks silently: every file writes kr
        assert "kr" in path.read_text(encoding="utf-8")
        assert m.kt <= 1


def test_canonical_scenes_exercise_their_features() -> None:
    by = {p.stem: load_scene(p) for p in SCENES}
    assert by["attenuation"].uses_attenuation
    clamps = [li for li in by["attenuation"].lights if li.attenuation[0] < 1.0]
    assert clamps, "some light must have c1 + c2 d + c3 d² < 1 near it (the min(1, ·) clamp)"
    assert by["transparent-shadow"].uses_transparent_shadows and by["transparent-shadow"].max_depth == 1
    assert by["facing-mirrors"].uses_reflection and by["facing-mirrors"].max_depth >= 8
    att = by["facing-mirrors-attenuated"]
    assert att.uses_ray_attenuation and att.ray_attenuation == (1.0, 0.1, 0.0)
    assert [n for n, s in by.items() if s.ray_attenuation is not None] == ["facing-mirrors-attenuated"]
    for name in ("glass-sphere", "cornell-box", "whitted-1980", "total-internal-reflection",
                 "tir-reflective-prism"):
        assert by[name].uses_refraction, name
    # TIR with kr > 0: glass that reflects too (issue 13: no canonical scene exercised it)
    assert any(m.kr > 0 and m.kt > 0 and m.ior > 1 for m in by["tir-reflective-prism"].used_materials())
    amb = by["ambient-diffuse"]
    assert all(m.ks == 0 and m.kr == 0 and m.kt == 0 for m in amb.used_materials())
    assert sorted(m.n for m in by["blinn-phong-exponents"].used_materials()) == [5, 20, 50, 150, 500]
    assert len(by["coloured-lights"].lights) == 2
    whitted_quads = [o for o in by["whitted-1980"].objects if isinstance(o, Polygon)]
    assert 0 < len(whitted_quads) <= 64
    # issue 26: a concave polygon of 100+ vertices (SPD's gears have 144-vertex faces)
    big = [o for o in by["concave-gear"].objects if isinstance(o, Polygon) and len(o.vertices) >= 100]
    assert len(big) == 1
    v = [tuple(map(float, p)) for p in big[0].vertices]
    turns = [(b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])  # its plane is z = const
             for a, b, c in zip(v, v[1:] + v[:1], v[2:] + v[:2], strict=True)]
    assert min(turns) < 0 < max(turns)  # reflex vertices: concave


def test_make_scenes_reproduces_the_files() -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "make_scenes.py"), "--check"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_ray_attenuation_is_optional_and_off_by_default() -> None:
    """Off: absent from the canonical dict, so every existing scene keeps its dict and content hash."""
    off = scene_from_dict(base(), LABEL)
    assert off.ray_attenuation is None and "ray_attenuation" not in off.to_dict()["scene"]
    on = scene_from_dict(set_path(base(), "scene.ray_attenuation", [1.0, 0.2, 0.05]), LABEL)
    assert on.ray_attenuation == (1.0, 0.2, 0.05) and on.content_hash() != off.content_hash()
    back = parse_scene(on.to_toml(), LABEL)
    assert back.ray_attenuation == on.ray_attenuation and back.content_hash() == on.content_hash()
    assert not on.uses_ray_attenuation  # base() has no kr/kt: nothing to attenuate
    mirror = set_path(set_path(base(), "scene.ray_attenuation", [1.0, 0.2, 0.0]), "material.m.kr", 0.5)
    assert scene_from_dict(mirror, LABEL).uses_ray_attenuation


@pytest.mark.parametrize("value,expected", [
    ([1.0, 0.0], "array of 3 numbers"), ([1.0, -0.1, 0.0], "≥ 0"), ([0.0, 0.0, 0.0], "not all zero"),
    ("far", "array of 3 numbers")])
def test_ray_attenuation_validation_names_file_and_field(value: Any, expected: str) -> None:
    errs = errors_of(set_path(base(), "scene.ray_attenuation", value))
    assert errs and all(e.file == LABEL for e in errs)
    assert any(e.field.startswith("scene.ray_attenuation") and expected in e.message for e in errs), errs


def test_ray_attenuation_weight() -> None:
    from harness.scene import ray_attenuation_at_infinity, ray_attenuation_weight

    assert ray_attenuation_weight((1.0, 0.1, 0.0), 5.0) == pytest.approx(1 / 1.5)
    assert ray_attenuation_weight((0.5, 0.0, 0.0), 3.0) == 1.0  # min(1, ·)
    assert ray_attenuation_weight((1.0, 0.0, 0.01), math.inf) == 0.0
    assert ray_attenuation_at_infinity((4.0, 0.0, 0.0)) == 0.25 and ray_attenuation_at_infinity((0.5, 0, 0)) == 1.0
