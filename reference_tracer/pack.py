"""Pack the canonical scene dict (``Scene.to_dict()`` schema) into flat numpy arrays for the kernels.

Everything is converted once, in float64, then cast to the working precision. Missing optional fields take
the scene-format defaults (``ka 0.1, kd 0.7, ks 0, n 10, kr = ks, kt 0, ior 1``; light intensity 1 and
attenuation ``(1, 0, 0)``), so hand-written dicts work too.

Objects are numbered in file order; ``obj_type`` selects the per-type table (``SPHERE``, ``PLANE``,
``POLYGON``, ``MESH``, ``CONE``) and ``obj_index`` the row in it. Polygons are stored as one vertex array with start
offsets (``poly_start[i]:poly_start[i+1]``) and their unit Newell normal.

**Meshes** (``{"type": "mesh", "vertices": (V, 3), "triangles": (T, 3), "material", optional
"triangle_materials": [name] * T}``, vertices in world space) are packed as arrays, never one Python object per
triangle: all meshes' vertices in one array ``tri_verts``, their triangles as vertex indices ``tri_index``, and
per triangle its unit geometric normal ``(b − a) × (c − a)/|…|`` (computed in float64 from the vertices as
stored, then cast), its object id, its material and its index in its mesh. Each triangle is a polygon of the
lecture model (flat shading, entering/leaving by that normal) and a *primitive* of its own: the scene queries
report, and exclude when a ray leaves it, the **primitive id** — ``prim < tri_base`` is the object ``prim``
itself (sphere, plane, polygon), ``prim ≥ tri_base`` (``tri_base`` = the object count) is the triangle
``prim − tri_base`` of the triangle arrays, whose object is ``tri_obj[prim − tri_base]`` (:func:`prim_object`).
With a BVH the triangle arrays are stored in the BVH's leaf order (the triangles of a leaf are consecutive).

**Open cylinders and cones** (``{"type": "cylinder", "base", "apex", "radius"}``, ``{"type": "cone", "base",
"base_radius", "apex", "apex_radius"}``: NFF's ``c``, no end caps) are one type ``CONE`` (a cylinder is the cone
with equal radii): one row of :data:`~.cone.CONE_ROW` numbers each in ``cones``, the precomputed frame of
:func:`~.cone.cone_row` (computed in float64 from the centres and radii as given, then cast: one rounding per
number), its scale :func:`~.cone.cone_scale` in ``obj_scale`` and its tight box :func:`~.cone.cone_bounds` in the
BVH.

**Smooth triangles** (issue 26; README "Smooth patches"): a polygon with ``normals`` packs as the triangles of
its canonical triangulation (:func:`~.triangulate.ear_clip`; object type :data:`SMOOTH_POLYGON`, otherwise a
mesh), a mesh dict with ``"normals"`` (V, 3) as its own triangles; each such triangle carries its three unit
vertex normals in ``tri_vnormal`` (T, 9) — every raw normal normalised in float64, then cast — and
``tri_smooth``; ``smooth`` is False and both arrays are empty in a scene without them, which the integrator
checks first (:mod:`.smooth`), so flat scenes pack and trace exactly as before.

Planes are unbounded and always tested by brute force; the bounded primitives (spheres, polygons, triangles) go
into a BVH when there are more than ``bvh_threshold`` of them (built binary with SAH, then collapsed to
:data:`~reference_tracer.bvh.WIDTH`-wide nodes, see :mod:`.bvh`); :func:`accel_path` says which path a scene
takes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from reference_tracer.bvh import LANES, WIDTH, build_bvh, collapse_bvh, triangle_boxes_normals
from reference_tracer.cone import CONE_ROW, cone_bounds, cone_row, cone_scale, frame_of_row
from reference_tracer.precision import dtype_of
from reference_tracer.triangulate import ear_clip

SPHERE, PLANE, POLYGON, MESH, CONE = 0, 1, 2, 3, 4
#: A polygon with vertex ``normals``: packed as the smooth triangles of its canonical triangulation
#: (:mod:`.triangulate`), like a mesh; the code only names the object's kind (no query reads it).
SMOOTH_POLYGON = 5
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
#: Brute force up to this many bounded primitives (spheres + polygons + mesh triangles), a BVH above. Measured
#: (render of n spheres on a plane, 128×96, one thread, same run): n = 4 BVH 1.1× faster, n = 8 1.2×,
#: n = 16 2.3×, n = 64 3.7×; below ~8 the difference is within noise and brute force has no build cost.
#: Triangles (closest_hit_batch, 64 k rays into n random triangles, one thread, CPU time, best of 7, load ≈ 5.6
#: on 2 cores, so ±20 %): n = 1 BVH 1.1×, 2 0.77×, 4 1.4×, 8 2.8×, 16 2.0×, 32 6.0×, 64 9.1×: the break-even
#: is between 2 and 4 triangles; one threshold for every kind keeps the spheres' 8 (a mesh of 5–8 triangles
#: pays up to that factor; every benchmark and canonical mesh is far above it).
BVH_THRESHOLD = 8
ACCEL_MODES = ("auto", "bvh", "none")


class PackedScene(NamedTuple):
    """The scene as arrays (working precision ``float``; ``int32`` indices)."""

    obj_type: np.ndarray  # (N,) int32: SPHERE | PLANE | POLYGON | MESH | CONE
    obj_index: np.ndarray  # (N,) int32: row in the per-type table
    obj_mat: np.ndarray  # (N,) int32: row in `materials`
    obj_scale: np.ndarray  # (N,) float: magnitude of the object's own coordinates (error bounds)
    spheres: np.ndarray  # (Ns, 4) float: cx, cy, cz, r
    planes: np.ndarray  # (Np, 6) float: point, unit normal
    poly_start: np.ndarray  # (Npoly + 1,) int32: vertex offsets
    poly_verts: np.ndarray  # (Nv, 3) float
    poly_normal: np.ndarray  # (Npoly, 3) float: unit normal (right-hand rule)
    cones: np.ndarray  # (Nc, CONE_ROW) float: cone.cone_row (b, e1, e2, e, hh, rm, k)
    materials: np.ndarray  # (M, 10) float: colour, ka, kd, ks, n, kr, kt, ior
    lights: np.ndarray  # (L, 10) float: position, intensity, attenuation c1 c2 c3, law code
    ambient: np.ndarray  # (3,) float: I_a
    background: np.ndarray  # (3,) float
    unbounded: np.ndarray  # (·,) int32: object ids tested by brute force always (planes)
    bounded: np.ndarray  # (·,) int32: primitive ids of spheres, polygons, cones and triangles
    node_bounds: np.ndarray  # (K, 6, WIDTH) float: wide-BVH child boxes (lo xyz, hi xyz), rounded outward
    node_child: np.ndarray  # (K, WIDTH) int32: child wide node, or first slot in bvh_prims of a leaf
    node_count: np.ndarray  # (K, WIDTH) int32: 0 interior child, > 0 leaf primitives, −1 empty slot
    bvh_prims: np.ndarray  # (·,) int32: primitive ids in leaf order
    tri_base: int  # primitive id of triangle 0 (= the object count)
    tri_verts: np.ndarray  # (V, 3) float: every mesh's vertices
    tri_index: np.ndarray  # (T, 3) int32: vertex rows a, b, c of each triangle (BVH leaf order)
    tri_normal: np.ndarray  # (T, 3) float: unit geometric normal (b − a) × (c − a), normalised
    tri_obj: np.ndarray  # (T,) int32: the triangle's mesh object id
    tri_mat: np.ndarray  # (T,) int32: the triangle's material row
    tri_local: np.ndarray  # (T,) int32: the triangle's index in its mesh's "triangles"
    tri_lanes: np.ndarray  # (9, T + LANES − 1) float: triangle_lanes, leaf order; (9, 0) without lane_leaves
    tri_vnormal: np.ndarray  # (T, 9) float: unit vertex normals n_a, n_b, n_c (zeros: flat); (0, 9) when not smooth
    tri_smooth: np.ndarray  # (T,) bool: the triangle is smooth shaded; (0,) when not smooth
    smooth: bool  # some triangle is smooth shaded (scene constant: flat scenes never read the two arrays above)
    use_bvh: bool
    lane_leaves: bool  # the BVH holds triangles only: slot k of bvh_prims is triangle k (scene_query.mesh_closest_hit)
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
    spheres, planes, poly_start, poly_verts, poly_normal, cones = [], [], [0], [], [], []
    bounded, unbounded, boxes = [], [], []
    meshes: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]] = []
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
        elif kind == "polygon" and o.get("normals") is not None:
            obj_type.append(SMOOTH_POLYGON)
            obj_index.append(len(meshes))
            v = np.asarray(o["vertices"], np.float64).reshape(-1, 3)
            vn = np.asarray(o["normals"], np.float64).reshape(-1, 3)
            if vn.shape != v.shape:
                raise ValueError(f"object[{i}].normals: {vn.shape[0]} normals for {v.shape[0]} vertices")
            t_ = np.asarray(ear_clip(v.tolist()), np.int64).reshape(-1, 3)
            vd = v.astype(dt).astype(np.float64)
            meshes.append((i, vd, t_, np.full(t_.shape[0], mat_id[o["material"]], np.int32), vn))
            obj_scale.append(float(np.max(np.abs(vd))))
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
        elif kind in ("cylinder", "cone"):
            b = tuple(float(x) for x in o["base"])
            a = tuple(float(x) for x in o["apex"])
            rb = float(o["radius"] if kind == "cylinder" else o["base_radius"])
            ra = float(o["radius"] if kind == "cylinder" else o["apex_radius"])
            row = cone_row(b, rb, a, ra).astype(dt).astype(np.float64)
            obj_type.append(CONE)
            obj_index.append(len(cones))
            cones.append(row)
            obj_scale.append(float(cone_scale(frame_of_row(row))))
            bounded.append(i)
            boxes.append(_cone_box(row, b, rb, a, ra))
        elif kind == "mesh":
            obj_type.append(MESH)
            obj_index.append(len(meshes))
            vd, tri, tmat = _mesh_arrays(o, i, dt, mat_id)
            vn = None if o.get("normals") is None else np.asarray(o["normals"], np.float64).reshape(-1, 3)
            if vn is not None and vn.shape != vd.shape:
                raise ValueError(f"object[{i}].normals: {vn.shape[0]} normals for {vd.shape[0]} vertices")
            meshes.append((i, vd, tri, tmat, vn))
            obj_scale.append(float(np.max(np.abs(vd))) if vd.size else 0.0)
        else:
            raise ValueError(f"object[{i}].type: unknown object type {kind!r}")

    n_obj = len(obj_type)
    tri = _triangles(meshes, dt)
    n_tri = tri["index"].shape[0]
    n_bounded = len(bounded) + n_tri
    use_bvh = accel == "bvh" or (accel == "auto" and n_bounded > bvh_threshold)
    use_bvh = use_bvh and n_bounded > 0
    bounded_ids = np.concatenate([np.asarray(bounded, np.int32), n_obj + np.arange(n_tri, dtype=np.int32)])
    if use_bvh:
        all_boxes = np.concatenate([np.array(boxes, np.float64).reshape(-1, 6), tri["boxes"]])
        lane_leaves = n_tri == n_bounded
        nb64, info, prims = build_bvh(all_boxes, lane_leaves=lane_leaves)
        wb64, node_child, node_count = collapse_bvh(nb64, info)
        node_bounds = np.concatenate([_outward(wb64[:, :3], dt, False), _outward(wb64[:, 3:], dt, True)], axis=1)
        bvh_prims = bounded_ids[prims]
        # triangles in leaf order: renumber them by their position in bvh_prims
        is_tri = bvh_prims >= n_obj
        order = bvh_prims[is_tri] - n_obj
        for k in ("index", "normal", "obj", "mat", "local", "vnormal", "smooth"):
            if tri[k].shape[0] == n_tri and n_tri > 0:
                tri[k] = np.ascontiguousarray(tri[k][order])
        bvh_prims[is_tri] = n_obj + np.arange(n_tri, dtype=np.int32)
    else:
        node_bounds = np.zeros((0, 6, WIDTH), dt)
        node_child = np.zeros((0, WIDTH), np.int32)
        node_count = np.zeros((0, WIDTH), np.int32)
        bvh_prims = np.zeros(0, np.int32)
        lane_leaves = False

    lanes = triangle_lanes(tri["verts"], tri["index"]) if lane_leaves else np.zeros((9, 0), dt)
    used = np.unique(np.concatenate([np.asarray(obj_mat, np.int64), tri["mat"].astype(np.int64)]))
    transparent = bool(np.any(materials[used, M_KT] > 0.0)) if used.size else False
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
        cones=np.array(cones, np.float64).reshape(-1, CONE_ROW).astype(dt),
        materials=materials.astype(dt), lights=lights_a.astype(dt),
        ambient=np.asarray(sc.get("ambient", (0.0, 0.0, 0.0)), np.float64).astype(dt),
        background=np.asarray(sc.get("background", (0.0, 0.0, 0.0)), np.float64).astype(dt),
        unbounded=np.asarray(unbounded, np.int32), bounded=bounded_ids,
        node_bounds=np.ascontiguousarray(node_bounds, dt), node_child=np.ascontiguousarray(node_child, np.int32),
        node_count=np.ascontiguousarray(node_count, np.int32),
        bvh_prims=np.ascontiguousarray(bvh_prims, np.int32), tri_base=n_obj, tri_verts=tri["verts"],
        tri_index=tri["index"], tri_normal=tri["normal"], tri_obj=tri["obj"], tri_mat=tri["mat"],
        tri_local=tri["local"], tri_lanes=lanes, tri_vnormal=tri["vnormal"], tri_smooth=tri["smooth"],
        smooth=bool(tri["smooth"].shape[0] > 0), use_bvh=bool(use_bvh),
        lane_leaves=bool(lane_leaves), transparent=transparent,
        ray_att=np.asarray(ray_attenuation_row(ray_att), np.float64).astype(dt),
        ray_attenuated=ray_att is not None,
    )


#: Pad of a cone's box for the rims of its *cast* row (float32): the rims recomputed in float64 from the cast
#: frame (``b + 2hh·e``, ``rm ± k·hh``: 4 operations on numbers ≤ the cone's scale) are within γ₆₄(8)·scale of
#: the exact rims of that row.
_CONE_BOX_PAD = 8 * 2.0**-53 / (1 - 8 * 2.0**-53)


def _cone_box(row: np.ndarray, b: tuple[float, ...], rb: float, a: tuple[float, ...], ra: float) -> np.ndarray:
    """The float64 box ``(lo xyz, hi xyz)`` of a packed cone: :func:`~.cone.cone_bounds` of the cone as given,
    joined with that of the cone its cast row (``row``, in float64) describes — the float32 frame moves the
    surface by up to a few float32 ulps — padded by :data:`_CONE_BOX_PAD` of its scale."""
    lo0, hi0 = cone_bounds(b, rb, a, ra)
    bb = row[0:3]
    e = row[9:12]
    hh, rm, k = row[12], row[13], row[14]
    aa = bb + 2.0 * hh * e
    lo1, hi1 = cone_bounds(tuple(map(float, bb)), float(max(rm - k * hh, 0.0)), tuple(map(float, aa)),
                           float(max(rm + k * hh, 0.0)))
    pad = _CONE_BOX_PAD * float(cone_scale(frame_of_row(row)))
    return np.array([*np.minimum(lo0, lo1) - pad, *np.maximum(hi0, hi1) + pad], np.float64)


def _mesh_arrays(o: Mapping[str, Any], i: int, dt: type[np.floating],
                 mat_id: Mapping[str, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One mesh object's vertices (rounded to ``dt``, held in float64), triangles (T, 3) int64 and per-triangle
    material rows (``triangle_materials``, else the mesh's ``material`` for all)."""
    v = np.asarray(o["vertices"], np.float64).reshape(-1, 3)
    t = np.asarray(o["triangles"]).reshape(-1, 3)
    if t.size and (not np.issubdtype(t.dtype, np.integer) or t.min() < 0 or t.max() >= v.shape[0]):
        raise ValueError(f"object[{i}].triangles: integer vertex indices in [0, {v.shape[0]}) expected")
    tm = o.get("triangle_materials")
    tmat = np.full(t.shape[0], mat_id[o["material"]], np.int32)
    if tm is not None:
        if len(tm) != t.shape[0]:
            raise ValueError(f"object[{i}].triangle_materials: {len(tm)} names for {t.shape[0]} triangles")
        names, inv = np.unique(np.asarray(tm, dtype=str), return_inverse=True)
        rows = np.array([mat_id[str(nm)] for nm in names], np.int32)
        tmat = rows[inv.reshape(-1)]
    return v.astype(dt).astype(np.float64), t, tmat


