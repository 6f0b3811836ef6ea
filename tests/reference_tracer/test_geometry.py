"""Intersection kernels against exact values (mpmath at 50 digits where rounding matters)."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from device import python_callable

from reference_tracer import geometry
from reference_tracer.geometry import (
    ray_plane_t,
    ray_polygon_t,
    ray_sphere_t,
    ray_sphere_t_textbook,
    ray_triangle_t,
    sphere_roots,
    sphere_roots_textbook,
)

INF = math.inf
ray_space = python_callable(geometry.ray_space)
point_in_polygon_rs = python_callable(geometry.point_in_polygon_rs)


def exact_sphere_roots(o, d, c, r) -> tuple[float, float]:
    mpmath.mp.dps = 50
    o, d, c = ([mpmath.mpf(x) for x in v] for v in (o, d, c))
    f = [o[i] - c[i] for i in range(3)]
    a = sum(x * x for x in d)
    b = 2 * sum(f[i] * d[i] for i in range(3))
    cc = sum(x * x for x in f) - mpmath.mpf(r) ** 2
    disc = mpmath.sqrt(b * b - 4 * a * cc)
    return float((-b - disc) / (2 * a)), float((-b + disc) / (2 * a))


def test_sphere_simple_values() -> None:
    # Unit sphere at the origin, ray from z = 5 down the axis: t = 4 and 6.
    hit, t0, t1 = sphere_roots((0.0, 0.0, 5.0), (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), 1.0)
    assert hit and (t0, t1) == (4.0, 6.0)
    assert ray_sphere_t((0.0, 0.0, 5.0), (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), 1.0, 0.0, INF) == 4.0
    assert ray_sphere_t_textbook((0.0, 0.0, 5.0), (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), 1.0, 0.0, INF) == 4.0
    # Inside: only the far root is ahead.
    assert ray_sphere_t((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 2.0, 0.0, INF) == 2.0
    # Miss, behind, and outside the interval.
    assert ray_sphere_t((0.0, 3.0, 5.0), (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), 1.0, 0.0, INF) == INF
    assert ray_sphere_t((0.0, 0.0, 5.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 1.0, 0.0, INF) == INF
    assert ray_sphere_t((0.0, 0.0, 5.0), (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), 1.0, 0.0, 3.9) == INF
    # Non-unit direction: t scales inversely.
    assert ray_sphere_t((0.0, 0.0, 5.0), (0.0, 0.0, -2.0), (0.0, 0.0, 0.0), 1.0, 0.0, INF) == 2.0


@pytest.mark.parametrize(("dist", "radius"), [(1e3, 1e-3), (1e6, 1.0), (1e8, 1e-2), (1.0, 1e-7)])
def test_robust_quadratic_beats_textbook_for_small_distant_spheres(dist: float, radius: float) -> None:
    o = (0.3 * radius, -0.2 * radius, dist)
    d = (0.0, 0.0, -1.0)
    c = (0.0, 0.0, 0.0)
    e0, e1 = exact_sphere_roots(o, d, c, radius)
    hit, t0, t1 = sphere_roots(o, d, c, radius)
    assert hit
    # The robust near root is accurate to a few ulps of t (relative to the chord, the error is ≪ radius).
    assert abs(t0 - e0) <= 8 * np.spacing(e0) and abs(t1 - e1) <= 8 * np.spacing(e1)
    # The textbook discriminant B² − 4AC has cancelled: its error is much larger than the robust one's.
    _, u0, u1 = sphere_roots_textbook(o, d, c, radius)
    assert abs(u1 - u0 - (e1 - e0)) > abs(t1 - t0 - (e1 - e0))


def test_robust_near_root_on_surface() -> None:
    # Origin on the sphere, ray leaving inward: the near root is ~0 and the far root the chord 2r·cosθ.
    r = 1.0
    o = (math.cos(0.3) * r, math.sin(0.3) * r, 0.0)
    d = (-1.0, 0.0, 0.0)
    e0, e1 = exact_sphere_roots(o, d, (0.0, 0.0, 0.0), r)
    hit, t0, t1 = sphere_roots(o, d, (0.0, 0.0, 0.0), r)
    assert hit and abs(t1 - e1) < 4e-16 and abs(t0 - e0) < 1e-15


def test_sphere_float32_stays_float32() -> None:
    f = np.float32
    t = ray_sphere_t((f(0), f(0), f(5)), (f(0), f(0), f(-1)), (f(0), f(0), f(0)), f(1), f(0), f(np.inf))
    assert isinstance(t, float) and t == 4.0
    assert ray_sphere_t.nopython_signatures[-1].return_type.name == "float32"


def test_plane() -> None:
    n = (0.0, 1.0, 0.0)
    assert ray_plane_t((0.0, 2.0, 0.0), (0.0, -1.0, 0.0), (5.0, 0.0, 3.0), n, 0.0, INF) == 2.0
    s = 1 / math.sqrt(2)
    assert ray_plane_t((0.0, 1.0, 0.0), (s, -s, 0.0), (0.0, 0.0, 0.0), n, 0.0, INF) == pytest.approx(math.sqrt(2))
    assert ray_plane_t((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), n, 0.0, INF) == INF  # parallel
    assert ray_plane_t((0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), n, 0.0, INF) == INF  # behind


def test_triangle() -> None:
    a, b, c = (-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (0.0, 1.0, 0.0)
    assert ray_triangle_t((0.0, 0.0, 3.0), (0.0, 0.0, -1.0), a, b, c, 0.0, INF) == 3.0
    assert ray_triangle_t((0.0, 0.0, -3.0), (0.0, 0.0, 1.0), a, b, c, 0.0, INF) == 3.0  # back face
    assert ray_triangle_t((0.9, 0.9, 3.0), (0.0, 0.0, -1.0), a, b, c, 0.0, INF) == INF
    assert ray_triangle_t((0.0, 0.0, 3.0), (0.0, 0.0, -1.0), a, b, c, 0.0, 2.0) == INF
    # Oblique ray: t is exact up to rounding.
    o = (0.0, -0.5, 2.0)  # hits (0.2, −0.1, 0), inside
    d = (0.1, 0.2, -1.0)
    assert ray_triangle_t(o, d, a, b, c, 0.0, INF) == pytest.approx(2.0, rel=1e-15)
    # Every ray-space axis permutation (dominant axis x, y, z, both signs).
    for k in range(3):
        for sgn in (1.0, -1.0):
            perm = [(k + 1) % 3, (k + 2) % 3, k]
            def pt(x: float, y: float, z: float, perm=perm) -> tuple[float, float, float]:
                v = [0.0, 0.0, 0.0]
                v[perm[0]], v[perm[1]], v[perm[2]] = x, y, z
                return (v[0], v[1], v[2])
            t = ray_triangle_t(pt(0.1, 0.1, 4.0 * sgn), pt(0.0, 0.0, -sgn), pt(*a), pt(*b), pt(*c), 0.0, INF)
            assert t == 4.0


SQUARE = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
# A concave "L": the square minus its upper-right quadrant.
ELL = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                [-1.0, 1.0, 0.0]])


@pytest.mark.parametrize("verts", [SQUARE, ELL, SQUARE[::-1].copy(), ELL[::-1].copy()])
def test_polygon_convex_and_concave(verts: np.ndarray) -> None:
    n = (0.0, 0.0, 1.0)
    concave = len(verts) == 6
    for x, y, inside in [(0.0 + 0.5, -0.5, True), (-0.5, 0.5, True), (0.5, 0.5, not concave), (1.5, 0.0, False),
                         (-0.5, -0.5, True), (0.0, 2.0, False)]:
        t = ray_polygon_t((x, y, 2.0), (0.0, 0.0, -1.0), verts, n, 0.0, INF)
        assert (t == 2.0) == inside, (x, y)
        # Oblique rays through the same point.
        d = np.array([0.3, -0.2, -1.0])
        d /= np.linalg.norm(d)
        o = np.array([x, y, 0.0]) - 3.0 * d
        t = ray_polygon_t(tuple(o), tuple(d), verts, n, 0.0, INF)
        assert (t < INF) == inside, (x, y)
        if inside:
            assert t == pytest.approx(3.0, rel=1e-14)


def _fan(m: int, radius: float = 1.0) -> tuple[np.ndarray, list[np.ndarray]]:
    """m triangles around the centre vertex, sharing edges and the centre vertex, in the plane z = 0."""
    ang = np.linspace(0.0, 2 * np.pi, m, endpoint=False) + 0.1
    ring = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(m)], axis=1)
    centre = np.array([0.013, -0.007, 0.0])
    return centre, [np.array([centre, ring[i], ring[(i + 1) % m]]) for i in range(m)]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_watertight_fan_shared_edges_and_vertex(dtype: type) -> None:
    """Rays aimed exactly at shared edges and the shared vertex of a fan always hit at least one triangle
    (polygon test: exactly one), in both precisions, from many directions."""
    rng = np.random.default_rng(7)
    centre, tris = _fan(9)
    tris = [t.astype(dtype) for t in tris]
    n = (dtype(0), dtype(0), dtype(1))
    targets = [centre.astype(dtype)]
    for tri in tris:  # points on each shared (centre → ring) edge, including exactly representable ones
        for s in (0.5, 0.25, 1 / 3, 0.9):
            targets.append((tri[0] + dtype(s) * (tri[1] - tri[0])).astype(dtype))
    for target in targets:
        for _ in range(25):
            d = rng.normal(size=3)
            d[2] = -abs(d[2]) - 0.2
            d = (d / np.linalg.norm(d)).astype(dtype)
            o = (target - dtype(2.7) * d).astype(dtype)
            ot, dt_ = tuple(o), tuple(d)
            tri_hits = sum(ray_triangle_t(ot, dt_, tuple(t[0]), tuple(t[1]), tuple(t[2]), dtype(0), dtype(np.inf))
                           < np.inf for t in tris)
            assert tri_hits >= 1
            rs = ray_space(dt_)
            poly_hits = 0
            for t in tris:
                if point_in_polygon_rs(ot, rs, np.ascontiguousarray(t), 0, 3):
                    poly_hits += 1
            assert poly_hits == 1
            assert ray_polygon_t(ot, dt_, np.ascontiguousarray(tris[0]), n, dtype(0), dtype(np.inf)) >= 0
