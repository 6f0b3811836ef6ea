"""rtbench's reference Whitted ray tracer of the lecture model (numba; imports nothing from ``harness``).

Input is the canonical scene dict (``harness.scene.Scene.to_dict()``: tables ``scene``, ``camera``,
``light``, ``material``, ``object``). The model, exactly (docs/TEAM.md)::

    I = I_a ka O_d + Σ_i S_i f_att,i I_p,i [kd O_d (N·L_i) + ks (N·H_i)^n] + kr I_r + kt I_t

N faces the incoming ray; N·L ≤ 0 adds nothing; (N·H)^n with N·H clamped at 0; f_att = min(1, 1/(c1+c2 d+c3 d²));
S_i = Π kt over the crossings of the straight segment to the light (opaque → 0); Snell with ior, entering by the
geometric normal; total internal reflection (kt > 0, no Snell solution) → ONE mirror ray of weight 1 replaces
kr·I_r + kt·I_t at that hit (POV-Ray 3.7); misses return the background;
max_depth counts ray generations (primary = 1).

Rendering
---------
``render(scene: dict, *, precision="float64", quadratic="robust", offset="scale-aware", fixed_epsilon=1e-4,
samples: int | None = None, max_depth: int | None = None, threads: int | None = None, accel="auto",
bvh_threshold=8) -> TraceResult``
    ``precision`` "float64" | "float32" (the same kernels compiled for float32 arrays);
    ``quadratic`` "robust" (Ray Tracing Gems ch. 7) | "textbook" (At²+Bt+C); ``offset`` "scale-aware"
    (pbrt-v4 OffsetRayOrigin + exact exclusion of the primitive left, see :mod:`.offset`) | "fixed"
    (t_min = ``fixed_epsilon``); ``samples`` n (n×n sub-pixel grid, box filter) and ``max_depth`` override the
    scene; ``threads`` None/0 = all numba threads; ``accel`` "auto" | "bvh" | "none".

``TraceResult(image, rays, timing, info)``
    ``image`` (H, W, 3) linear RGB in the working precision, row 0 top; ``rays`` {"primary", "shadow",
    "reflected", "refracted", "total"}; ``timing`` {"render_s", "compile_s", "pack_s"} seconds; ``info``
    {"bvh", "bvh_nodes", "transparent_shadows", "samples", "max_depth", "threads"}.

``compile_kernels(precision="float64", *, batch=False, bvh=False, notify=None) -> float``
    Compile (numba ``cache=True``: the first process compiles and writes the on-disk cache, later ones load it)
    the render kernel of that precision only, with ``bvh`` also the BVH builders, with ``batch`` also them and
    the batch kernels; returns the seconds spent, 0.0 if this process already did. ``notify(line)`` hears about
    a compile that outlasts a cache load (what, where it is cached, the elapsed time). ``render`` calls it (and
    loads the BVH builders when the scene needs a BVH; its ``on_compile`` is the ``notify``) and reports the
    time as ``compile_s``, never inside ``render_s``. ``python -m reference_tracer.compile_report`` measures
    where the compile time goes.

``pack_scene(scene: dict, precision="float64", accel="auto", bvh_threshold=8) -> PackedScene``
    The scene as flat arrays (+ BVH); reusable for the batch kernels.

One pixel explained
-------------------
``reference_tracer.pixel_trace.trace_pixel(scene, x, y, **render_options) -> PixelTrace``
    the pixel's Whitted tree term by term (hits, per-light N·L, N·H, S_i with its blockers, f_att, diffuse and
    specular terms, kr·I_r, kt·I_t, TIR, ray attenuation), in plain Python with the kernel's own helpers and
    scene queries: its ``value`` is ``render``'s pixel, bit for bit (``rtbench trace``).

Batch kernels (parallel over rays; ``origins``, ``dirs`` (N, 3) C-contiguous float32 or float64, AoS; all
other floats are cast to their dtype; ``t`` is +inf on a miss)
-----------------------------------------------------------------------------------------------------------------
``intersect_sphere_batch(origins, dirs, center, radius, out_t=None, textbook=False) -> out_t``
    nearest ``t > 0`` with one sphere, written to ``out_t`` (N,) of the rays' dtype (allocated when None).
``intersect_triangle_batch(origins, dirs, a, b, c, out_t=None) -> out_t``
    nearest ``t > 0`` with one triangle (watertight Woop test).
``closest_hit_batch(scene, origins, dirs, tmin=0.0, tmax=inf, quadratic="robust") -> (t, obj)``
    ``scene`` a PackedScene of the rays' precision or a scene dict; ``tmin``/``tmax`` scalars or (N,);
    ``t`` (N,) rays' dtype, ``obj`` (N,) int32 object index in scene order (−1 = miss).
``any_hit_batch(scene, origins, dirs, tmax=inf, tmin=0.0, quadratic="robust") -> (N,) bool``

Scalar intersection kernels (numba ``@njit``; vectors are 3-tuples; return ``t ∈ (tmin, tmax)`` or +inf)
------------------------------------------------------------------------------------------------------
``ray_sphere_t(o, d, c, r, tmin, tmax)``, ``ray_sphere_t_textbook(...)``, ``ray_plane_t(o, d, q, n, tmin, tmax)``,
``ray_triangle_t(o, d, a, b, c, tmin, tmax)``, ``ray_polygon_t(o, d, verts (m,3) array, n, tmin, tmax)``,
``sphere_roots(o, d, c, r) -> (hit, t0, t1)``, ``sphere_roots_textbook(...)``.
"""

from __future__ import annotations

from reference_tracer.numba_start import import_numba

import_numba()  # before any kernel module imports numba: skips numba's 0.25 s scipy BLAS probe

from reference_tracer.api import TraceResult, compile_kernels, render  # noqa: E402
from reference_tracer.batch import (
    any_hit_batch,
    closest_hit_batch,
    intersect_sphere_batch,
    intersect_triangle_batch,
)
from reference_tracer.geometry import (
    ray_plane_t,
    ray_polygon_t,
    ray_sphere_t,
    ray_sphere_t_textbook,
    ray_triangle_t,
    sphere_roots,
    sphere_roots_textbook,
)
from reference_tracer.jit_cache import ensure_consistent_cache
from reference_tracer.pack import BVH_THRESHOLD, PackedScene, pack_scene

# Before any kernel runs (numba loads its disk cache at the first call, not at import).
ensure_consistent_cache()

__all__ = [
    "BVH_THRESHOLD",
    "PackedScene",
    "TraceResult",
    "any_hit_batch",
    "closest_hit_batch",
    "compile_kernels",
    "intersect_sphere_batch",
    "intersect_triangle_batch",
    "pack_scene",
    "ray_plane_t",
    "ray_polygon_t",
    "ray_sphere_t",
    "ray_sphere_t_textbook",
    "ray_triangle_t",
    "render",
    "sphere_roots",
    "sphere_roots_textbook",
]
