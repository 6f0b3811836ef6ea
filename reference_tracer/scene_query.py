"""Scene queries for one ray: closest hit, any (opaque) hit, and the shadow transmittance of a segment.

All take the :class:`~reference_tracer.pack.PackedScene`, the ray ``o + t·d``, the open interval
``(tmin, tmax)``, the primitive the ray leaves (``self_obj``, a *primitive id*, −1 for none; ``self_inward``: it
leaves a sphere towards its inside, see :mod:`.offset`) and the sphere quadratic (``textbook``). Primitive ids
(:mod:`.pack`): below ``ps.tri_base`` an object (sphere, plane, polygon), from it on a mesh triangle
(:func:`tri_hit`, Woop et al.'s watertight test); :func:`closest_hit` reports the primitive id, so a ray leaving
a mesh triangle excludes that triangle only. Planes are always tested by brute force; spheres, polygons, open cones
(:mod:`.cone`) and triangles through the wide BVH when the scene has one (``ps.use_bvh``), else by brute force.
The object the ray leaves is excluded exactly (:mod:`.offset`): a flat primitive is skipped; a sphere or a cone
left outward is skipped, one left inward offers only its leaving crossing (:func:`sphere_hit`,
:func:`~.cone.cone_hit`). In the leaf loops a cone is tested after the sphere branch, before the flat one: a
scene without cones pays one predicted compare per non-sphere primitive.

BVH traversal (all three queries): a fixed-size traversal stack and the slab buffer live on the machine stack
(:mod:`.stackmem`; private memory, so LLVM vectorises the 8-wide slab test of a node); a node's slab test
yields a bit mask of the children entered (:func:`node_mask`), walked lowest bit first (``cttz``) instead of
8 unpredictable branches; leaf children are intersected at once. :func:`closest_hit` is *ordered*: interior
children are pushed sorted by entry distance (nearest on top) with that distance, and a popped node whose
entry is ≥ the best hit so far is skipped (early out with a shrinking ``t_max``). A BVH of triangles only
(``ps.lane_leaves``) has walks of its own (:func:`mesh_closest_hit`, :func:`mesh_any_hit`) whose leaves of up to
:data:`~.bvh.LANES` triangles are intersected in one branch-free, vectorised test (:func:`leaf_triangles_hit`,
the arithmetic of :func:`tri_hit` per lane, from leaf-order vertex columns ``ps.tri_lanes``). The hot loop of
:func:`closest_hit` and :func:`node_mask` index with unsigned integers (:data:`U`): a signed index costs a
wrap-around select per load (measured ~1.1× on 1 000-sphere closest hit).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from reference_tracer.bvh import LANES, WIDTH
from reference_tracer.cone import C_B, C_E, C_E1, C_E2, C_HH, C_K, C_RM, ConeFrame, cone_crossings, cone_hit
from reference_tracer.geometry import (
    RaySpace,
    nearest_root,
    ray_plane_t,
    ray_polygon_t_rs,
    ray_space,
    sphere_roots,
    sphere_roots_textbook,
    woop_t,
)
from reference_tracer.pack import CONE, M_KT, PLANE, SPHERE, PackedScene
from reference_tracer.precision import DEVICE_OPTIONS, INLINE_OPTIONS, gamma, largest, lit
from reference_tracer.stackmem import dist_stack, lane_buffer, lowest_bit, node_stack, slab_buffer
from reference_tracer.vecmath import Vec

#: Unsigned index cast: numba emits a negative-index wrap-around select for every signed array index; with
#: ``uint64`` indices it does not (the traversal's stack, node, slot and primitive indices are never negative).
U = np.uint64


@njit(**INLINE_OPTIONS)
def sphere_hit(sph: np.ndarray, idx: int, o: Vec, d: Vec, tmin: float, tmax: float, textbook: bool,
               is_self: bool, self_inward: bool) -> float:
    """Nearest ``t ∈ (tmin, tmax)`` on sphere row ``idx`` of ``sph`` (+inf on a miss). The sphere the ray leaves
    (``is_self``) offers only its far root when left inward and nothing when left outward."""
    c = (sph[idx, 0], sph[idx, 1], sph[idx, 2])
    if textbook:
        hit, t0, t1 = sphere_roots_textbook(o, d, c, sph[idx, 3])
    else:
        hit, t0, t1 = sphere_roots(o, d, c, sph[idx, 3])
    if is_self:
        if self_inward and hit and tmin < t1 < tmax:
            return t1
        return lit(np.inf, tmax)
    return nearest_root(hit, t0, t1, tmin, tmax)


@njit(**DEVICE_OPTIONS)
def sphere_crossings(sph: np.ndarray, idx: int, o: Vec, d: Vec, tmin: float, tmax: float, textbook: bool,
                     is_self: bool, self_inward: bool) -> int:
    """How many roots of sphere row ``idx`` lie in ``(tmin, tmax)`` (same self rule as :func:`sphere_hit`)."""
    c = (sph[idx, 0], sph[idx, 1], sph[idx, 2])
    if textbook:
        hit, t0, t1 = sphere_roots_textbook(o, d, c, sph[idx, 3])
    else:
        hit, t0, t1 = sphere_roots(o, d, c, sph[idx, 3])
    if not hit:
        return 0
    if is_self:
        return 1 if (self_inward and tmin < t1 < tmax) else 0
    return (1 if tmin < t0 < tmax else 0) + (1 if tmin < t1 < tmax else 0)


@njit(**INLINE_OPTIONS)
def cone_at(cones: np.ndarray, idx: int) -> ConeFrame:
    """The :data:`~.cone.ConeFrame` of packed cone row ``idx`` (:func:`~.cone.frame_of_row` without taking a row
    view)."""
    i = U(idx)
    return ((cones[i, U(C_B)], cones[i, U(C_B + 1)], cones[i, U(C_B + 2)]),
            (cones[i, U(C_E1)], cones[i, U(C_E1 + 1)], cones[i, U(C_E1 + 2)]),
            (cones[i, U(C_E2)], cones[i, U(C_E2 + 1)], cones[i, U(C_E2 + 2)]),
            (cones[i, U(C_E)], cones[i, U(C_E + 1)], cones[i, U(C_E + 2)]),
            cones[i, U(C_HH)], cones[i, U(C_RM)], cones[i, U(C_K)])


@njit(**DEVICE_OPTIONS)
def permuted_origin(o: Vec, rs: RaySpace) -> Vec:
    """``(o_kx, o_ky, o_kz)``: the ray origin in the axis order of its :func:`~.geometry.ray_space` (once per ray:
    :func:`tri_hit` then reads the vertices with these axes as plain array columns)."""
    return (o[rs[0]], o[rs[1]], o[rs[2]])


@njit(**DEVICE_OPTIONS)
def tri_hit(verts: np.ndarray, index: np.ndarray, k: int, op: Vec, rs: RaySpace, tmin: float, tmax: float) -> float:
    """Nearest ``t ∈ (tmin, tmax)`` on triangle row ``k`` of the mesh arrays (vertices ``verts[index[k]]``),
    +inf on a miss: the arithmetic of :func:`~.geometry.ray_triangle_t_rs` operation for operation (so the same
    bits: watertight, edges and vertices count as inside), with the ray-space axes ``kx, ky, kz`` applied as
    array columns of ``verts`` and ``op`` = :func:`permuted_origin` instead of indexing coordinate tuples by a
    run-time axis (numba lowers that to a switch per access: 12 per triangle)."""
    kx, ky, kz, sx, sy, sz = rs
    uk = U(k)
    ia = U(index[uk, U(0)])
    ib = U(index[uk, U(1)])
    ic = U(index[uk, U(2)])
    akz = verts[ia, kz] - op[2]
    bkz = verts[ib, kz] - op[2]
    ckz = verts[ic, kz] - op[2]
    ax = (verts[ia, kx] - op[0]) - sx * akz
    ay = (verts[ia, ky] - op[1]) - sy * akz
    bx = (verts[ib, kx] - op[0]) - sx * bkz
    by = (verts[ib, ky] - op[1]) - sy * bkz
    cx = (verts[ic, kx] - op[0]) - sx * ckz
    cy = (verts[ic, ky] - op[1]) - sy * ckz
    return woop_t(ax, ay, bx, by, cx, cy, akz, bkz, ckz, sz, tmin, tmax)


@njit(**INLINE_OPTIONS)
def leaf_triangles_hit(lanes: np.ndarray, k0: int, n: int, op: Vec, rs: RaySpace, tmin: float, tmax: float,
                       self_tri: int, tl: np.ndarray) -> tuple[float, int]:
    """Nearest ``(t, j)`` with ``t ∈ (tmin, tmax)`` over triangles ``k0 … k0 + n − 1`` (``n ≤ LANES``; ``j`` the
    offset of the nearest, −1 and ``tmax`` on a miss), triangle ``self_tri`` excluded: the arithmetic of
    :func:`tri_hit` on LANES triangles at once, branch-free per lane (so LLVM vectorises it), from the
    vertex columns of :func:`~.pack.triangle_lanes`; lanes ≥ ``n`` are computed and discarded."""
    kx, ky, kz, sx, sy, sz = rs
    inf = lit(np.inf, sz)
    zero = np.float64(0.0)
    fzero = lit(0.0, sz)
    k = U(k0)
    rax, ray, raz = U(kx), U(ky), U(kz)
    for c in range(LANES):
        col = k + U(c)
        akz = lanes[raz, col] - op[2]
        bkz = lanes[U(3) + raz, col] - op[2]
        ckz = lanes[U(6) + raz, col] - op[2]
        ax = (lanes[rax, col] - op[0]) - sx * akz
        ay = (lanes[ray, col] - op[1]) - sy * akz
        bx = (lanes[U(3) + rax, col] - op[0]) - sx * bkz
        by = (lanes[U(3) + ray, col] - op[1]) - sy * bkz
        cx = (lanes[U(6) + rax, col] - op[0]) - sx * ckz
        cy = (lanes[U(6) + ray, col] - op[1]) - sy * ckz
        u64 = np.float64(cx) * np.float64(by) - np.float64(cy) * np.float64(bx)
        v64 = np.float64(ax) * np.float64(cy) - np.float64(ay) * np.float64(cx)
        w64 = np.float64(bx) * np.float64(ay) - np.float64(by) * np.float64(ax)
        # not of mixed signs (a NaN edge fails here, and is a miss in tri_hit too: its t is NaN)
        one_sign = ((u64 >= zero) & (v64 >= zero) & (w64 >= zero)) | ((u64 <= zero) & (v64 <= zero) & (w64 <= zero))
        u = lit(u64, sz)
        v = lit(v64, sz)
        w = lit(w64, sz)
        det = u + v + w
        t = (u * (sz * akz) + v * (sz * bkz) + w * (sz * ckz)) / det
        ok = one_sign & (det != fzero) & (tmin < t) & (t < tmax) & (c < n) & (k0 + c != self_tri)
        tl[c] = t if ok else inf
    best = tmax
    j = -1
    for c in range(LANES):
        if tl[c] < best:
            best = tl[c]
            j = c
    return best, j


@njit(**DEVICE_OPTIONS)
def prim_material(obj_mat: np.ndarray, tri_mat: np.ndarray, tri_base: int, prim: int) -> int:
    """The material row of primitive ``prim`` (an object's, or a mesh triangle's own)."""
    if prim >= tri_base:
        return tri_mat[prim - tri_base]
    return obj_mat[prim]


@njit(**DEVICE_OPTIONS)
def flat_hit(kind: int, idx: int, planes: np.ndarray, poly_start: np.ndarray, poly_verts: np.ndarray,
             poly_normal: np.ndarray, o: Vec, d: Vec, rs: RaySpace, tmin: float, tmax: float) -> float:
    """Nearest ``t ∈ (tmin, tmax)`` on plane or polygon row ``idx`` (+inf on a miss)."""
    if kind == PLANE:
        q = (planes[idx, 0], planes[idx, 1], planes[idx, 2])
        n = (planes[idx, 3], planes[idx, 4], planes[idx, 5])
        return ray_plane_t(o, d, q, n, tmin, tmax)
    n = (poly_normal[idx, 0], poly_normal[idx, 1], poly_normal[idx, 2])
    return ray_polygon_t_rs(o, d, rs, poly_verts, poly_start[idx], poly_start[idx + 1], n, tmin, tmax)


@njit(**DEVICE_OPTIONS)
def hit_object(ps: PackedScene, obj: int, o: Vec, d: Vec, rs: RaySpace, tmin: float, tmax: float,
               self_obj: int, self_inward: bool, textbook: bool) -> float:
    """``t ∈ (tmin, tmax)`` of the nearest hit of object ``obj`` or +inf.

    The object the ray leaves is excluded exactly: a plane or polygon is skipped (a ray cannot re-hit the flat
    surface it leaves), a sphere left outward is skipped, a sphere left inward only offers its far root, a cone
    likewise only its leaving crossing (:func:`~.cone.cone_hit`).
    (The traversal loops inline the same logic with only the arrays each primitive needs: passing the whole
    packed scene per primitive costs more than the intersection.)"""
    if obj == self_obj and obj >= ps.tri_base:
        return lit(np.inf, tmax)
    if obj >= ps.tri_base:
        return tri_hit(ps.tri_verts, ps.tri_index, obj - ps.tri_base, permuted_origin(o, rs), rs, tmin, tmax)
    kind = ps.obj_type[obj]
    idx = ps.obj_index[obj]
    if kind == SPHERE:
        return sphere_hit(ps.spheres, U(idx), o, d, tmin, tmax, textbook, obj == self_obj, self_inward)
    if kind == CONE:
        return cone_hit(o, d, cone_at(ps.cones, idx), tmin, tmax, obj == self_obj, self_inward)
    if obj == self_obj:
        return lit(np.inf, tmax)
    return flat_hit(kind, idx, ps.planes, ps.poly_start, ps.poly_verts, ps.poly_normal, o, d, rs, tmin, tmax)


@njit(**DEVICE_OPTIONS)
def crossings(ps: PackedScene, obj: int, o: Vec, d: Vec, rs: RaySpace, tmin: float, tmax: float,
              self_obj: int, self_inward: bool, textbook: bool) -> int:
    """How many times the segment ``(tmin, tmax)`` crosses primitive ``obj`` (0, 1 or 2), with the same exact
    exclusion of the primitive the ray leaves as :func:`hit_object`."""
    if obj >= ps.tri_base:
        if obj == self_obj:
            return 0
        t = tri_hit(ps.tri_verts, ps.tri_index, obj - ps.tri_base, permuted_origin(o, rs), rs, tmin, tmax)
        return 1 if t < lit(np.inf, t) else 0
    kind = ps.obj_type[obj]
    idx = ps.obj_index[obj]
    if kind == SPHERE:
        return sphere_crossings(ps.spheres, idx, o, d, tmin, tmax, textbook, obj == self_obj, self_inward)
    if kind == CONE:
        return cone_crossings(o, d, cone_at(ps.cones, idx), tmin, tmax, obj == self_obj, self_inward)
    if obj == self_obj:
        return 0
    t = flat_hit(kind, idx, ps.planes, ps.poly_start, ps.poly_verts, ps.poly_normal, o, d, rs, tmin, tmax)
    return 1 if t < lit(np.inf, t) else 0


@njit(**INLINE_OPTIONS)
def scene_ray_space(ps: PackedScene, d: Vec) -> RaySpace:
    """:func:`~.geometry.ray_space` of ``d`` when the scene has polygons or triangles (else a dummy: skips 3
    divisions)."""
    if ps.poly_start.shape[0] > 1 or ps.tri_index.shape[0] > 0:
        return ray_space(d)
    zero = lit(0.0, d[0])
    return 0, 1, 2, zero, zero, zero


@njit(**DEVICE_OPTIONS)
def inverse_direction(d: Vec) -> Vec:
    """``1/d`` per component, with ``±largest`` for a zero component (keeps the slab test free of 0·∞)."""
    big = largest(d[0])
    zero = lit(0.0, d[0])
    one = lit(1.0, d[0])
    ix = one / d[0] if d[0] != zero else big
    iy = one / d[1] if d[1] != zero else big
    iz = one / d[2] if d[2] != zero else big
    return (ix, iy, iz)


@njit(**DEVICE_OPTIONS)
def far_scale(x: float) -> float:
    """``1 + 2γ(3)``: the conservative factor on slab far distances (Ize 2013, pbrt-v4 §6.8.2)."""
    return lit(1.0, x) + lit(2.0, x) * gamma(3, x)


@njit(**INLINE_OPTIONS)
def node_mask(nb: np.ndarray, count: np.ndarray, node: int, o: Vec, inv: Vec, tmin: float, tmax: float,
              fscale: float, tb: np.ndarray) -> int:
    """Slab tests of all WIDTH child boxes of wide node ``node``: returns the bit mask of the children the ray
    enters within ``[tmin, tmax]`` (bit ``c`` = slot ``c``; empty slots, count −1, never set) and writes each
    child's entry distance to ``tb[c]`` (a :func:`~.stackmem.slab_buffer`). Branch-free and vectorised.

    Per axis ``t_a = (lo − o)·inv``, ``t_b = (hi − o)·inv``; entry ``max(tmin, min(t_a, t_b))``, exit
    ``min(tmax, max(t_a, t_b)·fscale)`` with the conservative ``fscale = 1 + 2γ(3)`` (:func:`far_scale`);
    entered iff entry ≤ exit (false for NaN)."""
    mask = 0
    nd = U(node)
    for c in range(WIDTH):
        a = (nb[nd, U(0), c] - o[0]) * inv[0]
        b = (nb[nd, U(3), c] - o[0]) * inv[0]
        t0 = max(tmin, min(a, b))
        t1 = min(tmax, max(a, b) * fscale)
        a = (nb[nd, U(1), c] - o[1]) * inv[1]
        b = (nb[nd, U(4), c] - o[1]) * inv[1]
        t0 = max(t0, min(a, b))
        t1 = min(t1, max(a, b) * fscale)
        a = (nb[nd, U(2), c] - o[2]) * inv[2]
        b = (nb[nd, U(5), c] - o[2]) * inv[2]
        t0 = max(t0, min(a, b))
        t1 = min(t1, max(a, b) * fscale)
        tb[c] = t0
        mask |= np.int64((t0 <= t1) & (count[nd, c] >= 0)) << c
    return mask


@njit(**INLINE_OPTIONS)
def push_by_entry(stack: np.ndarray, stack_t: np.ndarray, base: int, sp: int, node: int, t: float) -> int:
    """Push ``node`` with entry distance ``t`` onto the traversal stack, inserted into ``stack[base:sp]`` (the
    children pushed by the node being visited) so that they stay sorted by decreasing entry distance — the
    nearest on top, popped first. Returns the new stack size ``sp + 1``."""
    j = sp
    while j > base and stack_t[j - U(1)] < t:
        stack[j] = stack[j - U(1)]
        stack_t[j] = stack_t[j - U(1)]
        j -= U(1)
    stack[j] = node
    stack_t[j] = t
    return sp + U(1)


@njit(**DEVICE_OPTIONS)
def mesh_closest_hit(nb: np.ndarray, child: np.ndarray, count: np.ndarray, lanes: np.ndarray, o: Vec, d: Vec,
                     op: Vec, rs: RaySpace, tmin: float, best: float, self_tri: int) -> tuple[float, int]:
    """The nearest triangle hit ``(t, k)`` with ``tmin < t < best`` (``(best, −1)`` if none): :func:`closest_hit`'s
    BVH walk when the BVH holds triangles only (``ps.lane_leaves``: slot ``k`` of the leaf order is triangle
    ``k``), ``best`` the unbounded objects' best hit; the same ordered walk, each leaf intersected
    :data:`~.bvh.LANES` triangles at a time (:func:`leaf_triangles_hit`). No object id passes in: a literal −1
    would compile the walk a second time.

    A walk of its own, not a branch in :func:`closest_hit`'s leaf loop: that branch, never taken, cost scenes of
    spheres 0.86–0.95× (gate rows closest-hit[10], any-hit-shadow, same run). A plain call, not inlined into each
    kernel: the same speed (0.97–1.01×), ~1 s less compile per precision. Measured and rejected: entry/exit
    planes picked once per ray by the direction's signs (pbrt-v4's ``dirIsNeg``) instead of ``min``/``max`` in
    :func:`node_mask` — the run-time row index keeps LLVM from vectorising the slab loop, 0.61–0.80× on every
    BVH row; for :func:`mesh_any_hit`, pushing children unsorted: 0.91× on the shadow rays."""
    best_tri = -1
    inv = inverse_direction(d)
    fs = far_scale(tmin)
    tb = slab_buffer(best)
    tl = lane_buffer(best)
    stack = node_stack(best)
    stack_t = dist_stack(best)
    stack[0] = 0
    stack_t[0] = tmin
    sp = U(1)
    while sp > U(0):
        sp -= U(1)
        if stack_t[sp] >= best:
            continue
        node = U(stack[sp])
        mask = node_mask(nb, count, node, o, inv, tmin, best, fs, tb)
        base = sp
        while mask != 0:
            c = U(lowest_bit(mask))
            mask &= mask - 1
            n = count[node, c]
            first = child[node, c]
            tc = tb[c]
            if n == 0:
                sp = push_by_entry(stack, stack_t, base, sp, first, tc)
                continue
            if tc >= best:
                continue
            for k0 in range(first, first + n, LANES):
                t, j = leaf_triangles_hit(lanes, k0, min(LANES, first + n - k0), op, rs, tmin, best, self_tri, tl)
                if j >= 0:
                    best = t
                    best_tri = k0 + j
    return best, best_tri


@njit(**DEVICE_OPTIONS)
def mesh_any_hit(nb: np.ndarray, child: np.ndarray, count: np.ndarray, lanes: np.ndarray, o: Vec, d: Vec, op: Vec,
                 rs: RaySpace, tmin: float, tmax: float, self_tri: int) -> bool:
    """:func:`any_hit`'s BVH walk when the BVH holds triangles only (see :func:`mesh_closest_hit`)."""
    inv = inverse_direction(d)
    fs = far_scale(tmin)
    tb = slab_buffer(tmax)
    tl = lane_buffer(tmax)
    stack = node_stack(tmax)
    stack_t = dist_stack(tmax)
    stack[0] = 0
    sp = U(1)
    while sp > U(0):
        sp -= U(1)
        node = U(stack[sp])
        mask = node_mask(nb, count, node, o, inv, tmin, tmax, fs, tb)
        base = sp
        while mask != 0:
            c = U(lowest_bit(mask))
            mask &= mask - 1
            n = count[node, c]
            first = child[node, c]
            if n == 0:
                sp = push_by_entry(stack, stack_t, base, sp, first, tb[c])
                continue
            for k0 in range(first, first + n, LANES):
                if leaf_triangles_hit(lanes, k0, min(LANES, first + n - k0), op, rs, tmin, tmax, self_tri, tl)[1] >= 0:
                    return True
    return False


