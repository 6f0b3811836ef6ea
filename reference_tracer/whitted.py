"""The Whitted integrator of the lecture model, one numba kernel over image rows (run on several threads).

Numba has no practical recursion, and the model is linear in the child radiances, so the ray tree is walked
depth-first with an explicit per-pixel stack of ``(origin, direction, weight, tmin, depth, self_obj,
self_inward)``: a ray of weight ``w`` adds ``w·(local terms)`` to the pixel and pushes its children with
weights ``w·kr`` (mirror) and ``w·kt`` (refraction). Under total internal reflection at a surface with
``kt > 0`` (TEAM.md, POV-Ray 3.7's trace.cpp) the surface reflects everything: ONE mirror ray of weight ``w``
(i.e. ``I = local + 1·I_r``) replaces both the ``kr`` and the ``kt`` child.

    I = I_a ka O_d + Σ_i S_i f_att,i I_p,i [kd O_d (N·L_i) + ks (N·H_i)^n] + kr I_r + kt I_t

With ``[scene] ray_attenuation = [c1, c2, c3]`` (``ps.ray_attenuated``) the radiance a reflected or refracted
ray returns (its whole subtree) is weighted by ``w(d) = min(1, 1/(c1 + c2 d + c3 d²))``, d = its segment length
to its hit (``t``: the directions are unit), ``w(∞)`` on a miss (:func:`~.pack.ray_attenuation_row`); primary
and shadow rays are not. It is one branch per popped ray, on a scene constant: no other kernel, and off it
costs a predicted compare next to a closest-hit query.
Only what the scene needs is traced: a reflection ray only where ``kr > 0``, a refraction ray only where
``kt > 0``, children only while ``depth < max_depth`` (the primary ray is generation 1), a shadow ray only for
a light with ``N·L > 0`` on a surface with ``kd > 0`` or ``ks > 0``; shadow rays are an any-hit query unless
some object in the scene has ``kt > 0``, when they walk the segment's transmittance ``S = Π kt``.
Rays that miss everything return the background colour.

Ray counters (per image row, summed by the caller): ``RAY_PRIMARY``, ``RAY_SHADOW`` (one per light test, also
when it walks several transparent crossings), ``RAY_REFLECTED`` (including the
total-internal-reflection mirror rays, as POV-Ray counts them), ``RAY_REFRACTED``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from reference_tracer.camera import primary_direction
from reference_tracer.cone import cone_normal, reproject_cone
from reference_tracer.offset import (
    offset_ray_origin,
    point_error,
    reproject_plane,
    reproject_sphere,
    shadow_tmax,
)
from reference_tracer.pack import (
    CONE,
    M_IOR,
    M_KA,
    M_KD,
    M_KR,
    M_KS,
    M_KT,
    M_N,
    PLANE,
    SPHERE,
    PackedScene,
)
from reference_tracer.precision import DEVICE_OPTIONS, INLINE_OPTIONS, KERNEL_OPTIONS, lit
from reference_tracer.scene_query import any_hit, closest_hit, cone_at, prim_material, transmittance
from reference_tracer.shading import f_att, facing_normal, reflect, refract, specular_term
from reference_tracer.smooth import smooth_normal
from reference_tracer.vecmath import Vec, dot, length, madd, neg, normalize, scale, sub

RAY_PRIMARY, RAY_SHADOW, RAY_REFLECTED, RAY_REFRACTED = 0, 1, 2, 3
N_RAY_KINDS = 4


@njit(**INLINE_OPTIONS)
def surface_point(ps: PackedScene, obj: int, o: Vec, d: Vec, t: float, reproject: bool) -> tuple[Vec, Vec, float]:
    """Hit point, unit geometric normal and the point's error bound (:func:`~.offset.point_error`) on primitive
    ``obj`` (a primitive id: an object, or a mesh triangle with its mesh's scale).

    With ``reproject`` the point ``o + t d`` is projected back onto the surface (scale-aware mode), which makes
    its error independent of ``t``."""
    p = madd(o, d, t)
    if obj >= ps.tri_base:  # a mesh triangle: the plane through its vertex a with its unit normal
        k = obj - ps.tri_base
        a = ps.tri_index[k, 0]
        q = (ps.tri_verts[a, 0], ps.tri_verts[a, 1], ps.tri_verts[a, 2])
        n = (ps.tri_normal[k, 0], ps.tri_normal[k, 1], ps.tri_normal[k, 2])
        if reproject:
            p = reproject_plane(p, q, n)
        return p, n, point_error(p, ps.obj_scale[ps.tri_obj[k]])
    kind = ps.obj_type[obj]
    idx = ps.obj_index[obj]
    if kind == SPHERE:
        c = (ps.spheres[idx, 0], ps.spheres[idx, 1], ps.spheres[idx, 2])
        r = ps.spheres[idx, 3]
        if reproject:
            p = reproject_sphere(p, c, r)
        n = normalize(sub(p, c))
    elif kind == PLANE:
        q = (ps.planes[idx, 0], ps.planes[idx, 1], ps.planes[idx, 2])
        n = (ps.planes[idx, 3], ps.planes[idx, 4], ps.planes[idx, 5])
        if reproject:
            p = reproject_plane(p, q, n)
    elif kind == CONE:  # open cone (cone.py): re-projected radially at its axial coordinate, normal off the axis
        fr = cone_at(ps.cones, idx)
        if reproject:
            p = reproject_cone(p, fr)
        n = cone_normal(p, fr)
    else:
        s = ps.poly_start[idx]
        q = (ps.poly_verts[s, 0], ps.poly_verts[s, 1], ps.poly_verts[s, 2])
        n = (ps.poly_normal[idx, 0], ps.poly_normal[idx, 1], ps.poly_normal[idx, 2])
        if reproject:
            p = reproject_plane(p, q, n)
    return p, n, point_error(p, ps.obj_scale[obj])


@njit(**INLINE_OPTIONS)
def direct_light(ps: PackedScene, obj: int, m: int, p: Vec, err: float, n_geo: Vec, n: Vec, v: Vec, fixed: bool,
                 eps: float, textbook: bool, counts: np.ndarray) -> Vec:
    """``Σ_i S_i f_att,i I_p,i [kd O_d (N·L_i) + ks (N·H_i)^n]`` at ``p`` on primitive ``obj`` of material row
    ``m`` (shading normal ``n``, ``v = −d``)."""
    mat = ps.materials
    kd = mat[m, M_KD]
    ks = mat[m, M_KS]
    zero = lit(0.0, err)
    r = zero
    g = zero
    b = zero
    if kd == zero and ks == zero:
        return (r, g, b)
    for li in range(ps.lights.shape[0]):
        lp = (ps.lights[li, 0], ps.lights[li, 1], ps.lights[li, 2])
        ipr = ps.lights[li, 3]
        ipg = ps.lights[li, 4]
        ipb = ps.lights[li, 5]
        if ipr == zero and ipg == zero and ipb == zero:
            continue
        to_light = sub(lp, p)
        dist = length(to_light)
        l_dir = scale(to_light, lit(1.0, dist) / dist)
        ndl = dot(n, l_dir)
        if ndl <= zero:
            continue
        counts[RAY_SHADOW] += 1
        if fixed:
            so = p
            sd = l_dir
            tmin = eps
            tmax = dist
            self_obj = np.int64(-1)  # not the literal -1: a literal argument compiles callees once more
        else:
            so = offset_ray_origin(p, err, n_geo, l_dir)
            sv = sub(lp, so)
            sdist = length(sv)
            sd = scale(sv, lit(1.0, sdist) / sdist)
            tmin = zero
            tmax = shadow_tmax(sdist)
            self_obj = obj
        inward = dot(sd, n_geo) < zero
        if ps.transparent:
            s = transmittance(ps, so, sd, tmin, tmax, self_obj, inward, textbook)
            if s == zero:
                continue
        else:
            if any_hit(ps, so, sd, tmin, tmax, self_obj, inward, textbook):
                continue
            s = lit(1.0, dist)
        fa = f_att(ps.lights[li, 6], ps.lights[li, 7], ps.lights[li, 8], ps.lights[li, 9], dist)
        spec = zero
        if ks > zero:
            spec = ks * specular_term(n, l_dir, v, mat[m, M_N])
        dif = kd * ndl
        k = s * fa
        r += k * ipr * (dif * mat[m, 0] + spec)
        g += k * ipg * (dif * mat[m, 1] + spec)
        b += k * ipb * (dif * mat[m, 2] + spec)
    return (r, g, b)


@njit(**DEVICE_OPTIONS)
def _push(sf: np.ndarray, si: np.ndarray, sp: int, o: Vec, d: Vec, w: float, tmin: float, depth: int,
          self_obj: int, inward: bool) -> int:
    sf[sp, 0] = o[0]
    sf[sp, 1] = o[1]
    sf[sp, 2] = o[2]
    sf[sp, 3] = d[0]
    sf[sp, 4] = d[1]
    sf[sp, 5] = d[2]
    sf[sp, 6] = w
    sf[sp, 7] = tmin
    si[sp, 0] = depth
    si[sp, 1] = self_obj
    si[sp, 2] = 1 if inward else 0
    return sp + 1


@njit(nogil=True, **KERNEL_OPTIONS)
def render_rows(ps: PackedScene, cam: np.ndarray, width: int, height: int, samples: int, max_depth: int,
                fixed: bool, eps: float, textbook: bool, image: np.ndarray, counts: np.ndarray,
                ray_f: np.ndarray, ray_i: np.ndarray, first: int, step: int) -> None:
    """Render image rows ``first, first + step, …`` into ``image`` (H, W, 3) and ``counts`` (H, N_RAY_KINDS)
    int64. Per-row scratch (no allocation in the kernel): ray stacks ``ray_f`` (H, max_depth + 2, 8) float and
    ``ray_i`` (H, ·, 3) int64 (see :func:`scratch`). ``nogil``: the caller runs one call per thread, ``step``
    = the thread count (:func:`~reference_tracer.api.render`), so rows are interleaved across the threads.

    Each pixel averages its ``samples × samples`` grid of sub-pixel centres ``((i + ½)/n, (j + ½)/n)``, so
    memory is bounded by the image, not by the sample count. For each primary ray ``eye + t d`` the whole
    Whitted tree is walked depth-first on the row's ray stack (``sf`` (max_depth + 2, 8) float, ``si`` (·, 3)
    int: origin, direction, weight, tmin | depth, self_obj, self_inward; module docstring).

    Compile time shapes this function (issue 17's measurements, ``rtbench bench --cold-start``): the ray-tree
    walk is written here, not in a helper inlined at numba-IR level, because numba copies an inlined callee's
    IR block by block together with its whole variable scope (O(blocks × variables)), which for the walk and
    everything inlined into it cost ~15 s per precision; and the threads are Python's, not a ``prange``:
    numba's parfor passes over a body that held all of this cost ~45 s, and even a one-line ``prange`` wrapper
    calling this function cost ~11 s per precision (its gufunc, and LLVM optimising the linked row code once
    more). The scene queries and :func:`direct_light` are inlined by LLVM (``INLINE_OPTIONS``: a call passing
    the packed scene by value costs ~80 ns per ray), each compiled once by numba."""
    zero = lit(0.0, eps)
    one = lit(1.0, eps)
    inf = lit(np.inf, eps)
    half = lit(0.5, eps)
    inv_ns = one / lit(samples, eps)
    inv_n2 = inv_ns * inv_ns
    # typed (not literal) constants: a call with a literal argument compiles its callee once more
    empty = np.int64(0)
    generation_1 = np.int64(1)
    no_object = np.int64(-1)
    not_inward = np.bool_(False)
    mat = ps.materials
    for py in range(first, height, step):
        sf = ray_f[py]
        si = ray_i[py]
        crow = counts[py]
        eye = (cam[0], cam[1], cam[2])
        for px in range(width):
            ar = zero
            ag = zero
            ab = zero
            for j in range(samples):
                fy = lit(py, eps) + (lit(j, eps) + half) * inv_ns
                for i in range(samples):
                    fx = lit(px, eps) + (lit(i, eps) + half) * inv_ns
                    crow[RAY_PRIMARY] += 1
                    sr = zero  # this sample's radiance (summed per sample, then into the pixel)
                    sg = zero
                    sb = zero
                    d = primary_direction(cam, width, height, fx, fy)
                    sp = _push(sf, si, empty, eye, d, one, zero, generation_1, no_object, not_inward)
                    while sp > 0:
                        sp -= 1
                        ro = (sf[sp, 0], sf[sp, 1], sf[sp, 2])
                        rd = (sf[sp, 3], sf[sp, 4], sf[sp, 5])
                        w = sf[sp, 6]
                        tmin = sf[sp, 7]
                        depth = si[sp, 0]
                        t, obj = closest_hit(ps, ro, rd, tmin, inf, si[sp, 1], si[sp, 2] != 0, textbook)
                        if ps.ray_attenuated and depth > 1:
                            w = w * (ps.ray_att[3] if obj < 0 else
                                     f_att(ps.ray_att[0], ps.ray_att[1], ps.ray_att[2], lit(0.0, t), t))
                        if obj < 0:
                            sr += w * ps.background[0]
                            sg += w * ps.background[1]
                            sb += w * ps.background[2]
                            continue
                        p, n_geo, err = surface_point(ps, obj, ro, rd, t, not fixed)
                        m = prim_material(ps.obj_mat, ps.tri_mat, ps.tri_base, obj)
                        n_s = n_geo
                        if ps.smooth and obj >= ps.tri_base and ps.tri_smooth[obj - ps.tri_base]:
                            n_s = smooth_normal(ps.tri_verts, ps.tri_index, ps.tri_vnormal, obj - ps.tri_base,
                                                p, n_geo)
                        n = facing_normal(n_s, rd)
                        v = neg(rd)
                        ka = mat[m, M_KA]
                        lr, lg, lb = direct_light(ps, obj, m, p, err, n_geo, n, v, fixed, eps, textbook, crow)
                        sr += w * (ps.ambient[0] * ka * mat[m, 0] + lr)
                        sg += w * (ps.ambient[1] * ka * mat[m, 1] + lg)
                        sb += w * (ps.ambient[2] * ka * mat[m, 2] + lb)
                        if depth >= max_depth:
                            continue
                        child_tmin = eps if fixed else zero
                        child_self = no_object if fixed else np.int64(obj)  # the object a child ray leaves
                        kt = mat[m, M_KT]
                        kr = mat[m, M_KR]
                        if kt > zero:
                            td, tir = refract(rd, n_geo, n_s, mat[m, M_IOR])
                            to = p if fixed else offset_ray_origin(p, err, n_geo, td)
                            if tir:
                                # POV-Ray 3.7 / TEAM.md: the surface reflects everything; ONE mirror ray of weight 1
                                # replaces both kr·I_r and kt·I_t at this hit (``td`` is then the mirror direction).
                                crow[RAY_REFLECTED] += 1
                                sp = _push(sf, si, sp, to, td, w, child_tmin, depth + 1, child_self,
                                           dot(td, n_geo) < zero)
                                continue
                            crow[RAY_REFRACTED] += 1
                            sp = _push(sf, si, sp, to, td, w * kt, child_tmin, depth + 1, child_self,
                                       dot(td, n_geo) < zero)
                        if kr > zero:
                            rdir = reflect(rd, n)
                            ro2 = p if fixed else offset_ray_origin(p, err, n_geo, rdir)
                            crow[RAY_REFLECTED] += 1
                            sp = _push(sf, si, sp, ro2, rdir, w * kr, child_tmin, depth + 1, child_self,
                                       dot(rdir, n_geo) < zero)
                    ar += sr
                    ag += sg
                    ab += sb
            image[py, px, 0] = ar * inv_n2
            image[py, px, 1] = ag * inv_n2
            image[py, px, 2] = ab * inv_n2


def scratch(height: int, max_depth: int, dtype: type[np.floating]) -> tuple[np.ndarray, ...]:
    """The per-row scratch arrays of :func:`render_rows` (the Whitted ray stacks; a few hundred bytes per row)."""
    n_stack = max_depth + 2
    return np.empty((height, n_stack, 8), dtype), np.empty((height, n_stack, 3), np.int64)