def _triangles(meshes: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]],
               dt: type[np.floating]) -> dict[str, np.ndarray]:
    """All meshes' triangle arrays (see :class:`PackedScene`) plus their float64 boxes (T, 6), in scene order."""
    flat = {"vnormal": np.zeros((0, 9), dt), "smooth": np.zeros(0, np.bool_)}
    if not meshes:
        return {"verts": np.zeros((0, 3), dt), "index": np.zeros((0, 3), np.int32), "normal": np.zeros((0, 3), dt),
                "obj": np.zeros(0, np.int32), "mat": np.zeros(0, np.int32), "local": np.zeros(0, np.int32),
                "boxes": np.zeros((0, 6), np.float64), **flat}
    offsets = np.cumsum([0] + [m[1].shape[0] for m in meshes])
    verts = np.concatenate([m[1] for m in meshes])
    index = np.concatenate([(m[2] + offsets[k]).astype(np.int32) for k, m in enumerate(meshes)])
    obj = np.concatenate([np.full(m[2].shape[0], m[0], np.int32) for m in meshes])
    local = np.concatenate([np.arange(m[2].shape[0], dtype=np.int32) for m in meshes])
    mat = np.concatenate([m[3] for m in meshes])
    boxes, n = triangle_boxes_normals(verts, index)
    if any(m[4] is not None for m in meshes):
        flat = _vertex_normals(meshes, dt)
    return {"verts": verts.astype(dt), "index": index, "normal": n.astype(dt), "obj": obj,
            "mat": mat, "local": local, "boxes": boxes, **flat}


