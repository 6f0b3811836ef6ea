"""The NFF reader (harness/scene/nff_format.py): every entity as NFF.TXT defines it and SPD writes it, the
mapping to the lecture model, errors with file and line, and a fuzz test."""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest

from harness.scene import SceneError, load_scene
from harness.scene.files import SCENE_PATTERNS, scene_files_in
from harness.scene.nff_format import DEFAULT_FILL, NffOptions, nff_to_dict, parse_nff

VIEW = "v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 32 32\n"
#: An SPD-like file: comment lines, hither, one light, a material with Shine 100000 and ior 0 (tetra.c's).
SPD_LIKE = ("# tetra -s 1\n" + VIEW + "b 0.078 0.361 0.753\nl 1.86 8.7 -3.1\nf 1 0.75 0.33 1 0 100000 0 0\n"
            "p 3\n0 0 0\n1 0 0\n0 1 0\np 3\n0 0 -1\n1 0 -1\n0 1 -1\n")


def _errors(text: str) -> list[str]:
    with pytest.raises(SceneError) as info:
        parse_nff(text, "x.nff", default_name="x")
    return [str(e) for e in info.value.errors]


def test_spd_like_file_maps_as_documented():
    d, notes = nff_to_dict(SPD_LIKE, "x.nff", default_name="Tetra_1")
    assert d["scene"]["name"] == "tetra-1" and d["scene"]["max_depth"] == 5
    rule = math.sqrt(1) / 2  # Haines: sqrt(L)/(2L), L = 1
    assert d["scene"]["ambient"] == [rule] * 3 and d["light"][0]["intensity"] == [rule] * 3
    assert d["scene"]["background"] == [0.078, 0.361, 0.753]
    assert d["material"] == {"f1": {"color": [1.0, 0.75, 0.33], "ka": 1.0, "kd": 1.0, "ks": 0.0, "n": 4e5,
                                    "kr": 0.0, "kt": 0.0, "ior": 0.0}}
    cam = d["camera"]
    assert (cam["width"], cam["height"]) == (32, 32)
    # NFF's angle spans the centres of the first and last rows: tan(fov/2) = tan(angle/2)·H/(H − 1)
    assert math.tan(math.radians(cam["fov"]) / 2) == pytest.approx(math.tan(math.radians(20)) * 32 / 31, rel=1e-15)
    assert [o["type"] for o in d["object"]] == ["polygon", "polygon"]
    scene = parse_nff(SPD_LIKE, "x.nff", default_name="tetra")
    assert scene.materials["f1"].n == 4e5 and scene.materials["f1"].ior == 0.0  # ior 0 where T = 0 accepted


def test_light_colour_scales_the_rule_and_two_lights():
    d, _ = nff_to_dict(VIEW + "l 0 5 0\nl 1 2 3 0.5 1 0\ns 0 0 0 1\n", "x.nff")
    rule = math.sqrt(2) / 4
    assert d["light"][0]["intensity"] == [rule] * 3
    assert d["light"][1]["intensity"] == [0.5 * rule, rule, 0.0]
    assert d["scene"]["ambient"] == [rule] * 3


def test_overrides():
    opts = NffOptions(light_intensity=0.8, ambient=0.1, shine_to_n=1.0, max_depth=3)
    d, _ = nff_to_dict(VIEW + "l 0 5 0\nf 1 1 1 0.5 0.5 20 0 1\ns 0 0 0 1\n", "x.nff", options=opts)
    assert d["light"][0]["intensity"] == [0.8] * 3 and d["scene"]["ambient"] == [0.1] * 3
    assert d["material"]["f1"]["n"] == 20.0 and d["scene"]["max_depth"] == 3


def test_project_file_nff_table(tmp_path: Path):
    (tmp_path / "rtbench.toml").write_text("[nff]\nlight_intensity = 0.25\nambient = 0.0\n")
    f = tmp_path / "a.nff"
    f.write_text(VIEW + "l 0 5 0\ns 0 0 0 1\n")
    scene = load_scene(f)
    assert scene.lights[0].intensity == (0.25, 0.25, 0.25) and scene.ambient == (0.0, 0.0, 0.0)
    (tmp_path / "rtbench.toml").write_text("[nff]\nlight = 1\n")
    with pytest.raises(SceneError, match=r"rtbench.toml: nff.light: unknown key"):
        load_scene(f)


