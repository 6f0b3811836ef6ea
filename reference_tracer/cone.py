"""Open truncated cones and cylinders (NFF's ``c``): exact ray intersection, geometric normal, bounds (issue 26).

Groundwork: no render kernel imports this module yet (so no kernel, compile time or benchmark changed). What the
render kernel needs to wire it in is at the end of this docstring.

The primitive
-------------
NFF 3.9's ``c``: base centre ``b``, base radius ``rb``, apex centre ``a``, apex radius ``ra``, the **lateral
surface only** (open: no end caps). ``ra == rb`` is a cylinder, ``ra == 0`` a true cone (NFF calls the smaller
end the apex, this module does not care which end is smaller). With the axis length ``h = |a − b|`` and the unit
axis ``e = (a − b)/h``, a point ``p`` with axial coordinate ``s = (p − b)·e`` and distance ``ρ_p`` from the axis
is on the surface iff

    0 ≤ s ≤ h   and   ρ_p = r(s),   r(s) = rb + (ra − rb)·s/h        (a linear radius along the axis).

Preconditions (checked by the scene validator, not here; nothing is refused at run time): finite inputs,
``rb ≥ 0``, ``ra ≥ 0``, not both 0, ``|a − b| > 0``, and a ray direction ``d ≠ 0``. NFF's negative radii
("only the inside visible") are not this function's business: the scene model decides them before packing.

The frame: centred at the midpoint of the axis
----------------------------------------------
Every ray is taken to the primitive's local frame: the right-handed orthonormal basis ``(e1, e2, e)``
(:func:`orthonormal_basis`) with its origin at the midpoint ``m = b + (h/2)·e`` of the axis, so that a ray
``o + t·d`` becomes ``(fx, fy, fz) + t·(dx, dy, dz)`` with

    fx = (o − b)·e1,  fy = (o − b)·e2,  fz = (o − b)·e − hh,     dx = d·e1,  dy = d·e2,  dz = d·e,

``hh = h/2``. The surface is then ``fx² + fy² = ρ(z)²`` with ``ρ(z) = rm + k·z``, ``rm = (ra + rb)/2``,
``k = (ra − rb)/h`` (the slope), on the axial segment ``|z| ≤ hh``. Why the midpoint, and why formed this way:

* **the frame is the primitive's alone**: it is computed once at pack time (:func:`cone_frame`), has no per-ray
  branch (the nearer cap would be chosen per ray), and treats both rims alike (the segment test is the
  symmetric ``|z| ≤ hh``, with the same rounding at either rim);
* **the smallest numbers**: on the primitive ``|z| ≤ hh`` and ``|k·z| ≤ |ra − rb|/2``, half of what a
  cap-centred frame has at its far rim (the axial coordinate and the radius ``ρ(z)`` are rounded at that scale);
* **the midpoint is never rounded as a point**: ``m`` is not stored; the shift is applied to the scalar axial
  coordinate (``− hh``), and ``o − b`` is a difference of input points (exact by Sterbenz's lemma for an origin
  within a factor 2 of ``b``, per component). A stored ``(a + b)/2`` would move a primitive at 10⁶ by up to
  half an ulp of 10⁶: 0.03 units in float32, 3 % of a unit radius. Far from the origin the errors below scale
  with the *local* size ``|o − b| + h``, never with ``|b|``.

The quadric and its roots
-------------------------
With ``ρ0 = rm + k·fz`` (the surface's radius at the origin's axial coordinate) and ``ρd = k·dz``, the ray meets
the infinite double cone (or cylinder) where ``F(t) = A t² + 2B t + C = 0``:

    A = dx² + dy² − ρd²,    B = fx dx + fy dy − ρ0 ρd,    C = fx² + fy² − ρ0²,

``F(t) = |p_⊥(t)|² − ρ(z(t))²`` (negative inside the cone, near the axis). Its discriminant is evaluated in the
form of Lagrange's identity, without the cancellation of ``B² − AC``:

    Δ = B² − AC = |u|² − w²,    u = ρ0·(dx, dy) − ρd·(fx, fy),    w = fx dy − fy dx

(``w`` is the 2D cross product of the projected origin and direction; for a cylinder ``Δ = |d_⊥|²(r² − dist²)``,
the circle's form, ``dist`` the distance of the projected line from the axis). The error of ``Δ`` is relative
to ``|u|² + w²``, not to ``B²``: a ray far from a small primitive loses what the sphere's robust form loses
(Ray Tracing Gems ch. 7), not the square of it; and ``u`` and ``w`` both vanish for a line through the vertex
(where ``Δ = 0`` for a geometric reason, not by cancellation), so a ray through the apex of a true cone keeps
its ulps there (tested: its hits lie within 11 ε·S of the apex, not √ε).
The roots without cancellation, as :func:`~.geometry.sphere_roots`: ``q = −(B + sign(B)·√Δ)``, ``r1 = C/q``,
``r2 = q/A``. Degenerate quadratics need no branch: ``A = 0`` (a ray parallel to a generator, or to a
cylinder's axis) gives ``r2 = ±∞`` (rejected by the segment test below) and ``r1 = −C/(2B)``, the root of the
linear equation; ``q = 0`` (``B = 0`` and ``Δ = 0``: no root, a line lying in the surface, or a tangent at the
origin) is no root. ``Δ < 0``, or NaN anywhere, is no root.

**Entering and leaving, without comparing t**: ``F′(t) = 2(At + B)`` is ``−sign(B)·2√Δ`` at ``q/A`` and
``+sign(B)·2√Δ`` at ``C/q`` (``sign(0) = +``). So for ``B ≥ 0`` the ray enters the cone's inside at
``t_in = q/A`` and leaves it at ``t_out = C/q``, for ``B < 0`` the other way round. The labels depend on the sign
of ``B`` only, not on ``A``: they stay right through ``A = 0``, where one root goes through infinity and the
order of the two roots flips.

**The segment and the second nappe**: a root is on the primitive iff ``|fz + t·dz| ≤ hh``. Inside the segment
``ρ(z)`` is a convex combination of ``ra, rb ≥ 0``, so every root there lies on the primitive's nappe; the mirror
cone beyond the vertex ``z_v = −rm/k`` (``|z_v| ≥ hh``) and the infinite surface outside the rims fail the test.
(Near the apex of a true cone the two nappes meet; a root within rounding of the apex may fall on either: the
point is the apex either way.)

Numerics: where the error comes from (named bounds; ε, γ(n) of :mod:`.precision`)
--------------------------------------------------------------------------------
* the local ray: ``o − b`` is exact near the primitive (Sterbenz) and within ε·|o − b| otherwise; each dot
  product adds ``γ(3)``, the shift ``ε·(|s| + hh)``: the origin's local coordinates are within
  ``γ(5)·(|o − b| + hh)`` of exact, the direction's within ``γ(3)·|d|``;
* the frame (computed once, :func:`cone_frame`): ``e`` within ``γ(3)`` of unit length, ``e1, e2`` orthonormal to
  it within ``γ(6)`` (Duff et al.'s basis), ``hh, rm, k`` within ``γ(3)`` relative. It is the exact frame of a
  primitive that differs from the given one by those relative amounts;
* the roots: the stable form keeps ``q`` free of cancellation and ``Δ`` is accurate relative to ``|u|² + w²``
  (``γ(3)`` of it, plus ``γ(2)`` of the terms of ``u`` and ``w``). First order, a hit's ``t`` is then off by about
  ``γ(c)·(S + |t||d|)/(|d|·|cos θ|)``, ``S = |o − m| + hh + max(ra, rb)`` the local scale and ``θ`` the angle
  between the ray and the normal: the conditioning of the geometric problem (a perturbation ``η`` of the surface
  moves a hit by ``η/(|d| cos θ)``), as in pbrt-v4's error analysis of its cylinders;
* the one cancellation left: ``A = |d_⊥|² − (k·dz)²`` for a cone, when the direction is close to a generator's
  (``A → 0``). Only the root ``q/A`` uses ``A``; its relative error is ``γ(3)·(|d_⊥|² + (k dz)²)/|A|``. That root
  is far away (outside the segment) unless ``q`` is small too, i.e. near the apex: the worst case the tests met
  (float64, a hit 5 % of the radius from a true cone's apex, ``A`` at 1 % of its terms) was 12 ulps of
  ``(S/|d|)/cos θ``. Removing it would take exact products (an FMA), for a case the bound already covers;
* a hit/miss decision can flip only where rounding of that size can move the ray across a tangent or a rim:
  the *grazing band* of the tests.

Accuracy measured by the tests (``tests/reference_tracer/test_cone.py``: an independent mpmath oracle on 7 920
rays per precision — random cylinders, true cones and truncated cones at unit scale, translated by 10⁶, scaled by
10⁻⁶ and 10⁶, plus rays along the axis, through and near the apex, at the second nappe and beyond the rims,
grazing, and from the surface): outside a grazing band of ``32ε·S`` (every flip seen was within ``0.6ε·S``)
hit/miss agree everywhere; ``t`` is within 3 ulps of ``max(t, S/|d|)/cos θ`` (12 in the near-apex case above),
within 10 (float32) / 14 (float64) ulps of ``max(t, S/|d|)`` where ``cos θ ≥ 0.1``.

The render kernel (how to wire it in)
-------------------------------------
* **Packing**: one row of :data:`CONE_ROW` floats per primitive (:func:`cone_row`): ``b`` (0:3), ``e1`` (3:6),
  ``e2`` (6:9), ``e`` (9:12), ``hh`` (12), ``rm`` (13), ``k`` (14), computed in float64 at pack time and cast to
  the working precision (one rounding per number), read back with :func:`frame_of_row`. (A float32 frame
  computed in float32 works too, from the same source: the tests measured its worst plain error at 7.3 ulps
  against 3.5 for the cast float64 frame.)
* **Self-hit exclusion** (:func:`cone_hit`, :func:`cone_crossings`, the counterparts of
  :func:`~.scene_query.sphere_hit` and :func:`~.scene_query.sphere_crossings`): the inside of a nappe
  (``F < 0``) is convex, so a line that leaves it never re-enters it, and one that enters it leaves it at most
  once. A ray leaving the surface it hit *outward* (to the geometric normal's side, ``w·n > 0``) can
  therefore never hit the same primitive again (skip it, as a sphere left outward); one leaving *inward* can
  hit it once more, at its ``t_out`` (the far wall of an open cylinder seen from inside), never at its
  ``t_in`` (the point it leaves). The rule is decided by the crossing's label, not by "the root nearest 0", so
  it needs no epsilon and holds for any offset. Unlike the sphere's, the far crossing is not the larger root:
  for a ray inside the cone's angle (``A < 0``) ``t_out < t_in``, and an inward-leaving ray then never leaves
  (``t_out`` is behind it): it escapes through the open end or runs to infinity inside the nappe.
* **Offsets**: re-project the hit with :func:`reproject_cone`, then :func:`~.offset.point_error` with the
  primitive's scale :func:`cone_scale` and the normal :func:`cone_normal` (tested: the re-projected point is
  within that bound of the exact surface).
* **BVH**: :func:`cone_bounds` (float64, conservative by a named bound, tight otherwise).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from reference_tracer.geometry import nearest_root
from reference_tracer.precision import DEVICE_OPTIONS, JIT_OPTIONS, gamma, lit
from reference_tracer.vecmath import Vec, dot, max_abs, sub

#: ``(b, e1, e2, e, hh, rm, k)``: base centre, the right-handed orthonormal basis (e1, e2, e) with e the unit
#: axis from base to apex, half the axis length, the mean radius ``(ra + rb)/2`` and the slope ``(ra − rb)/h``.
ConeFrame = tuple[Vec, Vec, Vec, Vec, float, float, float]

#: Row layout of a packed cone (:func:`cone_row`, :func:`frame_of_row`).
C_B, C_E1, C_E2, C_E, C_HH, C_RM, C_K = 0, 3, 6, 9, 12, 13, 14
CONE_ROW = 15


# ---------------------------------------------------------------------------------------------------------
# The frame


@njit(**JIT_OPTIONS)
def orthonormal_basis(e: Vec) -> tuple[Vec, Vec]:
    """``(e1, e2)`` completing the unit vector ``e`` to a right-handed orthonormal basis ``(e1, e2, e)``
    (Duff, Burgess, Christensen, Hery, Kensler, Liani & Villemin, *Building an Orthonormal Basis, Revisited*,
    JCGT 6(1), 2017; pbrt-v4's ``CoordinateSystem``): with ``σ = copysign(1, e_z)``, ``a = −1/(σ + e_z)``,
    ``c = e_x e_y a``: ``e1 = (1 + σ e_x² a, σ c, −σ e_x)``, ``e2 = (c, σ + e_y² a, −e_y)``. Branch-free, no
    cancellation (``σ + e_z ≥ 1``), exact for an axis-aligned ``e`` (e.g. ``(0, 1, 0)`` gives ``e1 = (1, 0, 0)``,
    ``e2 = (0, 0, −1)``)."""
    one = lit(1.0, e[0])
    sg = math.copysign(one, e[2])
    a = -one / (sg + e[2])
    c = e[0] * e[1] * a
    return (one + sg * e[0] * e[0] * a, sg * c, -sg * e[0]), (c, sg + e[1] * e[1] * a, -e[1])


@njit(**JIT_OPTIONS)
def cone_frame(b: Vec, rb: float, a: Vec, ra: float) -> ConeFrame:
    """The local frame of the cone ``(b, rb, a, ra)`` (module docstring): ``h = |a − b|``, ``e = (a − b)/h``
    (a division per component: one rounding), ``(e1, e2)`` = :func:`orthonormal_basis` ``(e)``, ``hh = h/2``,
    ``rm = (ra + rb)/2``, ``k = (ra − rb)/h``. In the float type of its inputs; the render kernel's rows are
    computed in float64 and cast (:func:`cone_row`). Precondition: ``|a − b| > 0`` (else NaN, not refused)."""
    half = lit(0.5, rb)
    v = sub(a, b)
    h = math.sqrt(dot(v, v))
    e = (v[0] / h, v[1] / h, v[2] / h)
    e1, e2 = orthonormal_basis(e)
    return b, e1, e2, e, half * h, half * (ra + rb), (ra - rb) / h


def cone_row(b: Vec, rb: float, a: Vec, ra: float, dtype: type[np.floating] = np.float64) -> np.ndarray:
    """The packed row (:data:`CONE_ROW` numbers, layout ``C_*``) of the cone ``(b, rb, a, ra)``: its
    :func:`cone_frame` computed in float64, then cast to ``dtype`` (one rounding per number)."""
    f64 = np.float64
    fr = cone_frame(tuple(f64(x) for x in b), f64(rb), tuple(f64(x) for x in a), f64(ra))
    row = np.array([*fr[0], *fr[1], *fr[2], *fr[3], fr[4], fr[5], fr[6]], np.float64)
    return row.astype(dtype)


@njit(**JIT_OPTIONS)
def frame_of_row(row: np.ndarray) -> ConeFrame:
    """The :data:`ConeFrame` stored in a packed row (:func:`cone_row`)."""
    return ((row[C_B], row[C_B + 1], row[C_B + 2]), (row[C_E1], row[C_E1 + 1], row[C_E1 + 2]),
            (row[C_E2], row[C_E2 + 1], row[C_E2 + 2]), (row[C_E], row[C_E + 1], row[C_E + 2]),
            row[C_HH], row[C_RM], row[C_K])


@njit(**DEVICE_OPTIONS)
def to_local(p: Vec, fr: ConeFrame) -> Vec:
    """``p`` in the frame centred at the axis midpoint: ``((p − b)·e1, (p − b)·e2, (p − b)·e − hh)``."""
    b, e1, e2, e, hh, _, _ = fr
    q = sub(p, b)
    return dot(q, e1), dot(q, e2), dot(q, e) - hh


# ---------------------------------------------------------------------------------------------------------
# Roots


@njit(**JIT_OPTIONS)
def cone_roots(o: Vec, d: Vec, fr: ConeFrame) -> tuple[float, float]:
    """``(t_in, t_out)``: where the line ``o + t·d`` enters and leaves the inside of the open cone ``fr``
    (a :func:`cone_frame`), any ``t``, each +inf when that crossing is not on the primitive (module docstring:
    ``A, B, C`` in the midpoint frame, ``Δ = |u|² − w²``, ``q = −(B + sign(B)√Δ)``, roots ``C/q`` and ``q/A``,
    labelled by ``sign(B)``, kept iff ``|fz + t dz| ≤ hh``). "Inside" is ``F < 0``, the side of the axis; the
    geometric normal (:func:`cone_normal`) points the other way, so ``d·n < 0`` at ``t_in`` and ``> 0`` at
    ``t_out``. Both finite means the line crosses the primitive twice, then ``t_in < t_out`` (the primitive
    lies on one nappe, whose inside is convex; a line inside the cone's angle, ``A < 0``, meets each nappe
    once, so at most one of its crossings is on the primitive)."""
    inf = lit(np.inf, fr[4])
    zero = lit(0.0, fr[4])
    hh = fr[4]
    rm = fr[5]
    k = fr[6]
    fx, fy, fz = to_local(o, fr)
    e1, e2, e = fr[1], fr[2], fr[3]
    dx = dot(d, e1)
    dy = dot(d, e2)
    dz = dot(d, e)
    rho0 = rm + k * fz
    rhod = k * dz
    ux = rho0 * dx - rhod * fx
    uy = rho0 * dy - rhod * fy
    w = fx * dy - fy * dx
    disc = ux * ux + uy * uy - w * w
    if not disc >= zero:  # Δ < 0, or NaN
        return inf, inf
    aa = dx * dx + dy * dy - rhod * rhod
    bb = fx * dx + fy * dy - rho0 * rhod
    cc = fx * fx + fy * fy - rho0 * rho0
    root = math.sqrt(disc)
    q = -bb - root if bb >= zero else -bb + root
    if q == zero:
        return inf, inf
    near = cc / q  # leaving if B ≥ 0, entering if B < 0
    far = q / aa  # ±inf when A = 0: rejected below (|±inf| > hh, and inf·0 is NaN)
    t_in = far if bb >= zero else near
    t_out = near if bb >= zero else far
    if not abs(fz + t_in * dz) <= hh:
        t_in = inf
    if not abs(fz + t_out * dz) <= hh:
        t_out = inf
    return t_in, t_out


@njit(**JIT_OPTIONS)
def cone_t(o: Vec, d: Vec, fr: ConeFrame, tmin: float, tmax: float) -> float:
    """Nearest ``t ∈ (tmin, tmax)`` on the open cone ``fr`` (either crossing of :func:`cone_roots`), +inf on a
    miss."""
    t_in, t_out = cone_roots(o, d, fr)
    return nearest_root(True, min(t_in, t_out), max(t_in, t_out), tmin, tmax)


@njit(**JIT_OPTIONS)
def ray_cone_t(o: Vec, d: Vec, b: Vec, rb: float, a: Vec, ra: float, tmin: float, tmax: float) -> float:
    """Nearest ``t ∈ (tmin, tmax)`` with ``o + t·d`` on the open cone or cylinder with base centre ``b``, base
    radius ``rb``, apex centre ``a``, apex radius ``ra`` (NFF's ``c``; no caps), +inf on a miss:
    :func:`cone_frame` then :func:`cone_t` (the quadric ``A t² + 2B t + C`` in the frame centred at the axis
    midpoint, ``Δ = |u|² − w²``, ``q = −(B + sign(B)√Δ)``, roots ``C/q``, ``q/A`` kept iff ``|z| ≤ h/2``).
    Preconditions: ``ra, rb ≥ 0``, not both 0; ``|a − b| > 0``; ``d ≠ 0``."""
    return cone_t(o, d, cone_frame(b, rb, a, ra), tmin, tmax)


@njit(**JIT_OPTIONS)
def cone_hit(o: Vec, d: Vec, fr: ConeFrame, tmin: float, tmax: float, is_self: bool, self_inward: bool) -> float:
    """Nearest ``t ∈ (tmin, tmax)`` on the cone ``fr`` for the scene queries, +inf on a miss: the cone the ray
    leaves (``is_self``) offers only its ``t_out`` when left inward (``self_inward``: the new direction is on
    the axis side of the surface, ``w·n < 0``) and nothing when left outward (module docstring: the inside of a
    nappe is convex). The counterpart of :func:`~.scene_query.sphere_hit`."""
    t_in, t_out = cone_roots(o, d, fr)
    if is_self:
        if self_inward and tmin < t_out < tmax:
            return t_out
        return lit(np.inf, tmax)
    return nearest_root(True, min(t_in, t_out), max(t_in, t_out), tmin, tmax)


@njit(**JIT_OPTIONS)
def cone_crossings(o: Vec, d: Vec, fr: ConeFrame, tmin: float, tmax: float, is_self: bool,
                   self_inward: bool) -> int:
    """How many crossings of the cone ``fr`` lie in ``(tmin, tmax)`` (0, 1 or 2), with the exclusion rule of
    :func:`cone_hit` (for the shadow transmittance)."""
    t_in, t_out = cone_roots(o, d, fr)
    if is_self:
        return 1 if (self_inward and tmin < t_out < tmax) else 0
    return (1 if tmin < t_in < tmax else 0) + (1 if tmin < t_out < tmax else 0)


# ---------------------------------------------------------------------------------------------------------
# Normal, re-projection, scale, bounds


@njit(**JIT_OPTIONS)
def cone_normal(p: Vec, fr: ConeFrame) -> Vec:
    """The unit outward geometric normal at a point ``p`` of the cone ``fr``: away from the axis, tilted by the
    slope towards the narrower end,

        n = (p̂_⊥ − k·e) / √(1 + k²),    p̂_⊥ = (px·e1 + py·e2)/√(px² + py²),  (px, py) = ((p − b)·e1, (p − b)·e2)

    (the generator's direction ``k·p̂_⊥ + e`` is orthogonal to it; ``k = (ra − rb)/h``). It is ``∇F/|∇F|`` on the
    primitive's nappe, so ``d·n < 0`` where :func:`cone_roots` says the ray enters. Built from the direction of
    ``p_⊥`` only, it does not depend on ``p`` lying exactly on the surface. On the axis (only the apex of a true
    cone is a surface point there; the normal is undefined) it returns the axis direction pointing out through
    that end: ``e`` if ``k ≤ 0``, else ``−e``."""
    b, e1, e2, e, _, _, k = fr
    one = lit(1.0, k)
    q = sub(p, b)
    px = dot(q, e1)
    py = dot(q, e2)
    rho = math.sqrt(px * px + py * py)
    if rho == lit(0.0, k):
        return e if k <= lit(0.0, k) else (-e[0], -e[1], -e[2])
    c = one / math.sqrt(one + k * k)
    cx = c * px / rho
    cy = c * py / rho
    ck = c * k
    return (cx * e1[0] + cy * e2[0] - ck * e[0], cx * e1[1] + cy * e2[1] - ck * e[1],
            cx * e1[2] + cy * e2[2] - ck * e[2])


@njit(**JIT_OPTIONS)
def reproject_cone(p: Vec, fr: ConeFrame) -> Vec:
    """Move ``p`` (a computed hit point) onto the cone's surface at its axial coordinate: ``p + (ρ(z)/ρ_p − 1)·p_⊥``
    with ``p_⊥ = px·e1 + py·e2``, ``ρ_p = |p_⊥|``, ``z`` its midpoint-frame axial coordinate and ``ρ(z) = rm + k z``
    (pbrt-v4 re-projects its cylinder's hits the same way, in object space). The correction is small, so the
    result keeps ``p``'s absolute error (≈ ε·|p|) plus that of the local coordinates (``γ(5)·|p − b|``), not
    ``t``'s: :func:`~.offset.point_error` with :func:`cone_scale` bounds it (tested). A point on the axis is
    returned as is."""
    b, e1, e2, e, hh, rm, k = fr
    q = sub(p, b)
    px = dot(q, e1)
    py = dot(q, e2)
    z = dot(q, e) - hh
    rho_p = math.sqrt(px * px + py * py)
    if rho_p == lit(0.0, k):
        return p
    s = (rm + k * z) / rho_p - lit(1.0, k)
    sx = s * px
    sy = s * py
    return (p[0] + (sx * e1[0] + sy * e2[0]), p[1] + (sx * e1[1] + sy * e2[1]), p[2] + (sx * e1[2] + sy * e2[2]))


@njit(**JIT_OPTIONS)
def cone_scale(fr: ConeFrame) -> float:
    """The scale of the cone's own data for :func:`~.offset.point_error` (``s`` there): ``‖b‖∞ + 2·hh +
    max(ra, rb)`` (``max(ra, rb) = rm + |k|·hh``), the largest coordinate its frame rounds a surface point at."""
    b, _, _, _, hh, rm, k = fr
    return max_abs(b) + lit(2.0, hh) * hh + (rm + abs(k) * hh)


@njit(**JIT_OPTIONS)
def cone_bounds(b: Vec, rb: float, a: Vec, ra: float) -> tuple[Vec, Vec]:
    """Axis-aligned bounds ``(lo, hi)`` of the open truncated cone: the box of its two rim circles (the surface
    lies in their convex hull, and both circles are on it, so the box is tight). A circle of radius ``r`` about
    ``c`` with unit normal ``e`` spans ``c_i ± r·√(1 − e_i²)`` on axis ``i``, computed as
    ``r·√(v_j² + v_k²)/|v|`` (``v = a − b``; no cancellation when ``e_i ≈ ±1``). Conservative by a named bound:
    each extent is enlarged by ``γ(10)`` relative (the rounding of ``v``, the two squares, the sums, two square
    roots, the division and the product: 10 operations) and each end moved one ulp outward (the rounding of
    ``c_i ± extent``). Computed in the float type of the inputs (float64 at pack time, as the BVH's boxes)."""
    inf = lit(np.inf, rb)
    pad = lit(1.0, rb) + gamma(10, rb)
    v = sub(a, b)
    n = math.sqrt(dot(v, v))
    sx = math.sqrt(v[1] * v[1] + v[2] * v[2]) / n * pad
    sy = math.sqrt(v[2] * v[2] + v[0] * v[0]) / n * pad
    sz = math.sqrt(v[0] * v[0] + v[1] * v[1]) / n * pad
    lo = (np.nextafter(min(b[0] - rb * sx, a[0] - ra * sx), -inf),
          np.nextafter(min(b[1] - rb * sy, a[1] - ra * sy), -inf),
          np.nextafter(min(b[2] - rb * sz, a[2] - ra * sz), -inf))
    hi = (np.nextafter(max(b[0] + rb * sx, a[0] + ra * sx), inf),
          np.nextafter(max(b[1] + rb * sy, a[1] + ra * sy), inf),
          np.nextafter(max(b[2] + rb * sz, a[2] + ra * sz), inf))
    return lo, hi


# ---------------------------------------------------------------------------------------------------------
# Batch entries (tests and the throughput comparison; one thread: a plain loop, no Python per ray)


@njit(**JIT_OPTIONS)
def cone_t_batch(origins: np.ndarray, dirs: np.ndarray, row: np.ndarray, tmin: float, tmax: float,
                 out_t: np.ndarray) -> None:
    """``out_t[i]`` = :func:`cone_t` of ray ``i`` (``origins``, ``dirs`` (N, 3) of the row's dtype) on the packed
    cone ``row`` (:func:`cone_row`)."""
    fr = frame_of_row(row)
    for i in range(out_t.shape[0]):
        o = (origins[i, 0], origins[i, 1], origins[i, 2])
        d = (dirs[i, 0], dirs[i, 1], dirs[i, 2])
        out_t[i] = cone_t(o, d, fr, tmin, tmax)


@njit(**JIT_OPTIONS)
def cone_roots_batch(origins: np.ndarray, dirs: np.ndarray, row: np.ndarray, out_in: np.ndarray,
                     out_out: np.ndarray) -> None:
    """``(out_in[i], out_out[i])`` = :func:`cone_roots` of ray ``i`` on the packed cone ``row``."""
    fr = frame_of_row(row)
    for i in range(out_in.shape[0]):
        o = (origins[i, 0], origins[i, 1], origins[i, 2])
        d = (dirs[i, 0], dirs[i, 1], dirs[i, 2])
        out_in[i], out_out[i] = cone_roots(o, d, fr)
