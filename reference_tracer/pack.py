"""Pack the canonical scene dict (``Scene.to_dict()`` schema) into flat numpy arrays for the kernels.

Everything is converted once, in float64, then cast to the working precision. Missing optional fields take
the scene-format defaults (``ka 0.1, kd 0.7, ks 0, n 10, kr = ks, kt 0, ior 1``; light intensity 1 and
attenuation ``(1, 0, 0)``), so hand-written dicts work too.

Objects are numbered in file order; ``obj_type`` selects the per-type table (``SPHERE``, ``PLANE``,
``POLYGON``) and ``obj_index`` the row in it. Polygons are stored as one vertex array with start offsets
(``poly_start[i]:poly_start[i+1]``) and their unit Newell normal. Planes are unbounded and always tested by
brute force; spheres and polygons go into a BVH when there are more than ``bvh_threshold`` of them (built
binary with SAH, then collapsed to :data:`~reference_tracer.bvh.WIDTH`-wide nodes, see :mod:`.bvh`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from reference_tracer.bvh import WIDTH, build_bvh, collapse_bvh
from reference_tracer.precision import dtype_of

SPHERE, PLANE, POLYGON = 0, 1, 2
#: Material row layout.
M_COLOR, M_KA, M_KD, M_KS, M_N, M_KR, M_KT, M_IOR = 0, 3, 4, 5, 6, 7, 8, 9
MATERIAL_SIZE = 10
#: Light row layout: position (0:3), intensity I_p (3:6), attenuation coefficients c1, c2, c3 (6:9), the
#: attenuation law's code (9, see :data:`ATTENUATION_LAWS` and :func:`~.shading.f_att`).
LIGHT_SIZE = 10
#: ``light.attenuation_law`` (optional, default ``"lecture"``) → code in the light row. Runtime data, not a
#: compiled variant: the same kernel evaluates every law (one branch per light and hit).
#:
#: ==============  ====  =============================================  ======================================
#: law             code  f_att with the row's (c1, c2, c3)               used for
#: ==============  ====  =============================================  ======================================
#: ``lecture``     0     ``min(1, 1/(c1 + c2 d + c3 d²))``              the lecture model (every scene file)
#: ``unclamped``   1     ``1/(c1 + c2 d + c3 d²)``                      emulating an engine without the clamp
#: ``povray-fade`` 2     ``c1 · 2/(1 + (d/c2)^c3)``                     emulating POV-Ray's fade_distance c2,
#:                                                                        fade_power c3, colour scale c1
#: ==============  ====  =============================================  ======================================
ATTENUATION_LAWS = {"lecture": 0, "unclamped": 1, "povray-fade": 2}
#: Brute force up to this many bounded objects (spheres + polygons), a BVH above. Measured (render of n
#: spheres on a plane, 128×96, one thread, same run): n = 4 BVH 1.1× faster, n = 8 1.2×, n = 16 2.3×,
#: n = 64 3.7×; below ~8 the difference is within noise and brute force has no build cost.
BVH_THRESHOLD = 8
ACCEL_MODES = ("auto", "bvh", "none")


class PackedScene(NamedTuple):
    """The scene as arrays (working precision ``float``; ``int32`` indices)."""

    obj_type: np.ndarray  # (N,) int32: SPHERE | PLANE | POLYGON
    obj_index: np.ndarray  # (N,) int32: row in the per-type table
    obj_mat: np.ndarray  # (N,) int32: row in `materials`
    obj_scale: np.ndarray  # (N,) float: magnitude of the object's own coordinates (error bounds)
    spheres: np.ndarray  # (Ns, 4) float: cx, cy, cz, r
    planes: np.ndarray  # (Np, 6) float: point, unit normal
    poly_start: np.ndarray  # (Npoly + 1,) int32: vertex offsets
    poly_verts: np.ndarray  # (Nv, 3) float
    poly_normal: np.ndarray  # (Npoly, 3) float: unit normal (right-hand rule)
    materials: np.ndarray  # (M, 10) float: colour, ka, kd, ks, n, kr, kt, ior
    lights: np.ndarray  # (L, 10) float: position, intensity, attenuation c1 c2 c3, law code
    ambient: np.ndarray  # (3,) float: I_a
    background: np.ndarray  # (3,) float
    unbounded: np.ndarray  # (·,) int32: object ids tested by brute force always (planes)
    bounded: np.ndarray  # (·,) int32: object ids of spheres and polygons
    node_bounds: np.ndarray  # (K, 6, WIDTH) float: wide-BVH child boxes (lo xyz, hi xyz), rounded outward
    node_child: np.ndarray  # (K, WIDTH) int32: child wide node, or first slot in bvh_prims of a leaf
    node_count: np.ndarray  # (K, WIDTH) int32: 0 interior child, > 0 leaf primitives, −1 empty slot
    bvh_prims: np.ndarray  # (·,) int32: object ids in leaf order
    use_bvh: bool
    transparent: bool  # some object's material has kt > 0: shadow rays walk transmittance
    ray_att: np.ndarray  # (4,) float: [scene] ray_attenuation c1, c2, c3 and w(∞) (see ray_attenuation_row)
    ray_attenuated: bool  # ray_attenuation set: reflected/refracted rays are weighted by w(d)


def _material_row(m: Mapping[str, Any]) -> list[float]:
    ks = float(m.get("ks", 0.0))
    return [*map(float, m["color"]), float(m.get("ka", 0.1)), float(m.get("kd", 0.7)), ks,
            float(m.get("n", 10.0)), float(m.get("kr", ks)), float(m.get("kt", 0.0)), float(m.get("ior", 1.0))]


def ray_attenuation_row(c: Any) -> list[float]:
    """``[c1, c2, c3, w(∞)]`` for ``[scene] ray_attenuation = [c1, c2, c3]``: a secondary ray's radiance is
    weighted by ``w(d) = min(1, 1/(c1 + c2 d + c3 d²))``; a miss is at d = ∞, ``w(∞) = 0`` when c2 or c3 > 0,
    else ``min(1, 1/c1)``. ``None`` (off) packs as ``[1, 0, 0, 1]``."""
    c1, c2, c3 = (1.0, 0.0, 0.0) if c is None else map(float, c)
    w_inf = 0.0 if (c2 > 0.0 or c3 > 0.0) else (1.0 if c1 <= 1.0 else 1.0 / c1)
    return [c1, c2, c3, w_inf]


def newell_normal(verts: np.ndarray) -> np.ndarray:
    """Unit normal of a planar polygon by Newell's method (right-hand rule), computed relative to ``v_0``."""
    v = np.asarray(verts, np.float64) - np.asarray(verts[0], np.float64)
    w = np.roll(v, -1, axis=0)
    n = np.array([np.sum((v[:, 1] - w[:, 1]) * (v[:, 2] + w[:, 2])),
                  np.sum((v[:, 2] - w[:, 2]) * (v[:, 0] + w[:, 0])),
                  np.sum((v[:, 0] - w[:, 0]) * (v[:, 1] + w[:, 1]))])
    return n / np.linalg.norm(n)


