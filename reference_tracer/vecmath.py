"""3-vectors as tuples ``(x, y, z)`` of the working float type: small scalar kernels that numba keeps in registers."""

from __future__ import annotations

import math

from numba import njit

from reference_tracer.precision import DEVICE_OPTIONS, lit

Vec = tuple[float, float, float]


@njit(**DEVICE_OPTIONS)
def add(a: Vec, b: Vec) -> Vec:
    """a + b."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(**DEVICE_OPTIONS)
def sub(a: Vec, b: Vec) -> Vec:
    """a − b."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(**DEVICE_OPTIONS)
def scale(a: Vec, s: float) -> Vec:
    """s·a."""
    return (a[0] * s, a[1] * s, a[2] * s)


@njit(**DEVICE_OPTIONS)
def madd(a: Vec, b: Vec, s: float) -> Vec:
    """a + s·b (two roundings per component; no fused multiply-add)."""
    return (a[0] + b[0] * s, a[1] + b[1] * s, a[2] + b[2] * s)


@njit(**DEVICE_OPTIONS)
def dot(a: Vec, b: Vec) -> float:
    """a·b."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(**DEVICE_OPTIONS)
def cross(a: Vec, b: Vec) -> Vec:
    """a × b (right-handed)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**DEVICE_OPTIONS)
def length(a: Vec) -> float:
    """|a|."""
    return math.sqrt(dot(a, a))


@njit(**DEVICE_OPTIONS)
def normalize(a: Vec) -> Vec:
    """a / |a|."""
    inv = lit(1.0, a[0]) / length(a)
    return (a[0] * inv, a[1] * inv, a[2] * inv)


@njit(**DEVICE_OPTIONS)
def neg(a: Vec) -> Vec:
    """−a."""
    return (-a[0], -a[1], -a[2])


@njit(**DEVICE_OPTIONS)
def max_abs(a: Vec) -> float:
    """‖a‖∞ = max(|a_x|, |a_y|, |a_z|)."""
    return max(abs(a[0]), abs(a[1]), abs(a[2]))


@njit(**DEVICE_OPTIONS)
def row(arr, i: int) -> Vec:
    """Row ``i`` of an (N, ≥3) array as a 3-tuple."""
    return (arr[i, 0], arr[i, 1], arr[i, 2])
