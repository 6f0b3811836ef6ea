"""The benchmark entry point: the kernels a throughput benchmark times, behind one small versioned interface.

rtbench's throughput gate times two trees of this package side by side — the working tree (*head*) and the
tree of a baseline commit (*base*) — each in its own process, with the head's benchmark driver. The driver
reaches the kernels only through this module, so that a driver of a later commit can still run an older tree:

    ENTRY_VERSION                    the interface version; a driver refuses a tree whose version it does not know
    KERNELS                          the kernel names this tree can run
    prepare(kernel, inputs) -> fn    ``fn()`` does the work once on ``inputs`` and returns its outputs (a dict)

Kernels, their inputs (numpy arrays; rays ``(N, 3)`` C-contiguous, float32 or float64) and outputs:

    ==============  ==========================================================  ===============================
    kernel          inputs                                                      outputs
    ==============  ==========================================================  ===============================
    sphere          origins, dirs, center (3,), radius, textbook (bool)         t (N,), +inf = miss
    plane           origins, dirs, point (3,), normal (3,)                      t (N,)
    polygon         origins, dirs, vertices (m, 3), normal (3,)                 t (N,)
    triangle        origins, dirs, vertices (3, 3)                              t (N,)
    cone            origins, dirs, base (3,), base_radius, apex (3,),           t (N,)
                    apex_radius (an open cylinder: equal radii)
    closest-hit     scene (scene dict), origins, dirs                           t (N,), obj (N,) int32, −1 = miss
    any-hit         scene, origins, dirs, tmax (N,)                             occluded (N,) bool
    frame           scene (normalised scene dict), precision, threads           image (H, W, 3), rays {kind: n}
    mesh-closest    vertices (V, 3), triangles (T, 3), origins, dirs,           t (N,), obj (N,), tri (N,) int32
                    [tmax (N,)]                                                 (triangle in the mesh, −1 = miss)
    mesh-any-hit    vertices, triangles, origins, dirs, tmax (N,)               occluded (N,) bool
    mesh-build      vertices, triangles, precision                              nodes, bytes (packed + BVH)
    mesh-smooth-    vertices, triangles, normals (V, 3) raw vertex normals,     t, obj, tri as mesh-closest,
    closest         origins, dirs                                               n (N, 3) the shading normal N_s
                                                                                (unflipped; 0 on a miss)
    ==============  ==========================================================  ===============================

Every kernel finds hits with ``0 < t < ∞`` (any-hit: ``0 < t < tmax``). ``sphere`` and ``triangle`` are
:func:`~reference_tracer.batch.intersect_sphere_batch` and :func:`~reference_tracer.batch.intersect_triangle_batch`;
``plane``, ``polygon`` and ``cone`` run the per-ray kernels :func:`~reference_tracer.geometry.ray_plane_t`,
:func:`~reference_tracer.geometry.ray_polygon_t` and :func:`~reference_tracer.cone.cone_t` (on the packed row
:func:`~reference_tracer.cone.cone_row`, as the render kernel stores it) over the rays (``prange``);
``closest-hit``/``any-hit`` pack the scene once (``prepare`` is not timed) and run the batch queries; ``frame``
is :func:`~reference_tracer.api.render` of the whole scene; ``mesh-smooth-closest`` is ``mesh-closest`` on
a smooth mesh plus :func:`~reference_tracer.smooth.smooth_normal` at every hit (what the render kernel adds
per smooth hit). The ``mesh-*`` kernels pack one mesh object
(``{"type": "mesh", ...}``, the BVH built by the scene's rule) in ``prepare`` — except ``mesh-build``, which
times exactly that packing (the build of the acceleration structure included) and returns its size.

Change this interface only by adding kernels; a change of an existing kernel's contract bumps ENTRY_VERSION.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, prange

from reference_tracer.batch import any_hit_batch, closest_hit_batch, intersect_sphere_batch, intersect_triangle_batch
from reference_tracer.cone import cone_row, cone_t, frame_of_row
from reference_tracer.geometry import ray_plane_t, ray_polygon_t
from reference_tracer.pack import pack_scene, packed_bytes
from reference_tracer.smooth import smooth_normal

ENTRY_VERSION = 1
KERNELS = ("sphere", "plane", "polygon", "triangle", "closest-hit", "any-hit", "frame", "mesh-closest",
           "mesh-any-hit", "mesh-build", "mesh-smooth-closest", "cone")


@njit(parallel=True, cache=True)
def _smooth_normals(o: np.ndarray, d: np.ndarray, t: np.ndarray, tri: np.ndarray, packed_of: np.ndarray,
                    tri_verts: np.ndarray, tri_index: np.ndarray, tri_vnormal: np.ndarray, out: np.ndarray) -> None:
    """N_s at each hit ``o + t·d`` of mesh triangle ``tri`` (packed row ``packed_of[tri]``); 0 on a miss."""
    for i in prange(o.shape[0]):
        zero = o[i, 0] - o[i, 0]
        if tri[i] < 0:
            out[i, 0] = zero
            out[i, 1] = zero
            out[i, 2] = zero
            continue
        k = np.int64(packed_of[tri[i]])
        p = (o[i, 0] + t[i] * d[i, 0], o[i, 1] + t[i] * d[i, 1], o[i, 2] + t[i] * d[i, 2])
        n = smooth_normal(tri_verts, tri_index, tri_vnormal, k, p, (zero, zero, zero))
        out[i, 0] = n[0]
        out[i, 1] = n[1]
        out[i, 2] = n[2]


@njit(parallel=True, cache=True)
def _plane_batch(o: np.ndarray, d: np.ndarray, q: np.ndarray, n: np.ndarray, tmin: float, tmax: float,
                 out: np.ndarray) -> None:
    qq = (q[0], q[1], q[2])
    nn = (n[0], n[1], n[2])
    for i in prange(o.shape[0]):
        out[i] = ray_plane_t((o[i, 0], o[i, 1], o[i, 2]), (d[i, 0], d[i, 1], d[i, 2]), qq, nn, tmin, tmax)


@njit(parallel=True, cache=True)
def _polygon_batch(o: np.ndarray, d: np.ndarray, verts: np.ndarray, n: np.ndarray, tmin: float, tmax: float,
                   out: np.ndarray) -> None:
    nn = (n[0], n[1], n[2])
    for i in prange(o.shape[0]):
        out[i] = ray_polygon_t((o[i, 0], o[i, 1], o[i, 2]), (d[i, 0], d[i, 1], d[i, 2]), verts, nn, tmin, tmax)


@njit(parallel=True, cache=True)
def _cone_batch(o: np.ndarray, d: np.ndarray, row: np.ndarray, tmin: float, tmax: float, out: np.ndarray) -> None:
    for i in prange(o.shape[0]):  # the frame read per ray, as the scene queries read it per test
        out[i] = cone_t((o[i, 0], o[i, 1], o[i, 2]), (d[i, 0], d[i, 1], d[i, 2]), frame_of_row(row), tmin, tmax)


def _rays(inputs: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    o = np.ascontiguousarray(inputs["origins"])
    d = np.ascontiguousarray(inputs["dirs"], o.dtype)
    return o, d


def prepare(kernel: str, inputs: dict[str, Any]) -> Callable[[], dict[str, Any]]:
    """A zero-argument callable that runs ``kernel`` once on ``inputs`` and returns its outputs (see the module
    docstring). Everything that is not the kernel's work (packing, allocation) happens here, untimed."""
    if kernel == "frame":
        from reference_tracer.api import render

        scene, precision, threads = inputs["scene"], str(inputs["precision"]), int(inputs["threads"])

        def frame() -> dict[str, Any]:
            out = render(scene, precision=precision, threads=threads)
            return {"image": out.image, "rays": dict(out.rays)}

        return frame
    if kernel == "mesh-build":
        scene = _mesh_scene(inputs)
        precision = str(inputs["precision"])

        def build() -> dict[str, Any]:
            ps = pack_scene(scene, precision)
            return {"nodes": np.int64(ps.node_child.shape[0]), "bytes": np.int64(packed_bytes(ps)["total"])}

        return build
    o, d = _rays(inputs)
    dt = o.dtype.type
    n = o.shape[0]
    if kernel == "sphere":
        out = np.empty(n, dt)
        center = np.asarray(inputs["center"], dt)
        radius = dt(inputs["radius"])
        textbook = bool(inputs["textbook"])
        return lambda: {"t": intersect_sphere_batch(o, d, center, radius, out_t=out, textbook=textbook)}
    if kernel == "plane":
        out = np.empty(n, dt)
        q = np.asarray(inputs["point"], dt)
        nrm = np.asarray(inputs["normal"], dt)

        def plane() -> dict[str, Any]:
            _plane_batch(o, d, q, nrm, dt(0.0), dt(np.inf), out)
            return {"t": out}

        return plane
    if kernel == "polygon":
        out = np.empty(n, dt)
        verts = np.ascontiguousarray(inputs["vertices"], dt)
        nrm = np.asarray(inputs["normal"], dt)

        def polygon() -> dict[str, Any]:
            _polygon_batch(o, d, verts, nrm, dt(0.0), dt(np.inf), out)
            return {"t": out}

        return polygon
    if kernel == "cone":
        out = np.empty(n, dt)
        row = cone_row(tuple(inputs["base"]), float(inputs["base_radius"]), tuple(inputs["apex"]),
                       float(inputs["apex_radius"]), dt)

        def cone() -> dict[str, Any]:
            _cone_batch(o, d, row, dt(0.0), dt(np.inf), out)
            return {"t": out}

        return cone
    if kernel == "triangle":
        out = np.empty(n, dt)
        v = np.ascontiguousarray(inputs["vertices"], dt)
        return lambda: {"t": intersect_triangle_batch(o, d, v[0], v[1], v[2], out_t=out)}
    if kernel == "closest-hit":
        packed = pack_scene(inputs["scene"], np.dtype(dt).name)

        def closest() -> dict[str, Any]:
            t, obj = closest_hit_batch(packed, o, d)
            return {"t": t, "obj": obj}

        return closest
    if kernel == "any-hit":
        packed = pack_scene(inputs["scene"], np.dtype(dt).name)
        tmax = np.ascontiguousarray(inputs["tmax"], dt)
        return lambda: {"occluded": any_hit_batch(packed, o, d, tmax=tmax)}
    if kernel in ("mesh-closest", "mesh-any-hit"):
        packed = pack_scene(_mesh_scene(inputs), np.dtype(dt).name)
        tmax = np.ascontiguousarray(inputs["tmax"], dt) if "tmax" in inputs else dt(np.inf)
        if kernel == "mesh-any-hit":
            return lambda: {"occluded": any_hit_batch(packed, o, d, tmax=tmax)}

        def mesh_closest() -> dict[str, Any]:
            t, obj, tri = closest_hit_batch(packed, o, d, tmax=tmax, triangles=True)
            return {"t": t, "obj": obj, "tri": tri}

        return mesh_closest
    if kernel == "mesh-smooth-closest":
        scene = _mesh_scene(inputs)
        scene["object"][0]["normals"] = inputs["normals"]
        packed = pack_scene(scene, np.dtype(dt).name)
        n_out = np.empty((n, 3), dt)
        packed_of = np.empty(packed.tri_local.shape[0], np.int64)
        packed_of[packed.tri_local] = np.arange(packed.tri_local.shape[0])

        def mesh_smooth_closest() -> dict[str, Any]:
            t, obj, tri = closest_hit_batch(packed, o, d, triangles=True)
            _smooth_normals(o, d, t, tri, packed_of, packed.tri_verts, packed.tri_index, packed.tri_vnormal, n_out)
            return {"t": t, "obj": obj, "tri": tri, "n": n_out}

        return mesh_smooth_closest
    raise ValueError(f"unknown kernel {kernel!r}; this tree has {KERNELS}")


def _mesh_scene(inputs: dict[str, Any]) -> dict[str, Any]:
    """The scene dict of one mesh object (``vertices``, ``triangles``) with a plain material."""
    return {"material": {"m": {"color": [0.8, 0.8, 0.8]}},
            "object": [{"type": "mesh", "vertices": inputs["vertices"], "triangles": inputs["triangles"],
                        "material": "m"}]}
