"""Object-ID conversion check: flat id colours, masks, silhouette-tolerant comparison, real engines."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import numpy as np
import pytest

from harness.engines.base import RenderSettings
from harness.object_id import compare_masks, id_colours, object_id_masks, object_id_scene, silhouette
from harness.scene import Plane, Polygon, Scene, Sphere, load_scene, scene_from_dict

SCENES = Path(__file__).resolve().parents[2] / "scenes"
CANONICAL = sorted(p.stem for p in SCENES.glob("*.toml"))

SCENE = {
    "scene": {"name": "id-check", "max_depth": 3, "ambient": [0.1, 0.1, 0.1]},
    "camera": {"eye": [1.5, 2.2, 6.5], "look_at": [0.2, 0.7, 0.0], "up": [0.1, 1.0, 0.0], "fov": 42.0,
               "width": 72, "height": 40},
    "light": [{"position": [3.0, 6.0, 4.0], "intensity": [1.0, 1.0, 1.0]}],
    "material": {"a": {"color": [0.8, 0.2, 0.1], "kr": 0.5, "ks": 0.5},
                 "b": {"color": [0.1, 0.2, 0.8], "kt": 0.5, "ior": 1.4}},
    "object": [{"type": "sphere", "center": [-1.3, 1.0, 0.0], "radius": 1.0, "material": "a"},
               {"type": "sphere", "center": [1.6, 0.5, 0.9], "radius": 0.5, "material": "b"},
               {"type": "polygon", "material": "a",  # concave L, asymmetric
                "vertices": [[0.2, 0.0, -1.0], [2.4, 0.0, -1.0], [2.4, 0.7, -1.0], [0.9, 0.7, -1.0],
                             [0.9, 2.2, -1.0], [0.2, 2.2, -1.0]]},
               {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "b"}],
}


def make_scene() -> Scene:
    return scene_from_dict(SCENE, "id-check")


def analytic_mask(scene: Scene) -> np.ndarray:
    """Primary-ray visibility by the lecture camera (TEAM.md), in numpy: the independent oracle."""
    cam = scene.camera
    w, h = cam.width, cam.height
    eye = np.array(cam.eye)
    fw = np.array(cam.look_at) - eye
    fw /= np.linalg.norm(fw)
    u = np.cross(fw, cam.up)
    u /= np.linalg.norm(u)
    v = np.cross(u, fw)
    t = np.tan(np.radians(cam.fov) / 2)
    px, py = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    x = (2 * px / w - 1) * t * w / h
    y = (1 - 2 * py / h) * t
    d = fw + x[..., None] * u + y[..., None] * v
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    best = np.full((h, w), np.inf)
    mask = np.full((h, w), -1)
    for i, obj in enumerate(scene.objects):
        if isinstance(obj, Sphere):
            oc = eye - np.array(obj.center)
            b = d @ oc
            disc = b * b - (oc @ oc - obj.radius ** 2)
            tt = np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0)), np.inf)
            tt = np.where(tt > 1e-9, tt, np.inf)
        else:
            n = np.array(obj.normal)
            p0 = np.array(obj.point if isinstance(obj, Plane) else obj.vertices[0])
            den = d @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                tt = ((p0 - eye) @ n) / den
            tt = np.where(tt > 1e-9, tt, np.inf)
            if isinstance(obj, Polygon):
                hit = eye + tt[..., None] * d
                ax = int(np.argmax(np.abs(n)))
                i0, i1 = [k for k in range(3) if k != ax]
                vs = np.array(obj.vertices)
                inside = np.zeros((h, w), bool)
                for k in range(len(vs)):
                    a, c = vs[k], vs[(k + 1) % len(vs)]
                    cond = (a[i1] > hit[..., i1]) != (c[i1] > hit[..., i1])
                    with np.errstate(divide="ignore", invalid="ignore"):
                        xc = a[i0] + (hit[..., i1] - a[i1]) * (c[i0] - a[i0]) / (c[i1] - a[i1])
                    inside ^= cond & (xc > hit[..., i0])
                tt = np.where(inside, tt, np.inf)
        closer = tt < best
        best = np.where(closer, tt, best)
        mask = np.where(closer, i, mask)
    return mask


def test_id_colours_distinct_and_not_background():
    for n in (1, 4, 7, 8, 30):
        cols = id_colours(n)
        assert len(set(cols)) == n and (0.0, 0.0, 0.0) not in cols


def test_object_id_scene_is_flat():
    s = object_id_scene(make_scene())
    assert s.lights == () and s.max_depth == 1 and s.ambient == (1.0, 1.0, 1.0) and s.camera.samples == 1
    for i, obj in enumerate(s.objects):
        m = s.materials[obj.material]
        assert (m.ka, m.kd, m.ks, m.kr, m.kt) == (1.0, 0.0, 0.0, 0.0, 0.0) and m.color == id_colours(4)[i]
    assert not s.uses_reflection and not s.uses_refraction


def test_masks_round_trip_and_silhouettes():
    s = make_scene()
    mask = analytic_mask(s)
    cols = np.array([(0.0, 0.0, 0.0), *id_colours(len(s.objects))], np.float32)
    img = cols[mask + 1] + np.float32(0.01)  # small noise is tolerated
    assert (object_id_masks(img, s) == mask).all()
    other = mask.copy()
    edge = silhouette(mask)
    other[edge] = -1  # changes on silhouettes do not count
    assert compare_masks(mask, other) == 0
    # a 3×3 blob inside object 0: its centre is no silhouette pixel in either mask
    core = np.array([[(mask[y - 2:y + 3, x - 2:x + 3] == 0).all() if 2 <= y < mask.shape[0] - 2
                      and 2 <= x < mask.shape[1] - 2 else False for x in range(mask.shape[1])]
                     for y in range(mask.shape[0])])
    y, x = np.argwhere(core)[0]
    other[y - 1:y + 2, x - 1:x + 2] = 1
    assert compare_masks(mask, other) == 1


def _render_mask(renderer: str, scene: Scene, threads: int = 1) -> np.ndarray:
    from harness.engines import get_adapter

    ad = get_adapter(renderer)
    info = ad.probe()
    if not info.available:
        pytest.skip(f"{renderer}: {info.reason}")
    ids = object_id_scene(scene)
    return object_id_masks(ad.render(ids, RenderSettings(threads=threads)).image, ids)


@pytest.mark.povray
@pytest.mark.skipif(shutil.which("povray") is None, reason="povray not installed")
def test_povray_mask_matches_analytic_mask():
    s = make_scene()
    pov = _render_mask("povray", s)
    truth = analytic_mask(s)
    assert compare_masks(pov, truth) == 0
    assert (pov == truth).mean() > 0.97


@pytest.mark.parametrize("other", ["reference", "mitsuba"])
def test_engines_agree_with_povray_mask(other):
    module = {"reference": "harness.engines.reference.adapter", "mitsuba": "harness.engines.mitsuba.adapter"}[other]
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} not written yet")
    if shutil.which("povray") is None:
        pytest.skip("povray not installed")
    s = make_scene()
    assert compare_masks(_render_mask("povray", s), _render_mask(other, s)) == 0


@pytest.mark.povray
@pytest.mark.slow
@pytest.mark.parametrize("name", CANONICAL)
def test_canonical_scene_masks_reference_vs_povray(name):
    """The object-ID check on every canonical scene (reduced, non-square 64×48): POV-Ray's conversion sees the
    same object at every non-silhouette pixel as the reference tracer."""
    if importlib.util.find_spec("harness.engines.reference.adapter") is None:
        pytest.skip("harness/engines/reference/adapter.py not written yet")
    if shutil.which("povray") is None:
        pytest.skip("povray not installed")
    s = load_scene(SCENES / f"{name}.toml").with_camera(width=64, height=48)
    pov = _render_mask("povray", s, threads=2)
    ref = _render_mask("reference", s, threads=2)
    assert compare_masks(pov, ref) == 0
    assert (pov == ref).mean() > 0.95


# -- meshes: one id per mesh, and the per-triangle pass ---------------------------------------------------


def mesh_id_scene() -> Scene:
    """A sphere, a small displaced icosphere (80 triangles) and a small height field (72 triangles, scaled and
    translated), all asymmetric in a non-square view: per-triangle ids fill most of the image. 160×96: each
    triangle covers enough pixels to have an interior off the silhouettes."""
    from tests import meshgen

    iv, it = meshgen.icosphere(1, displace=0.08, seed=4)
    hv, ht = meshgen.height_field(6, 6, amplitude=0.3, seed=5)
    hv = hv @ np.array([[1.6, 0, 0], [0, 1, 0], [0, 0, 1.2]]) + [0.5, -0.3, -0.2]
    d = {
        "scene": {"name": "mesh-id", "max_depth": 2},
        "camera": {"eye": [0.5, 1.5, 2.6], "look_at": [0.1, 0.1, 0.0], "up": [0.05, 1.0, 0.0], "fov": 46.0,
                   "width": 160, "height": 96},
        "material": {"a": {"color": [0.8, 0.2, 0.1]}},
        "object": [{"type": "sphere", "center": [-1.5, 0.5, -0.4], "radius": 0.45, "material": "a"},
                   {"type": "mesh", "vertices": iv * 0.8 + [-0.5, 0.45, 0.2], "triangles": it, "material": "a"},
                   {"type": "mesh", "vertices": hv, "triangles": ht, "material": "a"}],
    }
    return scene_from_dict(d, "mesh-id")


def analytic_labels(scene: Scene, labels: list[tuple[int, int]]) -> np.ndarray:
    """Label per pixel by the lecture camera and Möller–Trumbore in numpy (the independent oracle); spheres
    by the quadratic. ``labels`` as harness.object_id.triangle_labels."""
    cam = scene.camera
    w, h = cam.width, cam.height
    eye = np.array(cam.eye)
    fw = np.array(cam.look_at) - eye
    fw /= np.linalg.norm(fw)
    u = np.cross(fw, cam.up)
    u /= np.linalg.norm(u)
    v = np.cross(u, fw)
    tn = np.tan(np.radians(cam.fov) / 2)
    px, py = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d = fw + ((2 * px / w - 1) * tn * w / h)[..., None] * u + ((1 - 2 * py / h) * tn)[..., None] * v
    d = (d / np.linalg.norm(d, axis=-1, keepdims=True)).reshape(-1, 3)
    best = np.full(len(d), np.inf)
    out = np.full(len(d), -1)
    index = {lab: i for i, lab in enumerate(labels)}
    for k, obj in enumerate(scene.objects):
        if isinstance(obj, Sphere):
            oc = eye - np.array(obj.center)
            b = d @ oc
            disc = b * b - (oc @ oc - obj.radius ** 2)
            tt = np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0)), np.inf)
            tt = np.where(tt > 1e-9, tt, np.inf)
            closer = tt < best
            best, out = np.where(closer, tt, best), np.where(closer, index[(k, -1)], out)
            continue
        g = obj.geometry
        for j, (a, b_, c) in enumerate(g.vertices[g.triangles]):
            e1, e2 = b_ - a, c - a
            p = np.cross(d, e2)
            det = p @ e1
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                s = eye - a
                uu = (p @ s) * inv
                q = np.cross(s, e1)
                vv = (d @ q) * inv
                tt = (q @ e2) * inv
            ok = (np.abs(det) > 1e-14) & (uu >= 0) & (vv >= 0) & (uu + vv <= 1) & (tt > 1e-9)
            tt = np.where(ok, tt, np.inf)
            closer = tt < best
            lab = index.get((k, j), index.get((k, -1)))
            best, out = np.where(closer, tt, best), np.where(closer, lab, out)
    return out.reshape(h, w)


def test_triangle_id_scene_labels() -> None:
    from harness.object_id import PER_TRIANGLE_MAX, triangle_id_scene, triangle_labels

    s = mesh_id_scene()
    labels = triangle_labels(s)
    assert len(labels) == 1 + 80 + 72 and labels[0] == (0, -1) and labels[1] == (1, 0) and labels[-1] == (2, 71)
    t = triangle_id_scene(s)
    assert t.objects[1].triangle_materials == tuple(f"id{i}" for i in range(1, 81))
    assert len(t.materials) == len(labels) and not t.lights and t.max_depth == 1
    assert triangle_labels(s, max_triangles=79) == [(0, -1), (1, -1), *[(2, j) for j in range(72)]]
    assert PER_TRIANGLE_MAX == 256
    ids = object_id_scene(s)  # one id per mesh
    assert [o.material for o in ids.objects] == ["id0", "id1", "id2"]
    assert all(getattr(o, "triangle_materials", None) is None for o in ids.objects)


def test_per_triangle_mask_catches_a_shifted_index() -> None:
    """The check's sensitivity without an engine: a converter that writes each face's vertex indices one
    triangle off (a classic off-by-one) moves most labels, far from any silhouette."""
    from harness.object_id import triangle_labels

    s = mesh_id_scene()
    labels = triangle_labels(s)
    truth = analytic_labels(s, labels)
    d = s.to_dict()
    d["object"][1]["triangles"] = np.roll(d["object"][1]["triangles"], 1, axis=0)
    wrong = analytic_labels(scene_from_dict(d, "<wrong>"), labels)
    assert compare_masks(truth, wrong) > 50
    assert (truth >= 1).sum() > 0.3 * truth.size  # the meshes cover the view


def _render_labels(renderer: str, scene: Scene) -> np.ndarray:
    from harness.engines import get_adapter
    from harness.object_id import triangle_id_scene, triangle_labels

    ad = get_adapter(renderer)
    info = ad.probe()
    if not info.available:
        pytest.skip(f"{renderer}: {info.reason}")
    ids = triangle_id_scene(scene)
    return object_id_masks(ad.render(ids, RenderSettings(threads=1)).image, ids, len(triangle_labels(scene)))


@pytest.mark.parametrize("renderer", ["reference", "povray", "mitsuba"])
def test_engine_per_triangle_ids_match_analytic(renderer: str) -> None:
    """Each engine's real mesh path (the reference's per-triangle materials, POV-Ray mesh2 texture_list,
    Mitsuba sub-meshes) sees the same triangle as the numpy oracle at every non-silhouette pixel."""
    if renderer == "povray" and shutil.which("povray") is None:
        pytest.skip("povray not installed")
    from harness.object_id import triangle_labels

    s = mesh_id_scene()
    truth = analytic_labels(s, triangle_labels(s))
    got = _render_labels(renderer, s)
    assert compare_masks(got, truth) == 0
    assert (got == truth).mean() > 0.8  # silhouettes between small triangles are many, but not most
