"""The Scene → Mitsuba converter: triangulation and the generated XML (no rendering)."""

from __future__ import annotations

import numpy as np

from harness.engines.base import RenderSettings
from harness.engines.mitsuba.converter import physical_scene, triangulate
from harness.scene import Polygon, Scene


def _normal(v: list[tuple[float, float, float]], tri: tuple[int, int, int]) -> np.ndarray:
    a, b, c = (np.array(v[i]) for i in tri)
    return np.cross(b - a, c - a)


def test_concave_polygon_ear_clipping_keeps_winding() -> None:
    # an L shape in the plane z = 1, counter-clockwise seen from +z
    v = [(0.0, 0.0, 1.0), (2.0, 0.0, 1.0), (2.0, 1.0, 1.0), (1.0, 1.0, 1.0), (1.0, 2.0, 1.0), (0.0, 2.0, 1.0)]
    tris = triangulate(Polygon(vertices=tuple(v), material="m"))
    assert len(tris) == 4
    area = 0.0
    for t in tris:
        n = _normal(v, t)
        assert n[2] > 0  # same orientation as the polygon (right-hand rule → +z)
        area += np.linalg.norm(n) / 2
    assert abs(area - 3.0) < 1e-12  # the triangles tile the L exactly (no triangle outside it)


def test_reversed_polygon_flips_normals() -> None:
    v = [(0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 1.0, 0.0), (1.0, 0.0, 0.0)]
    for t in triangulate(Polygon(vertices=tuple(v), material="m")):
        assert _normal(v, t)[2] < 0


def test_physical_mapping() -> None:
    from pathlib import Path

    from harness.scene import load_scene

    scenes = Path(__file__).resolve().parents[4] / "scenes"
    ms = physical_scene(load_scene(scenes / "whitted-1980.toml"), RenderSettings())
    xml = ms.xml()
    assert 'type="path"' in xml and 'type="dielectric"' in xml and 'type="conductor"' in xml
    assert 'type="point"' in xml and 'type="independent"' in xml and ms.spp == 64
    features = {d.feature for d in ms.deviations}
    assert "path-tracing" in features and "point-light-falloff" in features
    assert physical_scene(load_scene(scenes / "whitted-1980.toml"), RenderSettings(spp=16)).spp == 16
    assert "ray-attenuation" not in features
    # ray_attenuation is not converted in physical mode: declared, never a silent difference
    att = physical_scene(load_scene(scenes / "facing-mirrors-attenuated.toml"), RenderSettings())
    dev = next(d for d in att.deviations if d.feature == "ray-attenuation")
    assert set(dev.terms) == {"reflection", "refraction"} and "ray_attenuation" not in att.xml()


def test_point_light_scaled_by_pi_d_ref_squared() -> None:
    """Physical emitters are I_p·π·d_ref² (d_ref = |light − look_at|): diffuse agrees with lecture at d_ref."""
    import math
    import re
    from pathlib import Path

    from harness.scene import load_scene

    scene = load_scene(Path(__file__).resolve().parents[4] / "scenes" / "hard-shadows.toml")
    ms = physical_scene(scene, RenderSettings())
    values = re.findall(r'<rgb name="intensity" value="([^"]+)"/>', ms.xml())
    assert len(values) == len(scene.lights)
    for li, text in zip(scene.lights, values, strict=True):
        d2 = sum((a - b) ** 2 for a, b in zip(li.position, scene.camera.look_at, strict=True))
        got = [float(x) for x in text.split(",")]
        assert all(
            abs(g - c * math.pi * d2) <= 1e-9 * c * math.pi * d2 for g, c in zip(got, li.intensity, strict=True))
    dev = next(d for d in ms.deviations if d.feature == "point-light-falloff")
    assert "π·d_ref²" in dev.why and "f_att" in dev.expected_effect