def test_comments_anywhere_no_hither_objects_before_f_and_c_on_one_line():
    text = ("v # the view\nfrom 0 0 5 #eye\nat 0 0 0\nup 0 1 0\nangle 40\n"  # no hither, no resolution
            "s 0 0 0 1 # before any f\nc 0 0 0 1 0 1 0 1\nc 0 0 0 1\n 0 1 0 0.5\n"
            "pp 3\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 2\n")
    d, _ = nff_to_dict(text, "x.nff")
    assert (d["camera"]["width"], d["camera"]["height"]) == (512, 512)
    assert d["material"] == {"default": {"color": list(DEFAULT_FILL[:3]), "ka": 1.0, "kd": 1.0, "ks": 0.0,
                                         "n": 4.0, "kr": 0.0, "kt": 0.0, "ior": 1.0}}
    sphere, cyl, cone, patch = d["object"]
    assert sphere == {"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 1.0, "material": "default"}
    assert cyl == {"type": "cylinder", "base": [0.0, 0.0, 0.0], "apex": [0.0, 1.0, 0.0], "radius": 1.0,
                   "material": "default"}
    assert cone == {"type": "cone", "base": [0.0, 0.0, 0.0], "base_radius": 1.0, "apex": [0.0, 1.0, 0.0],
                    "apex_radius": 0.5, "material": "default"}
    assert patch["type"] == "polygon" and patch["normals"] == [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]


def test_full_load_of_cylinders_and_cones():
    scene = parse_nff(VIEW + "c 0 0 0 1 0 1 0 1\nc 0 0 0 1 0 1 0 0\n", "x.nff")
    assert [o.type for o in scene.objects] == ["cylinder", "cone"]


def test_full_load_of_polygonal_patches():
    scene = parse_nff(VIEW + "pp 3\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 2\n", "x.nff")
    assert scene.to_dict()["object"][0]["normals"] == [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]


def test_a_run_mixing_patches_and_flat_polygons_keeps_every_polygon_in_order():
    """Consecutive ``pp`` and ``p`` entities are one run of polygons: stored as sets split where normals start or
    stop (a set has normals for all its polygons or none), never dropping one; the TOML form hashes the same."""
    pp = "pp 3\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 2\n"
    flat = "p 3\n0 0 1\n1 0 1\n0 1 1\n"
    scene = parse_nff(VIEW + pp + flat + flat + pp, "x.nff")
    objs = scene.to_dict()["object"]
    assert [("normals" in o) for o in objs] == [True, False, False, True]
    assert [o["vertices"][0][2] for o in objs] == [0.0, 1.0, 1.0, 0.0]
    from harness.scene import parse_scene

    again = parse_scene(scene.to_toml(), "x.toml")
    assert again.content_hash() == scene.content_hash()
    assert [("normals" in o) for o in again.to_dict()["object"]] == [True, False, False, True]


def test_concave_polygon_of_144_vertices_printed_with_g():
    # a star of 72 points (144 vertices), concave, far from the origin, printed with %g (six digits): the rounding
    # (≤ 5e-6·1235 ≈ 6e-3) is far above the TOML bound 1e-6·extent (≈ 2e-6), within PRINTED_PLANAR_TOL·M
    verts = []
    for i in range(144):
        a = 2 * math.pi * i / 144
        r = 1.0 if i % 2 == 0 else 0.4
        verts.append((1234.5 + r * math.cos(a), 77.7 + r * math.sin(a), -1234.5 + 0.3 * r * math.cos(a)))
    text = VIEW + "p 144\n" + "".join("{:g} {:g} {:g}\n".format(*v) for v in verts)
    scene = parse_nff(text, "x.nff")
    assert len(scene.objects[0].vertices) == 144


def test_nff_files_are_scene_files(tmp_path: Path):
    assert "*.nff" in SCENE_PATTERNS
    (tmp_path / "a.nff").write_text(SPD_LIKE)
    (tmp_path / "b.toml").write_text("")
    assert [p.name for p in scene_files_in(tmp_path)] == ["a.nff", "b.toml"]
    assert load_scene(tmp_path / "a.nff").name == "a"


def test_hither_and_aspect_notes():
    scene = parse_nff(VIEW.replace("hither 1", "hither 4.5").replace("32 32", "32 24") + "s 0 0 0 1\n", "x.nff")
    assert any("hither 4.5: 1 object is nearer" in n for n in scene.notes)
    assert any("not square" in n and "vertical" in n for n in scene.notes)
    assert parse_nff(VIEW + "s 0 0 0 1\n", "x.nff").notes == ()


@pytest.mark.parametrize("text, expected", [
    (VIEW + "p 4\n0 0 0\n1 0 0\n1 1 0\ns 0 0 0 1\n", 'x.nff:8: "p 4": expected 4 vertices, found 3 before "s"'),
    (VIEW + "p 3\n0 0 0\n1 0 0\n1 1\n", 'x.nff:8: "p 3": expected 3 vertices, found 8 numbers (2 vertices and 2 '
                                        'more) before the end of the file'),
    (VIEW + "s 0 0 1\n", 'x.nff:8: "s": expected 4 numbers (x y z radius), found 3 numbers before the end'),
    (VIEW + "s 0 0 0 -1\n", "x.nff:8: \"s\": radius -1: expected ≥ 0; NFF's negative radii"),
    (VIEW + "s 0 0 0 1x\n", 'x.nff:8: "1x": expected a number'),
    (VIEW + "s 0 0 0 nan\n", 'x.nff:8: "nan": expected a finite number'),
    (VIEW + "s 0 0 0 -inf\n", 'x.nff:8: "-inf": expected a finite number'),
    (VIEW + "q 1\n", 'x.nff:8: "q": unknown entity; expected one of v, b, l, f, c, s, p, pp'),
    (VIEW + "p 1e9\n0 0 0\n", 'x.nff:8: "p 1000000000": expected 1000000000 vertices, found 1'),
    (VIEW + "p 1e12\n0 0 0\n", 'x.nff:8: "p 1e+12": expected a whole vertex count in [3, 2147483647]'),
    (VIEW + "p 2.5\n", 'x.nff:8: "p 2.5": expected a whole vertex count in [3,'),
    (VIEW + "l 1 2 3 4\ns 0 0 0 1\n", 'x.nff:8: "l": expected 3 numbers (X Y Z) or 6'),
    (VIEW + "f 1 1 1 1 0 1 0.5 0\ns 0 0 0 1\n", 'x.nff:8: "f": index_of_refraction 0: expected > 0 where T > 0'),
    ("from 0 0 1\n", 'x.nff:1: "from": outside a view entity'),
    ("1 2 3\n", 'x.nff:1: "1": expected an entity keyword'),
    ("s 0 0 0 1\n", 'x.nff: no view entity "v"'),
    ("", "x.nff: empty NFF file"),
    ("v\nfrom 0 0 1\nat 0 0 0\nup 0 1 0\ns 0 0 0 1\n", 'x.nff:1: "v": missing "angle"'),
    (VIEW.replace("32 32", "32 1") + "s 0 0 0 1\n", 'x.nff:1: "resolution": expected whole numbers W ≥ 1 and H ≥ 2'),
])
def test_errors_name_file_line_and_what_was_expected(text: str, expected: str):
    errors = _errors(text)
    assert errors[0].startswith(expected), errors


def test_validator_errors_name_the_nff_line_and_entity():
    errors = _errors(VIEW + "s 0 0 0 1\np 3\n0 0 0\n1 0 0\n2 0 0\n")
    assert errors[0].startswith('x.nff:9: "p 3" (object[1].vertices): degenerate polygon'), errors


def test_validate_cli_exit_2_without_traceback(tmp_path: Path, capsys):
    from harness.cli import main

    f = tmp_path / "x.nff"
    f.write_text(VIEW + "p 4\n0 0 0\n1 0 0\n1 1 0\ns 0 0 0 1\n")
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert f'{f}:8: "p 4": expected 4 vertices, found 3 before "s"' in err and "Traceback" not in err


# ---------------------------------------------------------------------------------------------------------
# Fuzz: mutated NFF files raise nothing but SceneError

_SEEDS = [SPD_LIKE, VIEW + "l 0 5 0 1 1 1\nf 1 0 0 0.7 0.3 20 0.5 1.5\ns 0 0 0 1\nc 0 0 0 1 0 1 0 0.5\n"
          "pp 3\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\np 4\n-2 -1 -2\n2 -1 -2\n2 -1 2\n-2 -1 2\n"]
_GARBAGE = ["nan", "inf", "-inf", "1e400", "-1e400", "0x10", "1_0", "", "--1", ".", "e5", "1e", "p", "pp", "v",
            "999999999999", "-3", "0", "1e-400", "\x00", "\xff", "é", "#", "\n", "from", "4294967299", "3.000001"]


def _mutate(rng: random.Random, text: str) -> str:
    tokens = text.split(" ") if rng.random() < 0.3 else text.replace("\n", " \n ").split(" ")
    for _ in range(rng.randint(1, 4)):
        if not tokens:
            break
        k = rng.randrange(len(tokens))
        op = rng.randrange(7)
        if op == 0:
            del tokens[k]
        elif op == 1:
            tokens.insert(k, tokens[k])
        elif op == 2:
            m = rng.randrange(len(tokens))
            tokens[k], tokens[m] = tokens[m], tokens[k]
        elif op == 3:
            tokens[k] = rng.choice(_GARBAGE)
        elif op == 4:
            tokens = tokens[:k]
        elif op == 5:
            tokens[k] = str(rng.choice([10**12, 2**31, 2**63, 10**300, -(10**9)]))
        else:
            tokens.insert(k, "".join(chr(rng.randrange(256)) for _ in range(rng.randint(1, 8))))
    return " ".join(tokens)


def test_fuzz_raises_only_scene_error():
    rng = random.Random(26)
    cases = [""] + [_mutate(rng, rng.choice(_SEEDS)) for _ in range(2400)]
    cases += ["".join(chr(rng.randrange(256)) for _ in range(rng.randint(1, 200))) for _ in range(100)]
    outcomes = {"ok": 0, "error": 0}
    for text in cases:
        for form in (text, text.encode("utf-8", "surrogateescape")):
            try:
                nff_to_dict(form, "fuzz.nff")
                parse_nff(form, "fuzz.nff")
                outcomes["ok"] += 1
            except SceneError as exc:
                assert exc.errors and all(str(e).startswith("fuzz.nff") for e in exc.errors)
                outcomes["error"] += 1
    assert outcomes["error"] > 1000 and outcomes["ok"] > 50, outcomes
