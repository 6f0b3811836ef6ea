"""Small vector helpers of the scene model (validation and :attr:`Polygon.normal` only; the tracers have their own
kernels): 3-tuples of floats, Newell's normal of a polygon, the test for crossing edges."""

from __future__ import annotations

import math
from collections.abc import Iterable

Vec3 = tuple[float, float, float]


def _sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a: Vec3) -> float:
    return math.sqrt(_dot(a, a))


def _unit(a: Vec3) -> Vec3:
    n = _norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def _crossing_edges(verts: list[Vec3], unit_n: Vec3,
                    extent: float) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """The first pair of non-adjacent edges of a planar polygon that cross or touch (None: it is simple).

    Works in the 2-D projection that drops the normal's dominant axis; orientations within a relative
    tolerance of zero count as touching (a collinear overlap is a crossing)."""
    n = len(verts)
    if n < 4:
        return None
    drop = max(range(3), key=lambda i: abs(unit_n[i]))
    keep = [i for i in range(3) if i != drop]
    o = verts[0]
    pts = [((v[keep[0]] - o[keep[0]]) / extent, (v[keep[1]] - o[keep[1]]) / extent) for v in verts]
    eps = 1e-12

    def orient(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> int:
        d = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(d) <= eps else (1 if d > 0 else -1)

    def on_segment(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> bool:
        return (min(a[0], b[0]) - eps <= c[0] <= max(a[0], b[0]) + eps
                and min(a[1], b[1]) - eps <= c[1] <= max(a[1], b[1]) + eps)

    for i in range(n):
        p, q = pts[i], pts[(i + 1) % n]
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # adjacent through vertex 0
            r, s = pts[j], pts[(j + 1) % n]
            o1, o2, o3, o4 = orient(p, q, r), orient(p, q, s), orient(r, s, p), orient(r, s, q)
            if (o1 * o2 < 0 and o3 * o4 < 0) or (o1 == 0 and on_segment(p, q, r)) or (
                    o2 == 0 and on_segment(p, q, s)) or (o3 == 0 and on_segment(r, s, p)) or (
                    o4 == 0 and on_segment(r, s, q)):
                return (i, (i + 1) % n), (j, (j + 1) % n)
    return None


def _newell_normal(verts: Iterable[Vec3]) -> Vec3:
    """Newell's method: the area-weighted normal of a planar polygon (length = 2 × area), right-hand rule."""
    vs = list(verts)
    o = vs[0]
    vs = [_sub(v, o) for v in vs]  # relative to the first vertex: exact for polygons far from the origin
    nx = ny = nz = 0.0
    for i, a in enumerate(vs):
        b = vs[(i + 1) % len(vs)]
        nx += (a[1] - b[1]) * (a[2] + b[2])
        ny += (a[2] - b[2]) * (a[0] + b[0])
        nz += (a[0] - b[0]) * (a[1] + b[1])
    return (nx, ny, nz)
