"""Batch kernels agree with the scalar kernels and the renderer's scene queries."""

from __future__ import annotations

import numpy as np
import pytest
from rt_scenes import three_spheres

import reference_tracer as rt


def random_rays(n: int, dtype: type, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    o = rng.uniform(-0.5, 0.5, size=(n, 3)) + (0.0, 1.0, 6.0)
    d = rng.normal(size=(n, 3)) * 0.3 + (0.0, -0.2, -1.0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    return o.astype(dtype), d.astype(dtype)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("textbook", [False, True])
def test_sphere_batch_matches_scalar(dtype: type, textbook: bool) -> None:
    o, d = random_rays(500, dtype)
    t = rt.intersect_sphere_batch(o, d, (0.0, 1.0, 0.0), 1.0, textbook=textbook)
    assert t.dtype == dtype and np.isfinite(t).any() and np.isinf(t).any()
    f = rt.ray_sphere_t_textbook if textbook else rt.ray_sphere_t
    c = tuple(dtype(x) for x in (0.0, 1.0, 0.0))
    for i in range(0, 500, 7):
        assert t[i] == f(tuple(o[i]), tuple(d[i]), c, dtype(1.0), dtype(0.0), dtype(np.inf))
    out = np.empty(500, dtype)
    assert rt.intersect_sphere_batch(o, d, (0.0, 1.0, 0.0), 1.0, out) is out


def test_triangle_batch_matches_scalar() -> None:
    o, d = random_rays(300, np.float64, 1)
    a, b, c = (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 2.0, 0.0)
    t = rt.intersect_triangle_batch(o, d, a, b, c)
    for i in range(0, 300, 5):
        assert t[i] == rt.ray_triangle_t(tuple(o[i]), tuple(d[i]), a, b, c, 0.0, np.inf)
    assert np.isfinite(t).any()


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_closest_and_any_hit_batch(precision: str) -> None:
    sc = three_spheres()
    dt = np.dtype(precision).type
    o, d = random_rays(2000, dt, 2)
    ps = rt.pack_scene(sc, precision)
    t, obj = rt.closest_hit_batch(ps, o, d)
    assert t.dtype == dt and obj.dtype == np.int32
    assert set(np.unique(obj)) <= {-1, 0, 1, 2, 3} and (obj >= 0).sum() > 100
    assert np.all(np.isinf(t[obj < 0])) and np.all(t[obj >= 0] > 0)
    # Brute force and BVH agree; the dict form packs on the fly.
    t2, obj2 = rt.closest_hit_batch(rt.pack_scene(sc, precision, accel="bvh"), o, d)
    np.testing.assert_array_equal(obj, obj2)
    np.testing.assert_array_equal(t, t2)
    if precision == "float64":
        t3, _ = rt.closest_hit_batch(sc, o, d)
        np.testing.assert_array_equal(t, t3)
    # any_hit: occluded within t_max iff the closest hit is closer.
    tmax = np.full(len(t), 5.0, dt)
    occ = rt.any_hit_batch(ps, o, d, tmax)
    np.testing.assert_array_equal(occ, t < tmax)
    with pytest.raises(ValueError):
        rt.closest_hit_batch(rt.pack_scene(sc, "float64" if precision == "float32" else "float32"), o, d)
