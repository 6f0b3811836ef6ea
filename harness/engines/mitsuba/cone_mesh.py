"""The triangle mesh Mitsuba renders for an open cone (Mitsuba 3 has no cone shape), and its emulation.

Mitsuba's ``cylinder`` plugin is an exact open cylinder (``p0``, ``p1``, ``radius``; no end caps; ``si.n =
normalize(dp_du × dp_dv)``, outward: src/shapes/cylinder.cpp), so a scene cylinder — and a cone with equal radii
— is that shape. A cone with unequal radii becomes :func:`cone_mesh`: :data:`CONE_SEGMENTS` planar facets
between the two rim circles (``b_i = b + rb·(cos θ_i u + sin θ_i v)``, ``a_i`` likewise at the apex with ``ra``,
``θ_i = 2πi/N``, ``(u, v, e)`` right-handed with ``e`` the axis from base to apex), each facet the triangles
``(b_i, b_{i+1}, a_{i+1})`` and ``(b_i, a_{i+1}, a_i)`` (a zero radius leaves one triangle per facet: the tip),
wound so that the right-hand-rule normal points away from the axis, as the cone's geometric normal does. The
vertices lie on the true surface (it is inscribed); they are rounded to float32 once, so the PLY Mitsuba reads
and the emulation's mesh are the same numbers.

The error this leaves is geometric and not below the lecture mode's threshold at any practical N: a facet's
normal differs from the surface normal by up to ``π/N`` in azimuth (0.014 rad at N = 128: ``N·L`` and
``(N·H)^n`` change by that order, far above 100 dB's 1e-5), and the silhouette moves inward by up to
``r·(1 − cos(π/N))`` (3.0e-4·r). So the converter declares the deviation ``cone-tessellation`` (scope: those
objects) with the emulation ``{"object": k, "replace": {"type": "mesh", "vertices", "triangles",
"material"}}``: the reference renders exactly these triangles, flat shaded, and Mitsuba must then pass its
normal thresholds against that image. N = 128 keeps the facets invisible at the canonical size (a facet of a
unit-radius cone is 0.049 units wide) for 256 triangles per cone.
"""

from __future__ import annotations

import math

import numpy as np

from harness.scene import OpenCone

#: Facets around a tessellated cone (module doc: the error and why this number).
CONE_SEGMENTS = 128


def _basis(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(u, v)`` completing the unit ``e`` to a right-handed orthonormal basis ``(u, v, e)`` (Duff et al. 2017)."""
    sg = math.copysign(1.0, float(e[2]))
    a = -1.0 / (sg + e[2])
    c = e[0] * e[1] * a
    return (np.array([1.0 + sg * e[0] * e[0] * a, sg * c, -sg * e[0]]),
            np.array([c, sg + e[1] * e[1] * a, -e[1]]))


def cone_mesh(o: OpenCone, segments: int = CONE_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (V, 3) float64 holding float32 values, triangles (T, 3) int64)`` of the open cone ``o``
    (module doc): ``segments`` facets, outward winding, no degenerate triangle."""
    b = np.asarray(o.base, np.float64)
    a = np.asarray(o.apex, np.float64)
    h = a - b
    e = h / np.linalg.norm(h)
    u, v = _basis(e)
    th = 2.0 * np.pi * np.arange(segments) / segments
    ring = np.cos(th)[:, None] * u + np.sin(th)[:, None] * v
    rb, ra = float(o.base_radius), float(o.apex_radius)
    n = segments
    i = np.arange(n)
    j = (i + 1) % n
    if ra == 0.0:
        verts = np.vstack([b + rb * ring, a[None, :]])
        tris = np.stack([i, j, np.full(n, n)], axis=1)
    elif rb == 0.0:
        verts = np.vstack([b[None, :], a + ra * ring])
        tris = np.stack([np.zeros(n, np.int64), 1 + j, 1 + i], axis=1)
    else:
        verts = np.vstack([b + rb * ring, a + ra * ring])
        tris = np.concatenate([np.stack([i, j, n + j], axis=1), np.stack([i, n + j, n + i], axis=1)])
    return verts.astype(np.float32).astype(np.float64), tris.astype(np.int64)


def emulation_edit(k: int, o: OpenCone, segments: int = CONE_SEGMENTS) -> dict[str, object]:
    """The emulation edit replacing object ``k`` (the cone ``o``) by its :func:`cone_mesh` (JSON-ready)."""
    verts, tris = cone_mesh(o, segments)
    return {"object": k, "replace": {"type": "mesh", "vertices": verts.tolist(), "triangles": tris.tolist(),
                                     "material": o.material}}
