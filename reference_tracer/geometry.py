"""Ray–primitive intersection kernels (scalar, one ray at a time).

A ray is ``p(t) = o + t·d`` (``d`` need not be unit length unless stated). Every function returns the ray
parameter ``t`` of the nearest intersection with ``tmin < t < tmax`` or ``+inf`` when there is none, in the
float type of its inputs (the same source compiles for float32 and float64, see :mod:`.precision`).

Primitives and their geometric normals (the scene-format conventions):

* sphere (centre ``c``, radius ``r``): ``|p − c|² = r²``, normal ``(p − c)/r`` (outward);
* plane (point ``q``, unit normal ``n``): ``(p − q)·n = 0``;
* polygon (planar, simple, convex or concave; vertices ``v_0 … v_{m−1}``): normal by the right-hand rule
  (Newell's method, precomputed at pack time);
* triangle (``a, b, c``): Woop, Benthin & Wald's watertight test (JCGT 2013).

Watertightness: triangles and polygons are decided *in ray space* (:func:`ray_space`): the ray is made the +z
axis by a permutation and a shear that depend on the ray only, so a vertex shared by two primitives projects to
bit-identical 2D coordinates in both, and an edge shared by two primitives has bit-identical edge functions (up
to an exact sign flip). Inside/outside decisions on shared edges and vertices are therefore consistent: a ray
through a shared edge or vertex hits at least one of the primitives (and, for the polygon crossing rule, exactly
one of two coplanar neighbours).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from reference_tracer.precision import DEVICE_OPTIONS, JIT_OPTIONS, half_ulp, lit
from reference_tracer.vecmath import Vec, dot, sub

RaySpace = tuple[int, int, int, float, float, float]


# ---------------------------------------------------------------------------------------------------------
# Spheres


@njit(**JIT_OPTIONS)
def sphere_roots(o: Vec, d: Vec, c: Vec, r: float) -> tuple[bool, float, float]:
    """Both roots ``t0 ≤ t1`` of the ray/sphere quadratic, the numerically robust way (Haines, Günther &
    Akenine-Möller, *Precision Improvements for Ray/Sphere Intersection*, Ray Tracing Gems ch. 7).

    With ``f = o − c``, ``a = d·d``, ``b' = f·d``, ``c' = f·f − r²`` the quadratic is ``a t² + 2b' t + c' = 0``.
    Its discriminant is evaluated without catastrophic cancellation as

        Δ = a·(r² − |f − (b'/a)·d|²)          (= b'² − a c', but accurate for distant or small spheres),

    and the roots without cancellation as ``q = −b' − sign(b')·√Δ``, ``t0 = c'/q``, ``t1 = q/a``
    (then ordered). A division-free pre-test (``a|f|² − b'² − a r² > 16ε·a(|f|² + r²)``, i.e. the line passes
    the centre farther than r by more than the rounding error) rejects clear misses first.
    Returns ``(hit, t0, t1)``; ``hit`` is False when ``Δ < 0`` (or the degenerate ``q = 0``).
    """
    zero = lit(0.0, r)
    f = sub(o, c)
    a = dot(d, d)
    b = dot(f, d)
    ff = dot(f, f)
    rr = r * r
    # Division-free early miss: a|g|² = a|f|² − b² exceeds a r² by more than its rounding error
    # (≤ 12ε·a(|f|² + r²)), so the exact test below would miss too. Saves 3 divisions and a sqrt per miss.
    if a * ff - b * b - a * rr > lit(16.0, r) * half_ulp(r) * a * (ff + rr):
        return False, zero, zero
    k = b / a
    g = (f[0] - k * d[0], f[1] - k * d[1], f[2] - k * d[2])
    disc = a * (rr - dot(g, g))
    if disc < zero:
        return False, zero, zero
    cc = ff - rr
    root = math.sqrt(disc)
    q = -b - root if b >= zero else -b + root
    if q == zero:
        return False, zero, zero
    t0 = cc / q
    t1 = q / a
    if t0 > t1:
        t0, t1 = t1, t0
    return True, t0, t1


@njit(**JIT_OPTIONS)
def sphere_roots_textbook(o: Vec, d: Vec, c: Vec, r: float) -> tuple[bool, float, float]:
    """Both roots ``t0 ≤ t1`` of the ray/sphere quadratic, the textbook way (for the stability suite).

    ``A t² + B t + C = 0`` with ``A = d·d``, ``B = 2 (o − c)·d``, ``C = |o − c|² − r²``;
    ``t = (−B ∓ √(B² − 4AC)) / 2A``. Loses all precision when ``B² ≫ 4AC`` (small or distant spheres) and when
    ``−B ≈ √(B² − 4AC)`` (the near root of a ray starting on the sphere).
    """
    zero = lit(0.0, r)
    f = sub(o, c)
    aa = dot(d, d)
    bb = lit(2.0, r) * dot(f, d)
    cc = dot(f, f) - r * r
    disc = bb * bb - lit(4.0, r) * aa * cc
    if disc < zero:
        return False, zero, zero
    root = math.sqrt(disc)
    two_a = lit(2.0, r) * aa
    return True, (-bb - root) / two_a, (-bb + root) / two_a


@njit(**DEVICE_OPTIONS)
def nearest_root(hit: bool, t0: float, t1: float, tmin: float, tmax: float) -> float:
    """The smaller of the roots ``t0 ≤ t1`` inside the open interval ``(tmin, tmax)``, or +inf."""
    if hit:
        if tmin < t0 < tmax:
            return t0
        if tmin < t1 < tmax:
            return t1
    return lit(np.inf, t0)


@njit(**JIT_OPTIONS)
def ray_sphere_t(o: Vec, d: Vec, c: Vec, r: float, tmin: float, tmax: float) -> float:
    """Nearest ``t ∈ (tmin, tmax)`` with ``|o + t d − c| = r`` using the robust quadratic of
    :func:`sphere_roots` (``b' = f·d``, ``Δ = a(r² − |f − (b'/a)d|²)``, ``q = −b' − sign(b')√Δ``,
    ``t0 = c'/q``, ``t1 = q/a``); +inf on a miss."""
    hit, t0, t1 = sphere_roots(o, d, c, r)
    return nearest_root(hit, t0, t1, tmin, tmax)


