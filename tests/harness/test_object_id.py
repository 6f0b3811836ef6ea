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
