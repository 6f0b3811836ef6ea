"""Mitsuba's mesh path (harness/engines/mitsuba/converter.py): one PLY per (mesh, material), in vertex order."""

from __future__ import annotations

import io

import numpy as np
import trimesh

from harness.engines.base import RenderSettings
from harness.engines.mitsuba.converter import lecture_scene, physical_scene
from harness.scene import scene_from_dict
from tests import meshgen


def _scene(v, t, **extra):
    return scene_from_dict({
        "scene": {"name": "mm"},
        "camera": {"eye": [0, 1, 4], "look_at": [0, 0, 0], "fov": 40, "width": 16, "height": 12},
        "material": {"red": {"color": [1, 0, 0]}, "blue": {"color": [0, 0, 1]}},
        "object": [{"type": "mesh", "vertices": v, "triangles": t, "material": "red", **extra}],
    }, "<mm>")


def _read(text: str):
    m = trimesh.load(io.BytesIO(text.encode()), file_type="ply", process=False, maintain_order=True)
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_one_ply_per_mesh_in_vertex_order() -> None:
    v, t = meshgen.icosphere(1, displace=0.05)
    s = _scene(v, t)
    for ms in (lecture_scene(s, RenderSettings()), physical_scene(s, RenderSettings())):
        assert list(ms.files) == ["mesh0_red.ply"]
        xml = ms.xml()
        assert 'value="mesh0_red.ply"' in xml and '<boolean name="face_normals" value="true"/>' in xml
        rv, rt = _read(ms.files["mesh0_red.ply"])
        g = s.objects[0].geometry
        assert np.array_equal(rt, g.triangles)
        assert np.allclose(rv, g.vertices, rtol=1e-7, atol=0)  # read back as float32 by trimesh too


def test_per_triangle_materials_are_sub_meshes() -> None:
    v, t = meshgen.height_field(2)
    names = ["red", "blue", "red", "blue", "blue", "red", "red", "red"]
    s = _scene(v, t, triangle_materials=names)
    files = lecture_scene(s, RenderSettings()).files
    assert sorted(files) == ["mesh0_blue.ply", "mesh0_red.ply"]
    g = s.objects[0].geometry
    for mat in ("red", "blue"):
        rv, rt = _read(files[f"mesh0_{mat}.ply"])
        want = g.vertices[g.triangles[np.array(names) == mat]]
        assert np.allclose(rv[rt], want, rtol=1e-7, atol=1e-7)  # same triangles, same corner order