@njit(**INLINE_OPTIONS)
def closest_hit(ps: PackedScene, o: Vec, d: Vec, tmin: float, tmax: float, self_obj: int, self_inward: bool,
                textbook: bool) -> tuple[float, int]:
    """The nearest hit ``(t, obj)`` with ``tmin < t < tmax``; ``(tmax, −1)`` when nothing is hit.

    Ordered wide-BVH traversal (module docstring): pop a node (skipped if its entry ≥ ``best``), slab-test its
    WIDTH children at once (:func:`node_mask`), intersect the primitives of entered leaf children at once
    (shrinking ``best``), push entered interior children sorted by entry distance, nearest on top."""
    rs = scene_ray_space(ps, d)
    # the permuted origin only where triangles read it: a switch per coordinate otherwise paid by every ray of a
    # scene without meshes (the gate's closest-hit[1]@1, head/base time: 1.153 regressed with it for every ray,
    # 1.083 without; the rest is the triangle branch per primitive)
    op = permuted_origin(o, rs) if ps.tri_index.shape[0] > 0 else o
    otype = ps.obj_type
    oidx = ps.obj_index
    sph = ps.spheres
    cones = ps.cones
    planes = ps.planes
    pstart = ps.poly_start
    pverts = ps.poly_verts
    pnorm = ps.poly_normal
    tverts = ps.tri_verts
    tindex = ps.tri_index
    tbase = ps.tri_base
    inf = lit(np.inf, tmax)
    best = tmax
    best_obj = -1
    for k in range(ps.unbounded.shape[0]):
        obj = ps.unbounded[k]
        if obj != self_obj:
            t = flat_hit(otype[obj], oidx[obj], planes, pstart, pverts, pnorm, o, d, rs, tmin, best)
            if t < best:
                best = t
                best_obj = obj
    if not ps.use_bvh:
        prims = ps.bounded
        for k in range(prims.shape[0]):
            obj = prims[k]
            if obj >= tbase:
                t = tri_hit(tverts, tindex, obj - tbase, op, rs, tmin, best) if obj != self_obj else inf
            elif otype[obj] == SPHERE:
                t = sphere_hit(sph, U(oidx[obj]), o, d, tmin, best, textbook, obj == self_obj, self_inward)
            elif otype[obj] == CONE:
                t = cone_hit(o, d, cone_at(cones, oidx[obj]), tmin, best, obj == self_obj, self_inward)
            elif obj != self_obj:
                t = flat_hit(otype[obj], oidx[obj], planes, pstart, pverts, pnorm, o, d, rs, tmin, best)
            else:
                t = inf
            if t < best:
                best = t
                best_obj = obj
        return best, best_obj
    if ps.lane_leaves:
        t, k = mesh_closest_hit(ps.node_bounds, ps.node_child, ps.node_count, ps.tri_lanes, o, d, op, rs, tmin,
                                best, self_obj - tbase)
        return (t, tbase + k) if k >= 0 else (best, best_obj)
    prims = ps.bvh_prims
    inv = inverse_direction(d)
    fs = far_scale(tmin)
    nb = ps.node_bounds
    child = ps.node_child
    count = ps.node_count
    tb = slab_buffer(tmax)
    stack = node_stack(tmax)
    stack_t = dist_stack(tmax)
    stack[0] = 0
    stack_t[0] = tmin
    # Unsigned indices throughout (see the module doc): no wrap-around selects on the hot loads.
    sp = U(1)
    while sp > U(0):
        sp -= U(1)
        if stack_t[sp] >= best:
            continue
        node = U(stack[sp])
        mask = node_mask(nb, count, node, o, inv, tmin, best, fs, tb)
        base = sp
        while mask != 0:
            c = U(lowest_bit(mask))
            mask &= mask - 1
            n = count[node, c]
            first = child[node, c]
            tc = tb[c]
            if n == 0:
                sp = push_by_entry(stack, stack_t, base, sp, first, tc)
                continue
            if tc >= best:  # best shrank on an earlier leaf of this node
                continue
            for k in range(U(first), U(first) + U(n)):
                obj = prims[k]
                uo = U(obj)
                if obj >= tbase:
                    t = tri_hit(tverts, tindex, obj - tbase, op, rs, tmin, best) if obj != self_obj else inf
                elif otype[uo] == SPHERE:
                    t = sphere_hit(sph, U(oidx[uo]), o, d, tmin, best, textbook, obj == self_obj, self_inward)
                elif otype[uo] == CONE:
                    t = cone_hit(o, d, cone_at(cones, oidx[uo]), tmin, best, obj == self_obj,
                                 self_inward)
                elif obj != self_obj:
                    t = flat_hit(otype[uo], oidx[uo], planes, pstart, pverts, pnorm, o, d, rs, tmin, best)
                else:
                    t = inf
                if t < best:
                    best = t
                    best_obj = obj
    return best, best_obj