def _vertex_normals(meshes: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]],
                    dt: type[np.floating]) -> dict[str, np.ndarray]:
    """Per triangle its three unit vertex normals (T, 9) — each normalised in float64 from the raw normal as
    given, then cast (README "Smooth patches") — and whether it is smooth (T,); flat meshes' rows are zero."""
    rows, smooth = [], []
    for m in meshes:
        tri, vn = m[2], m[4]
        if vn is None:
            rows.append(np.zeros((tri.shape[0], 9), np.float64))
            smooth.append(np.zeros(tri.shape[0], np.bool_))
            continue
        unit = vn / np.linalg.norm(vn, axis=1, keepdims=True)
        rows.append(unit[tri].reshape(-1, 9))
        smooth.append(np.ones(tri.shape[0], np.bool_))
    return {"vnormal": np.ascontiguousarray(np.concatenate(rows).astype(dt)), "smooth": np.concatenate(smooth)}


def triangle_lanes(verts: np.ndarray, index: np.ndarray) -> np.ndarray:
    """The triangles' vertices as columns (9, T + LANES − 1): rows ``a_x a_y a_z b_x b_y b_z c_x c_y c_z``, one
    column per triangle (leaf order), LANES − 1 zero columns after the last (a lane past the end reads zeros)."""
    t = index.shape[0]
    out = np.zeros((9, t + LANES - 1), verts.dtype)
    for j in range(3):
        out[3 * j:3 * j + 3, :t] = verts[index[:, j]].T
    return out


