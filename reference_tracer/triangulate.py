"""The canonical triangulation of a polygon: the ear clipping every engine uses (issue 26).

A polygon with vertex normals *is* these triangles (README "Smooth patches"), so every engine must cut it the
same way: the reference packs them as smooth triangles, POV-Ray writes them as ``smooth_triangle`` s, Mitsuba
as a mesh with vertex normals, and Mitsuba's flat polygons have always been these triangles. Plain Python on
floats (no numba): it runs once per polygon at conversion or packing time. ``harness.scene.triangulate`` is
the harness's entry point (it takes a :class:`~harness.scene.Polygon`).

The algorithm, so that an engine written elsewhere can reproduce it exactly:

1. ``n = unit(unit(Newell(v)))`` (Newell's sum over the vertices taken relative to ``v_0``); ``t =
   unit(v_1 − v_0)``, ``bt = n × t``; every vertex projected to ``(x, y) = ((v − v_0)·t, (v − v_0)·bt)``
   (counter-clockwise around ``n``);
2. with ``idx`` the remaining vertex indices in order, repeat while more than 3 remain: scan ``k = 0, 1, …``
   for the first corner ``(a, b, c) = (idx[k−1], idx[k], idx[k+1])`` (cyclic) that is convex (twice its signed
   area ``> 0``) and holds no other remaining vertex (one whose projected point differs from a, b and c) inside
   or on its edges; emit ``(a, b, c)``, remove ``b``, restart the scan; if no corner qualifies (numerically
   stuck), or after ``10·n²`` scans, stop;
3. fan what remains from its first index: ``(idx[0], idx[k], idx[k + 1])``.

Every triangle keeps the polygon's winding, so its right-hand-rule normal is the polygon's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec = tuple[float, float, float]


def _sub(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit(a: Sequence[float]) -> Vec:
    norm = math.sqrt(_dot(a, a))
    return (a[0] / norm, a[1] / norm, a[2] / norm)


def newell(verts: Sequence[Sequence[float]]) -> Vec:
    """Newell's area-weighted normal (length = 2 × area), relative to the first vertex, right-hand rule."""
    o = verts[0]
    vs = [_sub(v, o) for v in verts]
    nx = ny = nz = 0.0
    for i, a in enumerate(vs):
        b = vs[(i + 1) % len(vs)]
        nx += (a[1] - b[1]) * (a[2] + b[2])
        ny += (a[2] - b[2]) * (a[0] + b[0])
        nz += (a[0] - b[0]) * (a[1] + b[1])
    return (nx, ny, nz)


def ear_clip(vertices: Sequence[Sequence[float]]) -> list[tuple[int, int, int]]:
    """The canonical triangles (vertex index triples, the polygon's winding) of a planar simple polygon."""
    verts = [tuple(float(c) for c in v) for v in vertices]
    n = _unit(_unit(newell(verts)))
    t = _unit(_sub(verts[1], verts[0]))
    bt = _cross(n, t)
    pts = [(_dot(_sub(v, verts[0]), t), _dot(_sub(v, verts[0]), bt)) for v in verts]  # CCW around n
    idx = list(range(len(verts)))
    tris: list[tuple[int, int, int]] = []

    def area2(a: int, b_: int, c: int) -> float:
        (ax, ay), (bx, by), (cx, cy) = pts[a], pts[b_], pts[c]
        return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)

    def inside(p: int, a: int, b_: int, c: int) -> bool:
        return area2(a, b_, p) >= 0 and area2(b_, c, p) >= 0 and area2(c, a, p) >= 0

    guard = 0
    while len(idx) > 3 and guard < 10 * len(verts) ** 2:
        guard += 1
        m = len(idx)
        for k in range(m):
            a, b_, c = idx[(k - 1) % m], idx[k], idx[(k + 1) % m]
            if area2(a, b_, c) <= 0:
                continue  # reflex or degenerate corner
            if any(inside(p, a, b_, c) for p in idx if p not in (a, b_, c) and pts[p] not in
                   (pts[a], pts[b_], pts[c])):
                continue
            tris.append((a, b_, c))
            idx.pop(k)
            break
        else:  # numerically stuck: fall back to a fan of what is left
            break
    for k in range(1, len(idx) - 1):
        tris.append((idx[0], idx[k], idx[k + 1]))
    return tris