@njit(**INLINE_OPTIONS)
def any_hit(ps: PackedScene, o: Vec, d: Vec, tmin: float, tmax: float, self_obj: int, self_inward: bool,
            textbook: bool) -> bool:
    """Is anything hit with ``tmin < t < tmax``? (Opaque shadow test; stops at the first hit.) The BVH is walked
    nearest child first, like :func:`closest_hit` but without pruning: on shadow rays from a mesh (about half of
    them blocked, often close to the origin) the unordered walk was 0.6× closest hit's speed on the same rays."""
    rs = scene_ray_space(ps, d)
    # the permuted origin only where triangles read it: a switch per coordinate otherwise paid by every ray of a
    # scene without meshes (the gate's closest-hit[1]@1, head/base time: 1.153 regressed with it for every ray,
    # 1.083 without; the rest is the triangle branch per primitive)
    op = permuted_origin(o, rs) if ps.tri_index.shape[0] > 0 else o
    otype = ps.obj_type
    oidx = ps.obj_index
    sph = ps.spheres
    cones = ps.cones
    planes = ps.planes
    pstart = ps.poly_start
    pverts = ps.poly_verts
    pnorm = ps.poly_normal
    tverts = ps.tri_verts
    tindex = ps.tri_index
    tbase = ps.tri_base
    inf = lit(np.inf, tmax)
    for k in range(ps.unbounded.shape[0]):
        obj = ps.unbounded[k]
        if obj != self_obj:
            if flat_hit(otype[obj], oidx[obj], planes, pstart, pverts, pnorm, o, d, rs, tmin, tmax) < inf:
                return True
    if not ps.use_bvh:
        prims = ps.bounded
        for k in range(prims.shape[0]):
            obj = prims[k]
            if obj >= tbase:
                t = tri_hit(tverts, tindex, obj - tbase, op, rs, tmin, tmax) if obj != self_obj else inf
            elif otype[obj] == SPHERE:
                t = sphere_hit(sph, U(oidx[obj]), o, d, tmin, tmax, textbook, obj == self_obj, self_inward)
            elif otype[obj] == CONE:
                t = cone_hit(o, d, cone_at(cones, oidx[obj]), tmin, tmax, obj == self_obj, self_inward)
            elif obj != self_obj:
                t = flat_hit(otype[obj], oidx[obj], planes, pstart, pverts, pnorm, o, d, rs, tmin, tmax)
            else:
                t = inf
            if t < inf:
                return True
        return False
    if ps.lane_leaves:
        return mesh_any_hit(ps.node_bounds, ps.node_child, ps.node_count, ps.tri_lanes, o, d, op, rs, tmin, tmax,
                            self_obj - tbase)
    prims = ps.bvh_prims
    inv = inverse_direction(d)
    fs = far_scale(tmin)
    nb = ps.node_bounds
    child = ps.node_child
    count = ps.node_count
    tb = slab_buffer(tmax)
    stack = node_stack(tmax)
    stack_t = dist_stack(tmax)
    stack[0] = 0
    sp = U(1)
    while sp > U(0):
        sp -= U(1)
        node = U(stack[sp])
        mask = node_mask(nb, count, node, o, inv, tmin, tmax, fs, tb)
        base = sp
        while mask != 0:
            c = U(lowest_bit(mask))
            mask &= mask - 1
            n = count[node, c]
            first = child[node, c]
            if n == 0:
                # nearest child on top, as in closest_hit: a blocker near the origin (a shadow ray's own
                # surface's other side, a neighbour) is found before the far end of the segment is walked
                sp = push_by_entry(stack, stack_t, base, sp, first, tb[c])
                continue
            for k in range(U(first), U(first) + U(n)):
                obj = prims[k]
                uo = U(obj)
                if obj >= tbase:
                    t = tri_hit(tverts, tindex, obj - tbase, op, rs, tmin, tmax) if obj != self_obj else inf
                elif otype[uo] == SPHERE:
                    t = sphere_hit(sph, U(oidx[uo]), o, d, tmin, tmax, textbook, obj == self_obj, self_inward)
                elif otype[uo] == CONE:
                    t = cone_hit(o, d, cone_at(cones, oidx[uo]), tmin, tmax, obj == self_obj,
                                 self_inward)
                elif obj != self_obj:
                    t = flat_hit(otype[uo], oidx[uo], planes, pstart, pverts, pnorm, o, d, rs, tmin, tmax)
                else:
                    t = inf
                if t < inf:
                    return True
    return False