@njit(**JIT_OPTIONS)
def ray_sphere_t_textbook(o: Vec, d: Vec, c: Vec, r: float, tmin: float, tmax: float) -> float:
    """Nearest ``t ∈ (tmin, tmax)`` with ``|o + t d − c| = r`` using the textbook quadratic
    ``t = (−B ∓ √(B² − 4AC)) / 2A`` of :func:`sphere_roots_textbook`; +inf on a miss."""
    hit, t0, t1 = sphere_roots_textbook(o, d, c, r)
    return nearest_root(hit, t0, t1, tmin, tmax)


# ---------------------------------------------------------------------------------------------------------
# Planes


@njit(**JIT_OPTIONS)
def ray_plane_t(o: Vec, d: Vec, q: Vec, n: Vec, tmin: float, tmax: float) -> float:
    """``t = ((q − o)·n) / (d·n)`` for the plane through ``q`` with normal ``n``, if ``tmin < t < tmax``;
    +inf when the ray is parallel to the plane (``d·n = 0``) or the hit is outside the interval."""
    denom = dot(d, n)
    if denom == lit(0.0, denom):
        return lit(np.inf, denom)
    t = dot(sub(q, o), n) / denom
    if tmin < t < tmax:
        return t
    return lit(np.inf, denom)


# ---------------------------------------------------------------------------------------------------------
# Ray space (Woop, Benthin & Wald 2013)


@njit(**DEVICE_OPTIONS)
def ray_space(d: Vec) -> RaySpace:
    """The permutation and shear that map the ray direction to +z (Woop et al. 2013, §3).

    ``kz`` = the axis of the largest ``|d_k|``, ``kx = (kz+1) mod 3``, ``ky = (kx+1) mod 3``, swapped when
    ``d_kz < 0`` to keep the winding; shear ``S = (d_kx/d_kz, d_ky/d_kz, 1/d_kz)``. A point ``p`` maps to
    ``(p_kx − o_kx − S_x (p_kz − o_kz), p_ky − o_ky − S_y (p_kz − o_kz))`` in the 2D plane seen along the ray,
    where the ray itself is the origin ``(0, 0)``. Returns ``(kx, ky, kz, Sx, Sy, Sz)``.
    """
    ax = abs(d[0])
    ay = abs(d[1])
    az = abs(d[2])
    if ax > ay and ax > az:
        kz = 0
    elif ay > az:
        kz = 1
    else:
        kz = 2
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    dz = d[kz]
    if dz < lit(0.0, dz):
        kx, ky = ky, kx
    one = lit(1.0, dz)
    return kx, ky, kz, d[kx] / dz, d[ky] / dz, one / dz


