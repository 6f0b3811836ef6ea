"""The local terms of the lecture model and the Whitted ray directions.

    I = I_a ka O_d + Σ_i S_i f_att,i I_p,i [kd O_d (N·L_i) + ks (N·H_i)^n] + kr I_r + kt I_t

* ``N`` is the shading normal (the geometric normal, or a smooth triangle's interpolated one, :mod:`.smooth`),
  flipped to face the incoming ray by its own sign (``N·V > 0`` with ``V = −d``);
* ``H_i = normalize(L_i + V)``; a light with ``N·L_i ≤ 0`` adds nothing; ``N·H`` is clamped at 0;
* ``f_att = min(1, 1/(c1 + c2 d + c3 d²))`` with ``d`` the distance to the light (the ``lecture`` law; the
  other laws of :data:`~.pack.ATTENUATION_LAWS` exist only to emulate an engine's declared approximation);
* the reflected direction is the mirror ``R = d − 2(d·N)N``, untinted;
* the refracted direction follows Snell's law with ``ior`` about the shading normal: entering when the ray
  travels against the geometric normal (``η = 1/ior``), leaving otherwise (``η = ior``); under total internal
  reflection :func:`refract` returns the mirror direction, and the integrator (:mod:`.whitted`) replaces both
  ``kr·I_r`` and ``kt·I_t`` at that hit by ONE mirror ray of weight 1 (``I = local + 1·I_r``; POV-Ray 3.7's
  convention, docs/TEAM.md).
"""

from __future__ import annotations

import math

from numba import njit

from reference_tracer.precision import DEVICE_OPTIONS, lit
from reference_tracer.vecmath import Vec, dot, neg, normalize


@njit(**DEVICE_OPTIONS)
def f_att(c1: float, c2: float, c3: float, law: float, dist: float) -> float:
    """Light attenuation at distance ``d`` by the law's code (:data:`~.pack.ATTENUATION_LAWS`): 0 the lecture
    ``min(1, 1/(c1 + c2·d + c3·d²))``; 1 the same without the clamp; 2 POV-Ray's fade
    ``c1 · 2/(1 + (d/c2)^c3)`` (c1 the colour scale, c2 fade_distance, c3 fade_power)."""
    one = lit(1.0, dist)
    if law == lit(2.0, dist):
        return c1 * lit(2.0, dist) / (one + (dist / c2) ** c3)
    denom = c1 + c2 * dist + c3 * dist * dist
    if denom <= one and law == lit(0.0, dist):
        return one
    return one / denom


@njit(**DEVICE_OPTIONS)
def facing_normal(n_geo: Vec, d: Vec) -> Vec:
    """The shading normal: the geometric normal flipped to face the incoming ray (``N·(−d) > 0``)."""
    if dot(n_geo, d) > lit(0.0, d[0]):
        return neg(n_geo)
    return n_geo


@njit(**DEVICE_OPTIONS)
def specular_term(n: Vec, l_dir: Vec, v: Vec, shininess: float) -> float:
    """Blinn–Phong highlight ``(N·H)^n`` with ``H = normalize(L + V)`` and ``N·H`` clamped at 0."""
    h = normalize((l_dir[0] + v[0], l_dir[1] + v[1], l_dir[2] + v[2]))
    ndh = dot(n, h)
    if ndh <= lit(0.0, ndh):
        return lit(0.0, ndh)
    return ndh**shininess


@njit(**DEVICE_OPTIONS)
def reflect(d: Vec, n: Vec) -> Vec:
    """Mirror direction ``R = d − 2(d·n)·n`` (unit ``d``, ``n``; renormalised)."""
    k = lit(2.0, d[0]) * dot(d, n)
    return normalize((d[0] - k * n[0], d[1] - k * n[1], d[2] - k * n[2]))


@njit(**DEVICE_OPTIONS)
def refract(d: Vec, n_geo: Vec, n_s: Vec, ior: float) -> tuple[Vec, bool]:
    """Snell refraction of unit ``d`` at a surface with geometric normal ``n_geo``, shading normal ``n_s``
    (``n_geo`` itself on a flat surface; README "Smooth patches") and index ``ior``.

    The geometric normal decides entering (``d·n_geo < 0``: ``η = 1/ior``) or leaving (``η = ior``); the
    direction and the TIR test use ``N = n_s`` turned against ``d`` (``N = −n_s`` when ``d·n_s ≥ 0``), as
    POV-Ray 3.7's ComputeRefraction uses its (interpolated) normal. With ``cos θ_i = −d·N`` and
    ``k = 1 − η²(1 − cos² θ_i)``: ``T = η d + (η cos θ_i − √k) N``. ``k < 0`` is total internal reflection:
    returns ``(reflect(d, N), True)``. On a flat surface (``n_s = n_geo``) this is the former
    ``refract(d, n_geo, ior)`` operation for operation.
    """
    one = lit(1.0, ior)
    c = dot(d, n_geo)
    eta = one / ior if c < lit(0.0, c) else ior
    cs = dot(d, n_s)
    if cs < lit(0.0, cs):
        n = n_s
        cosi = -cs
    else:
        n = neg(n_s)
        cosi = cs
    k = one - eta * eta * (one - cosi * cosi)
    if k < lit(0.0, k):
        return reflect(d, n), True
    a = eta * cosi - math.sqrt(k)
    return normalize((eta * d[0] + a * n[0], eta * d[1] + a * n[1], eta * d[2] + a * n[2])), False