@njit(**DEVICE_OPTIONS)
def _kt_power(ps: PackedScene, obj: int, n: int) -> float:
    kt = ps.materials[prim_material(ps.obj_mat, ps.tri_mat, ps.tri_base, obj), M_KT]
    s = lit(1.0, kt)
    for _ in range(n):
        s = s * kt
    return s


@njit(**INLINE_OPTIONS)
def transmittance(ps: PackedScene, o: Vec, d: Vec, tmin: float, tmax: float, self_obj: int, self_inward: bool,
                  textbook: bool) -> float:
    """Shadow factor ``S = Π kt`` over every surface crossing of the straight segment ``(tmin, tmax)``
    (the product is order-independent, so no sorting); an opaque crossing (``kt = 0``) returns 0 at once."""
    rs = scene_ray_space(ps, d)
    zero = lit(0.0, tmax)
    s = lit(1.0, tmax)
    for k in range(ps.unbounded.shape[0]):
        obj = ps.unbounded[k]
        n = crossings(ps, obj, o, d, rs, tmin, tmax, self_obj, self_inward, textbook)
        if n > 0:
            s = s * _kt_power(ps, obj, n)
            if s == zero:
                return s
    if not ps.use_bvh:
        for k in range(ps.bounded.shape[0]):
            obj = ps.bounded[k]
            n = crossings(ps, obj, o, d, rs, tmin, tmax, self_obj, self_inward, textbook)
            if n > 0:
                s = s * _kt_power(ps, obj, n)
                if s == zero:
                    return s
        return s
    inv = inverse_direction(d)
    fs = far_scale(tmin)
    nb = ps.node_bounds
    child = ps.node_child
    count = ps.node_count
    tb = slab_buffer(tmax)
    stack = node_stack(tmax)
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        mask = node_mask(nb, count, U(node), o, inv, tmin, tmax, fs, tb)
        while mask != 0:
            c = lowest_bit(mask)
            mask &= mask - 1
            m = count[node, c]
            first = child[node, c]
            if m == 0:
                stack[sp] = first
                sp += 1
                continue
            for k in range(first, first + m):
                obj = ps.bvh_prims[k]
                n = crossings(ps, obj, o, d, rs, tmin, tmax, self_obj, self_inward, textbook)
                if n > 0:
                    s = s * _kt_power(ps, obj, n)
                    if s == zero:
                        return s
    return s