def prim_object(ps: PackedScene, prim: Any) -> Any:
    """The object id of primitive id(s) ``prim`` (module docstring): ``prim`` itself below ``tri_base``, the
    triangle's mesh above; −1 stays −1. Works on an int or an int array."""
    p = np.asarray(prim, np.int64)
    tri = p >= ps.tri_base
    out = np.where(tri, ps.tri_obj[np.where(tri, p - ps.tri_base, 0)] if ps.tri_obj.size else -1, p)
    return int(out) if out.ndim == 0 else out.astype(np.int32)


def accel_path(ps: PackedScene) -> dict[str, Any]:
    """Which path the scene's queries take: ``{"path": "bvh" | "brute-force", "primitives": bounded primitive
    count, "triangles", "threshold": BVH_THRESHOLD, "nodes": wide nodes, "leaf_lanes": triangles a leaf test
    intersects at once}`` (LANES for a BVH of triangles only, :func:`~.scene_query.mesh_closest_hit`; else 1)."""
    return {"path": "bvh" if ps.use_bvh else "brute-force", "primitives": int(ps.bounded.shape[0]),
            "triangles": int(ps.tri_index.shape[0]), "threshold": BVH_THRESHOLD,
            "nodes": int(ps.node_child.shape[0]), "leaf_lanes": LANES if ps.lane_leaves else 1}


def packed_bytes(ps: PackedScene) -> dict[str, int]:
    """Array bytes of the packed scene: ``{"total", "accel"}`` (the BVH's node and leaf-order arrays, the leaf
    test's vertex columns among them) and per field."""
    out = {k: int(v.nbytes) for k, v in ps._asdict().items() if isinstance(v, np.ndarray)}
    out["accel"] = out["node_bounds"] + out["node_child"] + out["node_count"] + out["bvh_prims"] + out["tri_lanes"]
    out["total"] = sum(v for k, v in out.items() if k != "accel")
    return out