def _outward(a: np.ndarray, dtype: type[np.floating], up: bool) -> np.ndarray:
    """Cast float64 bounds to ``dtype``, rounded one ulp outward so the box still contains the primitive.

    Never subnormal: ``nextafter(0)`` would be the smallest subnormal, and slab tests on subnormal operands
    run ~100× slower on x86 (microcode assists); such bounds become ``∓tiny`` (the smallest normal) instead."""
    b = a.astype(dtype)
    out = np.nextafter(b, dtype(np.inf) if up else dtype(-np.inf)).astype(dtype)
    tiny = np.finfo(dtype).tiny
    sub = np.abs(out) < tiny
    out[sub] = tiny if up else -tiny
    return out.astype(dtype)


def pack_scene(scene: Mapping[str, Any], precision: str = "float64", accel: str = "auto",
               bvh_threshold: int = BVH_THRESHOLD) -> PackedScene:
    """Pack a scene dict for the kernels. ``accel``: ``"auto"`` (BVH above ``bvh_threshold`` bounded objects),
    ``"bvh"`` (always) or ``"none"`` (brute force)."""
    if accel not in ACCEL_MODES:
        raise ValueError(f"accel must be one of {ACCEL_MODES}, got {accel!r}")
    dt = dtype_of(precision)
    mats = scene["material"]
    mat_names = list(mats)
    mat_id = {name: i for i, name in enumerate(mat_names)}
    materials = np.array([_material_row(mats[n]) for n in mat_names], np.float64).reshape(-1, MATERIAL_SIZE)

    lights = []
    for k, li in enumerate(scene.get("light", [])):
        law = li.get("attenuation_law", "lecture")
        if law not in ATTENUATION_LAWS:
            raise ValueError(f"light[{k}].attenuation_law: expected one of {', '.join(ATTENUATION_LAWS)}, "
                             f"got {law!r}")
        lights.append([*map(float, li["position"]), *map(float, li.get("intensity", (1.0, 1.0, 1.0))),
                       *map(float, li.get("attenuation", (1.0, 0.0, 0.0))), float(ATTENUATION_LAWS[law])])
    lights_a = np.array(lights, np.float64).reshape(-1, LIGHT_SIZE)

    obj_type, obj_index, obj_mat, obj_scale = [], [], [], []
    spheres, planes, poly_start, poly_verts, poly_normal = [], [], [0], [], []
    bounded, unbounded, boxes = [], [], []
    for i, o in enumerate(scene["object"]):
        kind = o["type"]
        obj_mat.append(mat_id[o["material"]])
        if kind == "sphere":
            c = np.asarray(o["center"], np.float64).astype(dt).astype(np.float64)
            r = float(dt(o["radius"]))
            obj_type.append(SPHERE)
            obj_index.append(len(spheres))
            spheres.append([*c, r])
            obj_scale.append(float(np.max(np.abs(c))) + r)
            bounded.append(i)
            boxes.append(np.concatenate([c - r, c + r]))
        elif kind == "plane":
            n = np.asarray(o["normal"], np.float64)
            n = n / np.linalg.norm(n)
            q = np.asarray(o["point"], np.float64)
            obj_type.append(PLANE)
            obj_index.append(len(planes))
            planes.append([*q, *n])
            obj_scale.append(float(np.max(np.abs(q))))
            unbounded.append(i)
        elif kind == "polygon":
            v = np.asarray(o["vertices"], np.float64)
            obj_type.append(POLYGON)
            obj_index.append(len(poly_normal))
            poly_normal.append(newell_normal(v))
            vd = v.astype(dt).astype(np.float64)
            poly_verts.extend(vd.tolist())
            poly_start.append(len(poly_verts))
            obj_scale.append(float(np.max(np.abs(vd))))
            bounded.append(i)
            boxes.append(np.concatenate([vd.min(axis=0), vd.max(axis=0)]))
        else:
            raise ValueError(f"object[{i}].type: unknown object type {kind!r}")

    n_bounded = len(bounded)
    use_bvh = accel == "bvh" or (accel == "auto" and n_bounded > bvh_threshold)
    use_bvh = use_bvh and n_bounded > 0
    if use_bvh:
        nb64, info, prims = build_bvh(np.array(boxes, np.float64).reshape(-1, 6))
        wb64, node_child, node_count = collapse_bvh(nb64, info)
        node_bounds = np.concatenate([_outward(wb64[:, :3], dt, False), _outward(wb64[:, 3:], dt, True)], axis=1)
        bvh_prims = np.asarray(bounded, np.int32)[prims]
    else:
        node_bounds = np.zeros((0, 6, WIDTH), dt)
        node_child = np.zeros((0, WIDTH), np.int32)
        node_count = np.zeros((0, WIDTH), np.int32)
        bvh_prims = np.zeros(0, np.int32)

    transparent = bool(any(materials[m, M_KT] > 0.0 for m in obj_mat))
    sc = scene.get("scene", {})
    ray_att = sc.get("ray_attenuation")
    return PackedScene(
        obj_type=np.asarray(obj_type, np.int32), obj_index=np.asarray(obj_index, np.int32),
        obj_mat=np.asarray(obj_mat, np.int32), obj_scale=np.asarray(obj_scale, np.float64).astype(dt),
        spheres=np.array(spheres, np.float64).reshape(-1, 4).astype(dt),
        planes=np.array(planes, np.float64).reshape(-1, 6).astype(dt),
        poly_start=np.asarray(poly_start, np.int32),
        poly_verts=np.array(poly_verts, np.float64).reshape(-1, 3).astype(dt),
        poly_normal=np.array(poly_normal, np.float64).reshape(-1, 3).astype(dt),
        materials=materials.astype(dt), lights=lights_a.astype(dt),
        ambient=np.asarray(sc.get("ambient", (0.0, 0.0, 0.0)), np.float64).astype(dt),
        background=np.asarray(sc.get("background", (0.0, 0.0, 0.0)), np.float64).astype(dt),
        unbounded=np.asarray(unbounded, np.int32), bounded=np.asarray(bounded, np.int32),
        node_bounds=np.ascontiguousarray(node_bounds, dt), node_child=np.ascontiguousarray(node_child, np.int32),
        node_count=np.ascontiguousarray(node_count, np.int32),
        bvh_prims=np.ascontiguousarray(bvh_prims, np.int32), use_bvh=bool(use_bvh), transparent=transparent,
        ray_att=np.asarray(ray_attenuation_row(ray_att), np.float64).astype(dt),
        ray_attenuated=ray_att is not None,
    )