def test_plane_rectangle_half_size_keeps_float32_normals() -> None:
    """Mitsuba normalises dp_du × dp_dv (|dp_du| = 2h) in float32: (2h)⁴ must stay below FLT_MAX or the
    normal is 0 (the ray-attenuation stability scene at segment 1e6 has extent 1e6: PLANE_SCALE × extent = 1e10
    would overflow). Small scenes keep PLANE_SCALE × extent, and the finite-plane emulation uses the same square."""
    import re

    from harness.engines.mitsuba.converter import (
        PLANE_SCALE,
        RECTANGLE_HALF_MAX,
        lecture_scene,
        plane_half_size,
        scene_extent,
    )
    from harness.stability.generators import ray_attenuation_scene

    flt_max = float(np.finfo(np.float32).max)
    assert (2 * RECTANGLE_HALF_MAX) ** 4 <= flt_max / 8
    assert plane_half_size(10.0) == PLANE_SCALE * 10.0
    big = ray_attenuation_scene(1e6)
    _, extent = scene_extent(big)
    assert PLANE_SCALE * extent > RECTANGLE_HALF_MAX == plane_half_size(extent)
    ms = lecture_scene(big, RenderSettings())
    entries = [abs(float(x)) for m in re.findall(r'<matrix value="([^"]+)"', ms.xml()) for x in m.split()]
    assert entries and max(entries) <= RECTANGLE_HALF_MAX
    dev = next(d for d in ms.deviations if d.feature == "finite-plane")
    corners = np.array([e["replace"]["vertices"] for e in dev.emulation])
    assert np.abs(corners[..., :2]).max() == RECTANGLE_HALF_MAX


# ---------------------------------------------------------------------------------------------------------
# Open cylinders and cones (issue 26)


def _quadric_scene(*objects: dict) -> Scene:
    from harness.scene import scene_from_dict

    return scene_from_dict({
        "camera": {"eye": [0.0, 1.0, 6.0], "look_at": [0.0, 0.5, 0.0], "fov": 40.0, "width": 16, "height": 12},
        "light": [{"position": [2.0, 5.0, 4.0]}], "material": {"m": {"color": [0.8, 0.5, 0.2]}},
        "object": list(objects)}, "t", default_name="t")


def test_cylinder_is_mitsubas_exact_cylinder_and_a_cone_a_declared_emulated_mesh() -> None:
    from harness.engines.mitsuba.cone_mesh import CONE_SEGMENTS
    from harness.engines.mitsuba.converter import lecture_scene

    cyl = {"type": "cylinder", "base": [0.0, 0.0, 0.0], "apex": [0.0, 1.0, 0.0], "radius": 0.5, "material": "m"}
    cone = {"type": "cone", "base": [1.0, 0.0, 0.0], "base_radius": 0.5, "apex": [1.0, 1.0, 0.0],
            "apex_radius": 0.0, "material": "m"}
    ms = lecture_scene(_quadric_scene(cyl, cone), RenderSettings())
    xml = ms.xml()
    assert '<shape type="cylinder">' in xml and '<point name="p1" value="0, 1, 0"/>' in xml
    assert "cone1.ply" in ms.files and xml.count('type="ply"') == 1
    devs = [d for d in ms.deviations if d.feature == "cone-tessellation"]
    assert len(devs) == 1 and devs[0].scope == {"objects": [1]}
    (edit,) = devs[0].emulation
    rep = edit["replace"]
    assert edit["object"] == 1 and rep["type"] == "mesh" and len(rep["triangles"]) == CONE_SEGMENTS
    # the emulation's triangles are the PLY's, vertex for vertex
    ply = ms.files["cone1.ply"].splitlines()
    nv = int(next(x for x in ply if x.startswith("element vertex")).split()[-1])
    body = ply[ply.index("end_header") + 1:]
    np.testing.assert_array_equal(np.array([list(map(float, x.split())) for x in body[:nv]]), rep["vertices"])
    only_cyl = lecture_scene(_quadric_scene(cyl), RenderSettings())
    assert not [d for d in only_cyl.deviations if d.feature == "cone-tessellation"]


def test_cone_mesh_is_inscribed_outward_and_without_degenerate_triangles() -> None:
    from harness.engines.mitsuba.cone_mesh import cone_mesh
    from harness.scene import Cone

    for rb, ra in ((0.7, 0.0), (0.0, 0.5), (0.6, 0.2)):
        c = Cone(base=(0.3, -1.0, 2.0), base_radius=rb, apex=(1.0, 0.5, 1.2), apex_radius=ra, material="m")
        v, t = cone_mesh(c, 32)
        b, a = np.array(c.base), np.array(c.apex)
        e = (a - b) / np.linalg.norm(a - b)
        s = (v - b) @ e
        rho = np.linalg.norm((v - b) - s[:, None] * e, axis=1)
        h = np.linalg.norm(a - b)
        np.testing.assert_allclose(rho, rb + (ra - rb) * s / h, atol=1e-6)  # on the surface (float32 vertices)
        p, q, r = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        n = np.cross(q - p, r - p)
        assert (np.linalg.norm(n, axis=1) > 1e-6).all()
        centre = (p + q + r) / 3
        radial = (centre - b) - ((centre - b) @ e)[:, None] * e
        assert ((n * radial).sum(axis=1) > 0).all()  # right-hand rule: away from the axis
        assert len(t) == (32 if 0.0 in (rb, ra) else 64)
