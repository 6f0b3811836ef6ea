"""Spawning secondary and shadow rays without self-intersection, at any scene scale.

Two strategies (``offset=`` in :func:`reference_tracer.render`):

``"scale-aware"`` (default; pbrt-v4 ``OffsetRayOrigin``, Wächter & Binder, *A Fast and Robust Method for
Avoiding Self-Intersection*, Ray Tracing Gems ch. 6):

1. the hit point is re-projected onto the surface (:func:`reproject_sphere`, :func:`reproject_plane`), which
   makes its error independent of the ray length ``t``;
2. its absolute error is bounded per component by ``δ = γ(8)·(‖p‖∞ + s)``, where ``s`` is the scale of the
   primitive's own data (``‖c‖∞ + r`` for a sphere, ``max‖v‖∞`` for a polygon, ``‖q‖∞`` for a plane);
3. the origin is pushed along the geometric normal ``n`` by ``δ·(|n_x| + |n_y| + |n_z|)`` to the side the new
   ray leaves towards (``sign(w·n)``), and every component is then rounded one ulp further away
   (``nextafter``) so that the rounding of the addition cannot undo the offset;
4. the primitive the ray leaves is handled exactly (Wächter & Binder: excluding the last primitive is valid for
   planar primitives; a sphere is convex): a ray leaving a plane or polygon never tests it again, a ray leaving
   a sphere outward never tests it again, and one leaving it inward only takes its far root.

Shadow rays end just before the light: ``t_max = |L − o|·(1 − γ(4))`` with a unit direction.

``"fixed"`` (classic, for comparison in the stability suite): the new ray starts at the computed hit point and
accepts hits with ``t > fixed_epsilon`` (``1e-4`` by default) on every primitive including its own; this acnes
at small scales and leaks at large ones.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from reference_tracer.precision import DEVICE_OPTIONS, gamma, lit
from reference_tracer.vecmath import Vec, dot, max_abs, scale, sub

OFFSET_MODES = ("scale-aware", "fixed")


@njit(**DEVICE_OPTIONS)
def reproject_sphere(p: Vec, c: Vec, r: float) -> Vec:
    """Project ``p`` radially onto the sphere: ``c + r·(p − c)/|p − c|`` (pbrt-v4 §6.8.5)."""
    f = sub(p, c)
    k = r / math.sqrt(dot(f, f))
    return (c[0] + f[0] * k, c[1] + f[1] * k, c[2] + f[2] * k)


@njit(**DEVICE_OPTIONS)
def reproject_plane(p: Vec, q: Vec, n: Vec) -> Vec:
    """Project ``p`` onto the plane through ``q`` with unit normal ``n``: ``p − ((p − q)·n)·n``."""
    h = dot(sub(p, q), n)
    return (p[0] - h * n[0], p[1] - h * n[1], p[2] - h * n[2])


@njit(**DEVICE_OPTIONS)
def point_error(p: Vec, obj_scale: float) -> float:
    """Per-component absolute error bound of a re-projected hit point: ``γ(8)·(‖p‖∞ + s)``."""
    return gamma(8, obj_scale) * (max_abs(p) + obj_scale)


@njit(**DEVICE_OPTIONS)
def offset_ray_origin(p: Vec, err: float, n: Vec, w: Vec) -> Vec:
    """pbrt-v4 ``OffsetRayOrigin``: ``p + sign(w·n)·err·(|n_x| + |n_y| + |n_z|)·n``, each component then
    moved one ulp further in the direction of its offset (``nextafter``)."""
    zero = lit(0.0, err)
    inf = lit(np.inf, err)
    dist = err * (abs(n[0]) + abs(n[1]) + abs(n[2]))
    if dot(w, n) < zero:
        dist = -dist
    off = scale(n, dist)
    ox = p[0] + off[0]
    oy = p[1] + off[1]
    oz = p[2] + off[2]
    if off[0] > zero:
        ox = np.nextafter(ox, inf)
    elif off[0] < zero:
        ox = np.nextafter(ox, -inf)
    if off[1] > zero:
        oy = np.nextafter(oy, inf)
    elif off[1] < zero:
        oy = np.nextafter(oy, -inf)
    if off[2] > zero:
        oz = np.nextafter(oz, inf)
    elif off[2] < zero:
        oz = np.nextafter(oz, -inf)
    return (ox, oy, oz)


@njit(**DEVICE_OPTIONS)
def shadow_tmax(dist: float) -> float:
    """End a unit-direction shadow ray of length ``dist`` just before the light: ``dist·(1 − γ(4))``."""
    return dist * (lit(1.0, dist) - gamma(4, dist))
