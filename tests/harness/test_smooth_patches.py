"""Smooth patches in the scene model and the converters (issue 26; README "Smooth patches"): polygon ``normals``
validated, kept raw in the dict and the hash, written unit and mirrored by the POV-Ray converter (smooth_triangle,
a ``mesh`` for triangles POV-Ray would drop), as a PLY with unit vertex normals by the Mitsuba converter, and the
shared canonical triangulation."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from harness.engines.base import RenderSettings
from harness.engines.mitsuba import converter as mi_conv
from harness.engines.povray import converter as pov_conv
from harness.scene import Polygon, SceneError, load_scene, scene_from_dict
from harness.scene.triangulate import triangulate
from reference_tracer.triangulate import ear_clip

ROOT = Path(__file__).resolve().parents[2]
QUAD = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]
RAW = [[-1.0, -1.0, 2.0], [2.0, -2.0, 4.0], [0.5, 0.5, 0.5], [-3.0, 3.0, 3.0]]


def scene(normals: Any = RAW, vertices: Any = QUAD) -> dict[str, Any]:
    obj: dict[str, Any] = {"type": "polygon", "material": "m", "vertices": vertices}
    if normals is not None:
        obj["normals"] = normals
    return {"scene": {"name": "t", "max_depth": 2},
            "camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov": 40, "width": 32,
                       "height": 24},
            "light": [{"position": [3, 4, 5], "intensity": [1, 1, 1]}],
            "material": {"m": {"color": [0.8, 0.3, 0.2], "ks": 0.5, "kr": 0.3}},
            "object": [obj]}


def errors(d: dict[str, Any]) -> list[str]:
    with pytest.raises(SceneError) as exc:
        scene_from_dict(d, "t")
    return [f"{e.field}: {e.message}" for e in exc.value.errors]


def test_normals_are_kept_raw_in_the_dict_toml_and_hash() -> None:
    s = scene_from_dict(scene(), "t")
    poly = s.objects[0]
    assert isinstance(poly, Polygon) and poly.normals == tuple(tuple(n) for n in RAW)
    assert s.to_dict()["object"][0]["normals"] == RAW  # as given, not normalised (every engine normalises)
    again = scene_from_dict(__import__("tomllib").loads(s.to_toml()), "t")
    assert again.content_hash() == s.content_hash()
    flat = scene_from_dict(scene(normals=None), "t")
    assert "normals" not in flat.to_dict()["object"][0] and flat.content_hash() != s.content_hash()
    unit = scene_from_dict(scene(normals=[list(np.array(n) / np.linalg.norm(n)) for n in RAW]), "t")
    assert unit.content_hash() != s.content_hash()  # the raw lengths are part of the scene as written
    assert s.uses_smooth_shading and not flat.uses_smooth_shading


@pytest.mark.parametrize("normals, field, words", [
    (RAW[:3], "object[0].normals", "4 [x, y, z] normals"),
    ([*RAW[:3], [0.0, 0.0, 0.0]], "object[0].normals[3]", "non-zero"),
    ([*RAW[:3], [1e-160, 0.0, 0.0]], "object[0].normals[3]", "non-zero"),
    ([*RAW[:3], [math.inf, 0.0, 1.0]], "object[0].normals[3][0]", "finite"),
    ([*RAW[:3], [2e9, 0.0, 1.0]], "object[0].normals[3][0]", "≤ 1e+09"),
    ([*RAW[:3], [1.0, 0.0]], "object[0].normals[3]", "3 numbers"),
    ("up", "object[0].normals", "normals"),
])
def test_bad_normals_name_the_field(normals: Any, field: str, words: str) -> None:
    errs = errors(scene(normals=normals))
    assert len(errs) == 1 and errs[0].startswith(field + ":") and words in errs[0], errs


def test_the_canonical_triangulation_is_shared() -> None:
    # an L (concave) and the canonical scene's polygons: the harness entry point is the reference's ear clipping
    ell = [(0.0, 0.0, 1.0), (2.0, 0.0, 1.0), (2.0, 1.0, 1.0), (1.0, 1.0, 1.0), (1.0, 2.0, 1.0), (0.0, 2.0, 1.0)]
    assert triangulate(Polygon(vertices=tuple(ell), material="m")) == ear_clip(ell)
    assert mi_conv.triangulate is triangulate  # Mitsuba's converter uses the shared one
    s = load_scene(ROOT / "scenes" / "smooth-patches.toml")
    caps = [o for o in s.objects if isinstance(o, Polygon) and len(o.vertices) > 4]
    assert caps and all(len(triangulate(o)) == len(o.vertices) - 2 for o in caps)


def test_povray_writes_unit_mirrored_smooth_triangles() -> None:
    s = scene_from_dict(scene(), "t")
    text = pov_conv.convert(s).text
    assert text.count("smooth_triangle {") == 2 and "union {" in text and "mesh {" not in text
    normals = pov_conv.unit_normals(s.objects[0])  # type: ignore[arg-type]
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=0, atol=1e-15)
    n0 = pov_conv.pov_point(normals[0])
    assert pov_conv.vec(n0) in text  # z mirrored like the points


def test_povray_keeps_triangles_it_would_drop_in_a_mesh() -> None:
    # vertex normals on both sides of the face: POV-Ray's smooth_triangle flags such a triangle degenerate
    assert pov_conv.straddles([(0, 0, 1), (0, 0, 1), (0, 0, -1)], (0, 0, 1))
    assert not pov_conv.straddles([(0, 0, 1), (0.5, 0, 1), (0, 0.5, 1)], (0, 0, 1))
    assert not pov_conv.straddles([(0, 0, -1), (0, 0, -1), (0, 0.1, -1)], (0, 0, 1))
    s = scene_from_dict(scene(normals=[[0, 0, 1], [0, 0, 1], [0, 0, -1], [0, 0, 1]]), "t")
    text = pov_conv.convert(s).text
    assert "mesh {" in text and text.count("smooth_triangle {") == 2


def test_mitsuba_writes_unit_vertex_normals_and_shades_with_them() -> None:
    s = scene_from_dict(scene(), "t")
    ms = mi_conv.lecture_scene(s, RenderSettings())
    ply = next(v for k, v in ms.files.items() if k.startswith("smooth_"))
    header, body = ply.split("end_header\n")
    assert "property float nx" in header
    rows = [list(map(float, line.split())) for line in body.splitlines() if len(line.split()) == 6]
    n = np.array([r[3:] for r in rows])
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-15)
    assert np.allclose(n, np.array(RAW) / np.linalg.norm(RAW, axis=1, keepdims=True), rtol=0, atol=1e-15)
    assert "shading_normals" in ms.xml()
    flat = mi_conv.lecture_scene(scene_from_dict(scene(normals=None), "t"), RenderSettings())
    assert "shading_normals" not in flat.xml()  # a flat scene keeps the kernel it always had


def test_smooth_meshes_reach_both_converters_with_unit_normals(tmp_path: Path) -> None:
    from tests import meshgen

    v, t = meshgen.icosphere(1)
    n = v * 3.0  # raw, length 3
    meshgen.write_ply(tmp_path / "s.ply", v, t, normals=n)
    d = scene(normals=None)
    d["object"] = [{"type": "mesh", "file": "s.ply", "material": "m", "smooth": True}]
    s = scene_from_dict(d, "t", source=tmp_path / "t.toml")
    assert s.uses_smooth_shading
    text = pov_conv.convert(s).text
    block = text[text.index("normal_vectors"):text.index("face_indices")]
    rows = [row.strip().strip(",<>") for row in block.splitlines()[1:] if row.strip() not in ("}", "")]
    vecs = np.array([[float(c) for c in row.split(",")] for row in rows])
    assert vecs.shape == (len(v), 3) and np.allclose(np.linalg.norm(vecs, axis=1), 1.0, atol=1e-15)
    ms = mi_conv.lecture_scene(s, RenderSettings())
    assert "shading_normals" in ms.xml() and 'name="face_normals" value="false"' in ms.xml()
    ply = next(iter(ms.files.values()))
    assert "property float nx" in ply
