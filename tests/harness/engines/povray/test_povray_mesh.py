"""POV-Ray's mesh path (harness/engines/povray/converter.py): mesh2 text, closed-mesh interiors, fade distances."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from harness.engines.povray.converter import closed_mesh, convert, mesh_distance
from harness.scene import Mesh, Scene, scene_from_dict
from tests import meshgen


def mesh_scene(v: np.ndarray, t: np.ndarray, material: str = "glass", **extra) -> Scene:
    return scene_from_dict({
        "scene": {"name": "pm", "max_depth": 3},
        "camera": {"eye": [0.3, 0.8, 4.0], "look_at": [0, 0, 0], "fov": 40, "width": 16, "height": 12},
        "light": [{"position": [2.0, 3.0, 2.5], "attenuation": [0.5, 0.3, 0.0]}],
        "material": {"glass": {"color": [1, 1, 1], "kt": 0.8, "ior": 1.5},
                     "red": {"color": [1, 0, 0]}, "blue": {"color": [0, 0, 1]}},
        "object": [{"type": "mesh", "vertices": v, "triangles": t, "material": material, **extra}],
    }, "<pm>")


def test_mesh2_mirrors_z_and_keeps_the_index_order() -> None:
    v, t = meshgen.icosphere(1)
    s = mesh_scene(v, t, "red")
    text = convert(s).text
    body = text[text.index("mesh2 {"):]
    nv = int(re.search(r"vertex_vectors \{ (\d+),", body).group(1))
    nf = int(re.search(r"face_indices \{ (\d+),", body).group(1))
    assert (nv, nf) == (42, 80)
    first = re.search(r"vertex_vectors \{ \d+,\n    <([^>]*)>", body).group(1)
    x, y, z = (float(c) for c in first.split(","))
    ws = float(re.search(r"world scaled by (\S+)", text).group(1))
    assert np.allclose([x, y, z], s.objects[0].geometry.vertices[0] * [ws, ws, -ws])
    faces = re.findall(r"\n    <(\d+), (\d+), (\d+)>", body)
    assert [list(map(int, f)) for f in faces] == t.tolist()
    assert "texture_list" not in body and "interior" not in body and "inside_vector" not in body


def test_per_triangle_materials_are_a_texture_list() -> None:
    v, t = meshgen.height_field(2)
    names = ["red", "blue", "red", "blue", "blue", "red", "red", "red"]
    text = convert(mesh_scene(v, t, "red", triangle_materials=names)).text
    body = text[text.index("mesh2 {"):]
    assert "texture_list { 2, texture { rtb_tex0 } texture { rtb_tex1 } }" in body
    slots = [int(k) for k in re.findall(r">, (\d+)", body)]
    assert slots == [0 if n == "red" else 1 for n in names]


def test_closed_glass_mesh_is_one_solid_an_open_one_a_deviation() -> None:
    v, t = meshgen.icosphere(2)
    closed = mesh_scene(v, t)
    assert closed_mesh(closed.objects[0], closed.camera.eye)
    conv = convert(closed)
    assert "inside_vector" in conv.text and "interior { rtb_int0 }" in conv.text
    assert not [d for d in conv.deviations if d.feature.startswith("refraction")]
    hv, ht = meshgen.height_field(4)
    open_ = mesh_scene(hv, ht)
    assert not closed_mesh(open_.objects[0], open_.camera.eye)
    assert [d.feature for d in convert(open_).deviations if d.feature.startswith("refraction")] == \
        ["refraction-interface"]
    inward = mesh_scene(v, t[:, [0, 2, 1]])  # inside-out sphere: closed but negative volume
    assert not closed_mesh(inward.objects[0], inward.camera.eye)
    inside = scene_from_dict({**closed.to_dict(), "camera": {**closed.to_dict()["camera"], "eye": [0, 0, 0.5]}},
                             "<in>")
    assert not closed_mesh(inside.objects[0], inside.camera.eye)


def test_mesh_distance_is_the_brute_force_minimum() -> None:
    v, t = meshgen.icosphere(2, displace=0.1, seed=2)
    m = mesh_scene(v, t).objects[0]
    assert isinstance(m, Mesh)
    rng = np.random.default_rng(0)
    tri = m.geometry.vertices[m.geometry.triangles]
    for p in rng.uniform(-2, 2, (5, 3)):
        # dense barycentric samples of every triangle: an upper bound within the sampling step
        w = rng.dirichlet([1, 1, 1], 400)
        pts = np.einsum("sk,tkd->tsd", w, tri).reshape(-1, 3)
        brute = np.linalg.norm(pts - p, axis=1).min()
        d = mesh_distance(p, m)
        assert d <= brute + 1e-12 and d > brute - 0.05
    assert abs(mesh_distance(m.geometry.vertices[7], m)) < 1e-12


def test_glass_mesh_canonical_scene_converts_without_deviation() -> None:
    from harness.scene import load_scene

    s = load_scene(Path(__file__).resolve().parents[4] / "scenes" / "glass-mesh.toml")
    assert convert(s).deviations == []
