"""Batch kernels for benchmarks and the stability suite: many rays, one call, parallel over rays.

Rays are AoS ``(N, 3)`` C-contiguous arrays (``origins``, ``dirs``) of float32 or float64; every other float
argument is cast to their dtype, so a float32 batch runs in float32 throughout. Per-ray scalar code in
``prange`` (chunks of :data:`CHUNK` rays); no allocation inside the kernels (the BVH traversal stacks live on the
machine stack, :mod:`.stackmem`).

Vectorisation (the single-primitive kernels): the wrappers pass the rays as *flat* ``(3N,)`` views and the
kernels index them as ``a[3i + k]`` with an **unsigned** ``3i`` whose constants are written inside the
``prange`` body (hoisted outside it they become run-time parameters of numba's parfor function, and the stride
is unknown again). Indexing the ``(N, 3)`` array directly makes the
row stride a run-time value, and LLVM then versions the vector loop on "stride == 1", which a C-contiguous
``(N, 3)`` array never satisfies: only the scalar fallback ran (0.1 of the copy bound). A signed flat index still
carries numba's negative-index wrap-around select, which turns the loads into gathers. With both removed the
loop becomes an interleaved (stride-3) vector loop: ~5–6× faster, bit-identical results.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange

from reference_tracer.geometry import ray_triangle_t
from reference_tracer.pack import PackedScene, pack_scene
from reference_tracer.precision import DEVICE_OPTIONS, KERNEL_OPTIONS, dtype_of, lit
from reference_tracer.scene_query import any_hit, closest_hit

CHUNK = 4096


def _rays(origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    origins = np.ascontiguousarray(origins)
    if origins.dtype not in (np.float32, np.float64):
        origins = origins.astype(np.float64)
    dirs = np.ascontiguousarray(dirs, origins.dtype)
    if origins.ndim != 2 or origins.shape[1] != 3 or dirs.shape != origins.shape:
        raise ValueError(f"origins and dirs must both be (N, 3), got {origins.shape} and {dirs.shape}")
    return origins, dirs


@njit(parallel=True, **KERNEL_OPTIONS)
def _sphere_kernel(origins: np.ndarray, dirs: np.ndarray, center: np.ndarray, radius: float,
                   out_t: np.ndarray, textbook: bool) -> None:
    """The arithmetic of :func:`~.geometry.ray_sphere_t` / ``ray_sphere_t_textbook`` (same operations in the
    same order, so bit-identical results), written with selects instead of branches so that LLVM vectorises
    the loop. ``origins``/``dirs`` are the flat ``(3N,)`` views of the ``(N, 3)`` rays (see the module doc)."""
    cx = center[0]
    cy = center[1]
    cz = center[2]
    rr = radius * radius
    zero = lit(0.0, radius)
    two = lit(2.0, radius)
    four = lit(4.0, radius)
    inf = lit(np.inf, radius)
    n = out_t.shape[0]
    if textbook:
        for i in prange(n):
            j = np.uint64(i) * np.uint64(3)
            fx = origins[j] - cx
            fy = origins[j + np.uint64(1)] - cy
            fz = origins[j + np.uint64(2)] - cz
            dx = dirs[j]
            dy = dirs[j + np.uint64(1)]
            dz = dirs[j + np.uint64(2)]
            aa = dx * dx + dy * dy + dz * dz
            bb = two * (fx * dx + fy * dy + fz * dz)
            cc = (fx * fx + fy * fy + fz * fz) - rr
            disc = bb * bb - four * aa * cc
            root = math.sqrt(max(disc, zero))
            two_a = two * aa
            t0 = (-bb - root) / two_a
            t1 = (-bb + root) / two_a
            t = t0 if zero < t0 < inf else (t1 if zero < t1 < inf else inf)
            out_t[i] = t if disc >= zero else inf
    else:
        for i in prange(n):
            j = np.uint64(i) * np.uint64(3)
            fx = origins[j] - cx
            fy = origins[j + np.uint64(1)] - cy
            fz = origins[j + np.uint64(2)] - cz
            dx = dirs[j]
            dy = dirs[j + np.uint64(1)]
            dz = dirs[j + np.uint64(2)]
            a = dx * dx + dy * dy + dz * dz
            b = fx * dx + fy * dy + fz * dz
            k = b / a
            gx = fx - k * dx
            gy = fy - k * dy
            gz = fz - k * dz
            disc = a * (rr - (gx * gx + gy * gy + gz * gz))
            cc = (fx * fx + fy * fy + fz * fz) - rr
            root = math.sqrt(max(disc, zero))
            q = -b - root if b >= zero else -b + root
            ta = cc / q
            tb = q / a
            t0 = min(ta, tb)
            t1 = max(ta, tb)
            t = t0 if zero < t0 < inf else (t1 if zero < t1 < inf else inf)
            out_t[i] = t if (disc >= zero and q != zero) else inf


@njit(parallel=True, **KERNEL_OPTIONS)
def _sphere_kernel_robust_f32(origins: np.ndarray, dirs: np.ndarray, center: np.ndarray, radius: np.float32,
                              out_t: np.ndarray) -> None:
    """The robust float32 form of :func:`_sphere_kernel` with one division fewer, bit-identical results.

    ``ray_sphere_t`` rounds both roots ``t_a = c'/q`` and ``t_b = q/a`` and keeps the smaller one in
    ``(0, ∞)``. Which one that is follows from signs and an *exact* comparison, so only the chosen quotient is
    divided: ``a > 0`` and ``sign(t_b) = sign(q)``, ``sign(t_a) = sign(c')·sign(q)``; so for ``q < 0`` only
    ``t_a`` can be positive, for ``q > 0, c' ≤ 0`` only ``t_b``, and for ``q > 0, c' > 0`` both are, the nearer
    being ``t_a`` iff ``c'·a < q²``. Rounding to nearest is monotonic, so the nearer exact quotient gives the
    smaller rounded one. In float64 the products of float32 values are exact (48 ≤ 53 bits, no overflow or
    underflow), so the comparison is exact; the nearer quotient rounds to 0 in float32 (then the other root is
    the answer) iff it is ≤ 2⁻¹⁵⁰, also tested exactly in float64 (``num ≤ den·2⁻¹⁵⁰``). The remaining
    division ``b'/a`` of the discriminant and the square root are those of ``ray_sphere_t``."""
    cx = center[0]
    cy = center[1]
    cz = center[2]
    rr = radius * radius
    zero = np.float32(0.0)
    inf = np.float32(np.inf)
    lim = np.float64(2.0 ** -150)
    for i in prange(out_t.shape[0]):
        j = np.uint64(i) * np.uint64(3)
        fx = origins[j] - cx
        fy = origins[j + np.uint64(1)] - cy
        fz = origins[j + np.uint64(2)] - cz
        dx = dirs[j]
        dy = dirs[j + np.uint64(1)]
        dz = dirs[j + np.uint64(2)]
        a = dx * dx + dy * dy + dz * dz
        b = fx * dx + fy * dy + fz * dz
        k = b / a
        gx = fx - k * dx
        gy = fy - k * dy
        gz = fz - k * dz
        disc = a * (rr - (gx * gx + gy * gy + gz * gz))
        cc = (fx * fx + fy * fy + fz * fz) - rr
        root = math.sqrt(max(disc, zero))
        q = -b - root if b >= zero else -b + root
        c64 = np.float64(cc)
        q64 = np.float64(q)
        a64 = np.float64(a)
        near_a = c64 * a64 < q64 * q64
        use_a = (c64 > q64 * lim) if near_a else (q64 <= a64 * lim)
        use_a = use_a if cc > zero else False
        use_a = use_a if q > zero else True
        num = cc if use_a else q
        den = q if use_a else a
        t = num / den
        out_t[i] = t if (disc >= zero and q != zero and zero < t < inf) else inf


def intersect_sphere_batch(origins: np.ndarray, dirs: np.ndarray, center: Any, radius: float,
                           out_t: np.ndarray | None = None, textbook: bool = False) -> np.ndarray:
    """Nearest ``t > 0`` of each ray with one sphere (+inf on a miss), into ``out_t`` (N,) of the rays' dtype
    (allocated when None). ``textbook`` selects the At²+Bt+C quadratic instead of the robust one."""
    origins, dirs = _rays(origins, dirs)
    dt = origins.dtype.type
    if out_t is None:
        out_t = np.empty(origins.shape[0], dt)
    if out_t.dtype != origins.dtype or out_t.shape != (origins.shape[0],):
        raise ValueError("out_t must be (N,) of the rays' dtype")
    if dt is np.float32 and not textbook:
        _sphere_kernel_robust_f32(origins.reshape(-1), dirs.reshape(-1), np.asarray(center, dt), dt(radius),
                                  out_t)
    else:
        _sphere_kernel(origins.reshape(-1), dirs.reshape(-1), np.asarray(center, dt), dt(radius), out_t,
                       bool(textbook))
    return out_t


@njit(parallel=True, **KERNEL_OPTIONS)
def _triangle_kernel(origins: np.ndarray, dirs: np.ndarray, tri: np.ndarray, out_t: np.ndarray) -> None:
    a = (tri[0, 0], tri[0, 1], tri[0, 2])
    b = (tri[1, 0], tri[1, 1], tri[1, 2])
    c = (tri[2, 0], tri[2, 1], tri[2, 2])
    zero = lit(0.0, tri)
    inf = lit(np.inf, tri)
    for i in prange(out_t.shape[0]):
        j = np.uint64(i) * np.uint64(3)
        o = (origins[j], origins[j + np.uint64(1)], origins[j + np.uint64(2)])
        d = (dirs[j], dirs[j + np.uint64(1)], dirs[j + np.uint64(2)])
        out_t[i] = ray_triangle_t(o, d, a, b, c, zero, inf)


def intersect_triangle_batch(origins: np.ndarray, dirs: np.ndarray, a: Any, b: Any, c: Any,
                             out_t: np.ndarray | None = None) -> np.ndarray:
    """Nearest ``t > 0`` of each ray with the triangle ``(a, b, c)`` by the watertight Woop test (+inf on a
    miss), into ``out_t`` (N,) of the rays' dtype (allocated when None)."""
    origins, dirs = _rays(origins, dirs)
    dt = origins.dtype.type
    if out_t is None:
        out_t = np.empty(origins.shape[0], dt)
    if out_t.dtype != origins.dtype or out_t.shape != (origins.shape[0],):
        raise ValueError("out_t must be (N,) of the rays' dtype")
    _triangle_kernel(origins.reshape(-1), dirs.reshape(-1), np.ascontiguousarray([a, b, c], dt), out_t)
    return out_t


@njit(**DEVICE_OPTIONS)
def _closest_chunk(ps: PackedScene, origins: np.ndarray, dirs: np.ndarray, tmin: np.ndarray, tmax: np.ndarray,
                   textbook: bool, out_t: np.ndarray, out_obj: np.ndarray, out_tri: np.ndarray, ch: int) -> None:
    """Rays ``ch·CHUNK … (ch + 1)·CHUNK − 1`` of :func:`_closest_kernel` (the query is inlined here, outside the
    parfor, for the reason given in :func:`~.whitted.render_rows`). ``out_obj`` gets the object id (a mesh's
    for its triangles), ``out_tri`` the triangle's index in its mesh (−1 for other primitives and misses)."""
    n = out_t.shape[0]
    tbase = ps.tri_base
    for i in range(ch * CHUNK, min(n, (ch + 1) * CHUNK)):
        j = np.uint64(i) * np.uint64(3)
        o = (origins[j], origins[j + np.uint64(1)], origins[j + np.uint64(2)])
        d = (dirs[j], dirs[j + np.uint64(1)], dirs[j + np.uint64(2)])
        t, prim = closest_hit(ps, o, d, tmin[i], tmax[i], np.int64(-1), np.bool_(False), textbook)
        if prim >= tbase:
            out_obj[i] = ps.tri_obj[prim - tbase]
            out_tri[i] = ps.tri_local[prim - tbase]
        else:
            out_obj[i] = prim
            out_tri[i] = -1
        out_t[i] = t if prim >= 0 else lit(np.inf, t)


@njit(parallel=True, **KERNEL_OPTIONS)
def _closest_kernel(ps: PackedScene, origins: np.ndarray, dirs: np.ndarray, tmin: np.ndarray, tmax: np.ndarray,
                    textbook: bool, out_t: np.ndarray, out_obj: np.ndarray, out_tri: np.ndarray) -> None:
    n_chunks = (out_t.shape[0] + CHUNK - 1) // CHUNK
    for ch in prange(n_chunks):
        _closest_chunk(ps, origins, dirs, tmin, tmax, textbook, out_t, out_obj, out_tri, np.int64(ch))


@njit(**DEVICE_OPTIONS)
def _any_chunk(ps: PackedScene, origins: np.ndarray, dirs: np.ndarray, tmin: np.ndarray, tmax: np.ndarray,
               textbook: bool, out: np.ndarray, ch: int) -> None:
    """Rays of chunk ``ch`` of :func:`_any_kernel` (see :func:`_closest_chunk`)."""
    n = out.shape[0]
    for i in range(ch * CHUNK, min(n, (ch + 1) * CHUNK)):
        j = np.uint64(i) * np.uint64(3)
        o = (origins[j], origins[j + np.uint64(1)], origins[j + np.uint64(2)])
        d = (dirs[j], dirs[j + np.uint64(1)], dirs[j + np.uint64(2)])
        out[i] = any_hit(ps, o, d, tmin[i], tmax[i], np.int64(-1), np.bool_(False), textbook)


@njit(parallel=True, **KERNEL_OPTIONS)
def _any_kernel(ps: PackedScene, origins: np.ndarray, dirs: np.ndarray, tmin: np.ndarray, tmax: np.ndarray,
                textbook: bool, out: np.ndarray) -> None:
    n_chunks = (out.shape[0] + CHUNK - 1) // CHUNK
    for ch in prange(n_chunks):
        _any_chunk(ps, origins, dirs, tmin, tmax, textbook, out, np.int64(ch))


def _interval(x: Any, n: int, dt: type[np.floating]) -> np.ndarray:
    """``x`` (scalar or (n,)) as a new writeable (n,) array: ``broadcast_to`` gives a read-only view, which is
    contiguous (so passed on as it is) for an (n,) input or n = 1, and numba compiles a kernel once more for a
    read-only argument (a one-ray batch compiled the closest-hit kernel a second time, ~50 s)."""
    out = np.empty(n, dt)
    out[:] = np.asarray(x, dt)
    return out


def _packed(scene: PackedScene | dict[str, Any], dt: np.dtype) -> PackedScene:
    if isinstance(scene, PackedScene):
        if scene.spheres.dtype != dt:
            raise ValueError(f"packed scene is {scene.spheres.dtype}, rays are {dt}; pack with that precision")
        return scene
    return pack_scene(scene, np.dtype(dt).name)


def closest_hit_batch(scene: PackedScene | dict[str, Any], origins: np.ndarray, dirs: np.ndarray,
                      tmin: Any = 0.0, tmax: Any = np.inf,
                      quadratic: str = "robust", triangles: bool = False) -> tuple[np.ndarray, ...]:
    """Closest hit of each ray with ``tmin < t < tmax`` (scalars or (N,) arrays): returns ``(t, obj)``, ``t``
    (N,) in the rays' dtype (+inf on a miss) and ``obj`` (N,) int32 object index in scene order (−1 on a miss;
    a mesh's index for its triangles); with ``triangles`` also ``tri`` (N,) int32, the index of the triangle
    hit in its mesh's ``triangles`` (−1: not a triangle). ``scene`` is a :class:`PackedScene` of the rays'
    precision or a scene dict (packed on the fly)."""
    origins, dirs = _rays(origins, dirs)
    dt = origins.dtype.type
    ps = _packed(scene, origins.dtype)
    n = origins.shape[0]
    out_t = np.empty(n, dt)
    out_obj = np.empty(n, np.int32)
    out_tri = np.empty(n, np.int32)
    _closest_kernel(ps, origins.reshape(-1), dirs.reshape(-1), _interval(tmin, n, dt), _interval(tmax, n, dt),
                    quadratic == "textbook", out_t, out_obj, out_tri)
    return (out_t, out_obj, out_tri) if triangles else (out_t, out_obj)


def any_hit_batch(scene: PackedScene | dict[str, Any], origins: np.ndarray, dirs: np.ndarray,
                  tmax: Any = np.inf, tmin: Any = 0.0, quadratic: str = "robust") -> np.ndarray:
    """Is anything hit with ``tmin < t < tmax`` (scalars or (N,) arrays)? Returns (N,) bool (occlusion)."""
    origins, dirs = _rays(origins, dirs)
    dt = origins.dtype.type
    ps = _packed(scene, origins.dtype)
    n = origins.shape[0]
    out = np.empty(n, np.bool_)
    _any_kernel(ps, origins.reshape(-1), dirs.reshape(-1), _interval(tmin, n, dt), _interval(tmax, n, dt),
                quadratic == "textbook", out)
    return out


def warm_up(precision: str = "float64") -> None:
    """Compile (or load from cache) every batch kernel for ``precision`` on a few rays."""
    dt = dtype_of(precision)
    o = np.zeros((2, 3), dt)
    d = np.tile(np.array([0.0, 0.0, -1.0], dt), (2, 1))
    o[:, 2] = 5.0
    for tb in (False, True):
        intersect_sphere_batch(o, d, (0.0, 0.0, 0.0), 1.0, textbook=tb)
    intersect_triangle_batch(o, d, (-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (0.0, 1.0, 0.0))
    from reference_tracer.api import _warmup_scene

    for accel in ("none", "bvh"):
        ps = pack_scene(_warmup_scene(), precision, accel=accel)
        closest_hit_batch(ps, o, d)
        any_hit_batch(ps, o, d, 10.0)
