"""Generated benchmark and test meshes (numpy only, no downloads): the displaced subdivided icosphere.

:func:`icosphere` subdivides the 20 faces of the regular icosahedron by edge midpoints ``levels`` times
(``20·4^levels`` triangles: 1 280 / 20 480 / 327 680 / 1 310 720 for levels 3 / 5 / 7 / 8, the "1.3 k / 20 k /
330 k / 1 M" meshes of issue 16), projects every vertex onto the unit sphere and displaces it radially by
``r(u) = 1 + amplitude · Σ_k sin(f_k·(u·a_k) + φ_k) / K`` (a fixed sum of K = 4 plane waves over the unit
direction ``u``), then scales and translates it. Midpoints are shared between the two faces of an edge (one
vertex per edge, found by ``np.unique`` on the edge's sorted vertex pair), so the mesh is closed and
watertight: neighbouring triangles reference bit-identical vertices. Winding is counter-clockwise seen from
outside, so the geometric normal ``(b − a) × (c − a)`` points outward. Everything is array code: one
``np.unique`` per level, no Python loop per triangle.

Ray sets for the mesh benchmarks (fixed seeds; the same in every process): :func:`primary_rays` (coherent: a
pinhole camera's pixel grid framing the mesh), :func:`incoherent_rays` (origins uniform in the mesh's bounding
box, directions uniform on the sphere) and :func:`shadow_rays` (from random points on the mesh, lifted off the
surface, towards a light: the lit side's rays are free, the far side's blocked by the mesh itself, ~half).
"""

from __future__ import annotations

import numpy as np

#: Subdivision levels of the benchmark meshes, by the name used in the benchmark rows.
MESH_LEVELS = {"1k": 3, "20k": 5, "330k": 7, "1m": 8}

_WAVES = np.array([[0.36, 0.48, 0.80, 7.0, 0.3], [-0.60, 0.80, 0.0, 11.0, 1.1],
                   [0.0, -0.60, 0.80, 5.0, 2.0], [0.80, 0.0, -0.60, 17.0, 0.7]])


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    p = (1.0 + 5.0 ** 0.5) / 2.0
    v = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p], [0, -1, -p], [0, 1, -p],
                  [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], np.int64)
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def _subdivide(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One midpoint subdivision: each triangle (a, b, c) → (a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)."""
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    lo = np.minimum(edges[:, 0], edges[:, 1])
    hi = np.maximum(edges[:, 0], edges[:, 1])
    uniq, inv = np.unique(lo * np.int64(v.shape[0]) + hi, return_inverse=True)  # one int64 key per edge
    ulo, uhi = np.divmod(uniq, np.int64(v.shape[0]))
    mid = v[ulo] + v[uhi]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    m = inv.reshape(3, -1).T + v.shape[0]  # (T, 3): midpoints of ab, bc, ca
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    ab, bc, ca = m[:, 0], m[:, 1], m[:, 2]
    nf = np.concatenate([np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1), np.stack([c, ca, bc], 1),
                         np.stack([ab, bc, ca], 1)])
    return np.concatenate([v, mid]), nf


def icosphere(levels: int, *, amplitude: float = 0.08, radius: float = 1.0,
              center: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (V, 3) float64, triangles (T, 3) int32)`` of the displaced icosphere (module docstring):
    ``T = 20·4^levels``, ``V = T/2 + 2``; ``amplitude`` is the radial displacement relative to ``radius``
    (0 = the plain sphere)."""
    if levels < 0:
        raise ValueError(f"levels must be ≥ 0, got {levels}")
    v, f = _icosahedron()
    for _ in range(levels):
        v, f = _subdivide(v, f)
    w = _WAVES
    dirs = w[:, :3] / np.linalg.norm(w[:, :3], axis=1, keepdims=True)
    r = 1.0 + amplitude * np.mean(np.sin((v @ dirs.T) * w[:, 3] + w[:, 4]), axis=1)
    verts = v * (radius * r)[:, None] + np.asarray(center, np.float64)
    return verts, f.astype(np.int32)


def mesh_object(levels: int, material: str = "m", **kw: object) -> dict[str, object]:
    """The icosphere as a reference-tracer mesh object ``{"type": "mesh", "vertices", "triangles", "material"}``."""
    verts, tris = icosphere(levels, **kw)  # type: ignore[arg-type]
    return {"type": "mesh", "vertices": verts, "triangles": tris, "material": material}


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def primary_rays(verts: np.ndarray, n: int, dtype: type = np.float32) -> tuple[np.ndarray, np.ndarray]:
    """``n`` coherent primary rays (a ⌈√n⌉-wide pixel grid in row order, truncated to n) of a camera on +z at
    3 bounding radii from the mesh's centre, its vertical fov framing the bounding sphere (~60 % of the rays
    hit a sphere-like mesh)."""
    c = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    r = float(np.max(np.linalg.norm(verts - c, axis=1)))
    side = int(np.ceil(np.sqrt(n)))
    eye = c + np.array([0.0, 0.0, 3.0 * r])
    half = np.tan(np.arcsin(1.0 / 3.0))  # the bounding sphere's angular radius seen from the eye
    u = (np.arange(side) + 0.5) / side * 2.0 - 1.0
    x, y = np.meshgrid(u * half, -u * half)
    d = _unit(np.stack([x.ravel(), y.ravel(), -np.ones(side * side)], axis=1))[:n]
    o = np.broadcast_to(eye, d.shape)
    return np.ascontiguousarray(o, dtype), np.ascontiguousarray(d, dtype)


def incoherent_rays(verts: np.ndarray, n: int, dtype: type = np.float32,
                    seed: int = 11) -> tuple[np.ndarray, np.ndarray]:
    """``n`` incoherent rays: origins uniform in the mesh's bounding box, directions uniform on the sphere."""
    rng = np.random.default_rng(seed)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    o = rng.uniform(lo, hi, (n, 3))
    d = _unit(rng.normal(size=(n, 3)))
    return np.ascontiguousarray(o, dtype), np.ascontiguousarray(d, dtype)


def shadow_rays(verts: np.ndarray, tris: np.ndarray, n: int, dtype: type = np.float32,
                seed: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` shadow rays ``(origins, unit dirs, tmax)`` from uniform random points of random triangles, lifted
    by 10⁻⁴ bounding radii along the triangle's outward normal (so no ray starts on a triangle), to a light at
    4 bounding radii from the centre; ``tmax`` = the distance to the light."""
    rng = np.random.default_rng(seed)
    c = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    r = float(np.max(np.linalg.norm(verts - c, axis=1)))
    k = rng.integers(0, tris.shape[0], n)
    a, b, cc = verts[tris[k, 0]], verts[tris[k, 1]], verts[tris[k, 2]]
    u, w = rng.uniform(size=(2, n, 1))
    flip = (u + w) > 1.0
    u, w = np.where(flip, 1.0 - u, u), np.where(flip, 1.0 - w, w)
    p = a + u * (b - a) + w * (cc - a) + 1e-4 * r * _unit(np.cross(b - a, cc - a))
    light = c + 4.0 * r * _unit(np.array([[0.4, 0.8, 0.45]]))[0]
    to = light - p
    dist = np.linalg.norm(to, axis=1)
    o = np.ascontiguousarray(p, dtype)
    d = np.ascontiguousarray(to / dist[:, None], dtype)
    return o, d, np.ascontiguousarray(dist, dtype)