@njit(**DEVICE_OPTIONS)
def edge_function(ax: float, ay: float, bx: float, by: float) -> float:
    """The 2D edge function ``ax·by − ay·bx`` (twice the signed area of the triangle (0, a, b)), evaluated in
    float64. For float32 inputs the products are exact in float64, so the sign is exact (Woop et al.'s
    double-precision fallback, applied always); ``edge(b, a) = −edge(a, b)`` bit for bit."""
    return np.float64(ax) * np.float64(by) - np.float64(ay) * np.float64(bx)


# ---------------------------------------------------------------------------------------------------------
# Triangles


@njit(**DEVICE_OPTIONS)
def ray_triangle_t_rs(o: Vec, rs: RaySpace, a: Vec, b: Vec, c: Vec, tmin: float, tmax: float) -> float:
    """Watertight ray/triangle test (Woop, Benthin & Wald, JCGT 2(1), 2013) with a precomputed
    :func:`ray_space` ``rs``.

    Project ``A = a − o``, ``B``, ``C`` to ray space (``A_x = A_kx − S_x A_kz``, ``A_y = A_ky − S_y A_kz``);
    edge functions ``U = C_x B_y − C_y B_x``, ``V = A_x C_y − A_y C_x``, ``W = B_x A_y − B_y A_x`` (exact sign,
    :func:`edge_function`). Miss if they have mixed signs or ``det = U + V + W = 0``; otherwise with
    ``A_z = S_z A_kz`` (etc.) ``t = (U A_z + V B_z + W C_z) / det``. Both faces are hit (no culling). Points on
    an edge or vertex (some of U, V, W zero) count as inside, so neighbours never leave a crack.
    """
    kx, ky, kz, sx, sy, sz = rs
    akz = a[kz] - o[kz]
    bkz = b[kz] - o[kz]
    ckz = c[kz] - o[kz]
    ax = (a[kx] - o[kx]) - sx * akz
    ay = (a[ky] - o[ky]) - sy * akz
    bx = (b[kx] - o[kx]) - sx * bkz
    by = (b[ky] - o[ky]) - sy * bkz
    cx = (c[kx] - o[kx]) - sx * ckz
    cy = (c[ky] - o[ky]) - sy * ckz
    return woop_t(ax, ay, bx, by, cx, cy, akz, bkz, ckz, sz, tmin, tmax)


@njit(**DEVICE_OPTIONS)
def woop_t(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, akz: float, bkz: float,
           ckz: float, sz: float, tmin: float, tmax: float) -> float:
    """The decision of :func:`ray_triangle_t_rs` from the vertices already in ray space (``A_x, A_y`` … and
    the unscaled ``A_kz`` …): edge functions, the mixed-sign and ``det = 0`` misses, then ``t`` in ``(tmin,
    tmax)`` or +inf. Shared with the mesh kernel (:func:`~.scene_query.tri_hit`), so both give the same bits."""
    inf = lit(np.inf, sz)
    u64 = edge_function(cx, cy, bx, by)
    v64 = edge_function(ax, ay, cx, cy)
    w64 = edge_function(bx, by, ax, ay)
    if (u64 < 0.0 or v64 < 0.0 or w64 < 0.0) and (u64 > 0.0 or v64 > 0.0 or w64 > 0.0):
        return inf
    u = lit(u64, sz)
    v = lit(v64, sz)
    w = lit(w64, sz)
    det = u + v + w
    if det == lit(0.0, sz):
        return inf
    t = (u * (sz * akz) + v * (sz * bkz) + w * (sz * ckz)) / det
    if tmin < t < tmax:
        return t
    return inf


