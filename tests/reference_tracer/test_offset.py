"""No self-intersection at any scale: scale-aware origin offsets vs the classic fixed epsilon."""

from __future__ import annotations

import numpy as np
import pytest
from device import python_callable
from rt_scenes import material, plane, polygon, scene, sphere, three_spheres, transform

import reference_tracer as rt
from reference_tracer import offset, scene_query
from reference_tracer.pack import pack_scene

offset_ray_origin = python_callable(offset.offset_ray_origin)
point_error = python_callable(offset.point_error)
reproject_sphere = python_callable(offset.reproject_sphere)
closest_hit = python_callable(scene_query.closest_hit)


def lit_scene() -> dict:
    """A diffuse sphere and a tilted polygon on a plane, one light: acne would darken the lit side."""
    mats = {"s": material((0.8, 0.7, 0.6), ka=0.1, kd=0.9, ks=0.3, n=30.0, kr=0.3),
            "f": material((0.6, 0.6, 0.6), kd=0.8, ks=0.2, kr=0.2)}
    objs = [sphere((0.0, 1.0, 0.0), 1.0, "s"), plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), "f"),
            polygon([(1.5, 0.0, -1.0), (3.0, 0.0, -1.0), (2.2, 2.0, -1.5)], "s")]
    return scene(objs, mats, [{"position": (4.0, 6.0, 5.0)}], eye=(0.0, 2.0, 6.0), look_at=(0.5, 0.8, 0.0),
                 width=40, height=30, max_depth=3)


def mismatch(a: np.ndarray, b: np.ndarray, tol: float = 1e-3) -> float:
    return float(np.mean(np.abs(a - b).max(axis=2) > tol))


@pytest.mark.parametrize(("s", "t"), [(1e-6, (0.0, 0.0, 0.0)), (1e6, (0.0, 0.0, 0.0)), (1.0, (1e6, -1e6, 1e6)),
                                      (1e6, (1e6, 1e6, 0.0)), (1e-3, (1e3, 0.0, 0.0))])
def test_scaled_and_translated_scenes_render_the_same(s: float, t: tuple[float, float, float]) -> None:
    """float64, scale-aware: the image does not depend on scale 1e-6 … 1e6 or translation to 1e6 (only a few
    silhouette pixels may differ by a rounding flip); reflected and shadow rays never re-hit their surface."""
    ref = rt.render(lit_scene()).image
    img = rt.render(transform(lit_scene(), s, t)).image
    assert mismatch(ref, img) < 0.01
    glass = three_spheres(width=32, height=24)
    assert mismatch(rt.render(glass).image, rt.render(transform(glass, s, t)).image) < 0.01


def test_fixed_epsilon_fails_where_scale_aware_does_not() -> None:
    """The classic t_min = 1e-4 loses contact shadows at scale 1e-6 in float64 (the whole scene is smaller
    than ε) and acnes in float32 at scale 1e4 (the hit-point error exceeds ε): the stability suite's contrast.
    (In float64 at 1e6 the hit-point error, ~1e-9, is still below ε = 1e-4.)"""
    ref = rt.render(lit_scene()).image
    small = transform(lit_scene(), 1e-6)
    assert mismatch(ref, rt.render(small, offset="fixed").image) > 0.05
    assert mismatch(ref, rt.render(small).image) < 0.01
    big = transform(lit_scene(), 1e4, (1e4, 0.0, 0.0))
    assert mismatch(ref, rt.render(big, offset="fixed", precision="float32").image) > 0.05
    assert mismatch(ref, rt.render(big, precision="float32").image) < 0.01


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 1.0, 1e3, 1e6])
@pytest.mark.parametrize("shift", [0.0, 1e6])
def test_offset_origin_is_on_the_leaving_side(scale: float, shift: float) -> None:
    """For random points on a sphere, the offset origin lies strictly on the side of the surface the new ray
    leaves towards (distance to the centre checked in extended precision), and a closest-hit query from it
    never returns the sphere near t = 0 (outward: no hit at all; inward: the far side, t ≈ 2r·cosθ)."""
    rng = np.random.default_rng(11)
    c = np.array([0.3, -0.2, 0.1]) * scale + shift
    r = 0.7 * scale
    sc = scene([sphere(tuple(c), r, "m")], {"m": material()}, [])
    ps = pack_scene(sc)
    for _ in range(300):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        p = reproject_sphere(tuple(c + r * u), tuple(c), r)
        n = tuple(u)
        err = point_error(p, float(np.max(np.abs(c)) + r))
        for sign in (1.0, -1.0):
            w = rng.normal(size=3)
            w = w / np.linalg.norm(w)
            if np.dot(w, u) * sign < 0:
                w = -w
            o = offset_ray_origin(p, err, n, tuple(w))
            dist = np.linalg.norm(np.array(o, dtype=np.longdouble) - c.astype(np.longdouble))
            assert (dist > r) if sign > 0 else (dist < r)
            t, obj = closest_hit(ps, o, tuple(w), 0.0, np.inf, 0, sign < 0, False)
            if sign > 0:
                assert obj == -1
            else:
                assert obj == 0 and t > 0.1 * r * abs(np.dot(w, u))
