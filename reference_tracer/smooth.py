"""The shading normal of a smooth triangle (issue 26; README "Smooth patches", docs/TEAM.md "SMOOTH PATCHES").

    N_s = normalize(b0 n̂_a + b1 n̂_b + b2 n̂_c)

with ``n̂`` the unit vertex normals (normalised in float64 at packing, :func:`~.pack._vertex_normals`) and
``(b0, b1, b2)`` the barycentric weights of the hit point ``p`` in the triangle ``(a, b, c)``, computed from the
point as POV-Ray 3.7 does (triangle.cpp ``SmoothTriangle::Normal``): with ``e1 = b − a``, ``e2 = c − a``,
``q = p − a`` and ``N = e1 × e2``, ``b1 = ((q × e2)·N)/(N·N)``, ``b2 = ((e1 × q)·N)/(N·N)``, ``b0 = 1 − b1 −
b2``. A zero or non-finite sum (vertex normals that cancel) gives the geometric normal. The caller flips the
result to face the ray (:func:`~.shading.facing_normal`); the geometric normal keeps deciding entering/leaving
and the side new rays start on.

Kept out of the flat hot path: the integrator calls it only when ``ps.smooth`` (a scene constant) and the
triangle's flag is set, so the intersection walks (BVH, lanes) are untouched.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from reference_tracer.precision import DEVICE_OPTIONS, lit
from reference_tracer.vecmath import Vec, cross, dot, sub


@njit(**DEVICE_OPTIONS)
def smooth_normal(tri_verts: np.ndarray, tri_index: np.ndarray, tri_vnormal: np.ndarray, k: int, p: Vec,
                  n_geo: Vec) -> Vec:
    """N_s of triangle ``k`` at ``p`` (module docstring); ``n_geo`` when the interpolated sum vanishes."""
    ia = tri_index[k, 0]
    ib = tri_index[k, 1]
    ic = tri_index[k, 2]
    a = (tri_verts[ia, 0], tri_verts[ia, 1], tri_verts[ia, 2])
    e1 = sub((tri_verts[ib, 0], tri_verts[ib, 1], tri_verts[ib, 2]), a)
    e2 = sub((tri_verts[ic, 0], tri_verts[ic, 1], tri_verts[ic, 2]), a)
    q = sub(p, a)
    n = cross(e1, e2)
    inv = lit(1.0, p[0]) / dot(n, n)
    b1 = dot(cross(q, e2), n) * inv
    b2 = dot(cross(e1, q), n) * inv
    b0 = lit(1.0, p[0]) - b1 - b2
    x = b0 * tri_vnormal[k, 0] + b1 * tri_vnormal[k, 3] + b2 * tri_vnormal[k, 6]
    y = b0 * tri_vnormal[k, 1] + b1 * tri_vnormal[k, 4] + b2 * tri_vnormal[k, 7]
    z = b0 * tri_vnormal[k, 2] + b1 * tri_vnormal[k, 5] + b2 * tri_vnormal[k, 8]
    len2 = x * x + y * y + z * z
    if not (len2 > lit(0.0, len2)) or not math.isfinite(len2):
        return n_geo
    s = lit(1.0, len2) / math.sqrt(len2)
    return (x * s, y * s, z * s)