@njit(**JIT_OPTIONS)
def ray_triangle_t(o: Vec, d: Vec, a: Vec, b: Vec, c: Vec, tmin: float, tmax: float) -> float:
    """Watertight ray/triangle intersection (Woop, Benthin & Wald 2013): :func:`ray_space` of ``d`` then
    :func:`ray_triangle_t_rs`. Returns ``t ∈ (tmin, tmax)`` or +inf."""
    return ray_triangle_t_rs(o, ray_space(d), a, b, c, tmin, tmax)


# ---------------------------------------------------------------------------------------------------------
# Polygons


@njit(**DEVICE_OPTIONS)
def point_in_polygon_rs(o: Vec, rs: RaySpace, verts: np.ndarray, start: int, end: int) -> bool:
    """Does the ray (the 2D origin of ray space) pass through the polygon ``verts[start:end]``?

    Crossing-number (even–odd) test on the ray-space projections ``(x_i, y_i)`` of the vertices: cast the 2D
    half-line ``y = 0, x > 0`` and count the edges it crosses. An edge straddles the line when exactly one of
    its endpoints has ``y > 0`` (half-open rule: a vertex with ``y = 0`` counts as below). Ordering the
    straddling edge as ``lo`` (y ≤ 0) → ``hi`` (y > 0), its crossing lies at ``x ≥ 0`` iff
    ``edge(lo, hi) = lo_x hi_y − lo_y hi_x ≥ 0`` (tie: counts). Both rules depend only on the edge's two
    vertices, not on the polygon or its orientation, so two polygons that share an edge or a vertex evaluate the
    very same numbers there: the decisions are those of a single consistently perturbed point, and a ray
    through a shared edge/vertex is inside exactly one of two coplanar neighbours (no cracks, no double hits).
    Works for convex and concave (simple) polygons alike.
    """
    kx, ky, kz, sx, sy, sz = rs
    zero = lit(0.0, sz)
    inside = False
    j = end - 1
    pz = verts[j, kz] - o[kz]
    px = (verts[j, kx] - o[kx]) - sx * pz
    py = (verts[j, ky] - o[ky]) - sy * pz
    for i in range(start, end):
        qz = verts[i, kz] - o[kz]
        qx = (verts[i, kx] - o[kx]) - sx * qz
        qy = (verts[i, ky] - o[ky]) - sy * qz
        p_up = py > zero
        q_up = qy > zero
        if p_up != q_up:
            if q_up:
                e = edge_function(px, py, qx, qy)
            else:
                e = edge_function(qx, qy, px, py)
            if e >= 0.0:
                inside = not inside
        px = qx
        py = qy
    return inside


@njit(**DEVICE_OPTIONS)
def ray_polygon_t_rs(o: Vec, d: Vec, rs: RaySpace, verts: np.ndarray, start: int, end: int, n: Vec,
                     tmin: float, tmax: float) -> float:
    """Ray/polygon intersection with a precomputed :func:`ray_space`: the supporting-plane hit
    ``t = ((v_0 − o)·n) / (d·n)`` (must lie in ``(tmin, tmax)``), then the watertight ray-space crossing test
    :func:`point_in_polygon_rs`. +inf on a miss or when the ray is parallel to the polygon's plane."""
    v0 = (verts[start, 0], verts[start, 1], verts[start, 2])
    t = ray_plane_t(o, d, v0, n, tmin, tmax)
    if t == lit(np.inf, t):
        return t
    if point_in_polygon_rs(o, rs, verts, start, end):
        return t
    return lit(np.inf, t)


@njit(**JIT_OPTIONS)
def ray_polygon_t(o: Vec, d: Vec, verts: np.ndarray, n: Vec, tmin: float, tmax: float) -> float:
    """Ray/polygon intersection for the polygon ``verts`` (an (m, 3) array, m ≥ 3, planar, normal ``n``):
    plane hit ``t = ((v_0 − o)·n)/(d·n)`` and the watertight ray-space crossing-number test
    (:func:`point_in_polygon_rs`). Returns ``t ∈ (tmin, tmax)`` or +inf."""
    return ray_polygon_t_rs(o, d, ray_space(d), verts, 0, verts.shape[0], n, tmin, tmax)
