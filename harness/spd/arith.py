"""SPD's double-precision arithmetic, reproduced operation for operation (the C types are all ``double``:
def.h's COORD3/COORD4/MATRIX, so Python floats and numpy float64 round exactly as the originals do).

Conventions of SPD's vector library (libvec.c), written here from its definitions:
- a matrix is 4 × 4, row-major, applied to *row* vectors: ``p' = p · M`` (translation in row 3);
- every sum runs left to right, term by term (``((a·b + c·d) + e·f) + g·h``), zero terms included — a zero
  product can be −0 and decides the sign of a zero sum, which ``%g`` prints;
- rotations: about a principal axis with ``M[1][2] = sin`` for X, ``M[2][0] = sin`` for Y, ``M[0][1] = sin``
  for Z (a rotation of +angle turns Y toward Z, Z toward X, X toward Y); about a unit axis with the
  Rodrigues form whose row i is ``a_i a_j (1 − cos) ± a_k sin`` (see :func:`axis_rotation`).

Every function works on Python floats and, elementwise, on numpy arrays (a matrix is then 16 arrays), so a
database vectorises a level of its recursion without changing one rounding. Transcendentals go through
:func:`libm`: the C library's functions (Python's ``math``), never numpy's own SIMD kernels, which may differ
in the last bit from the ``cos``/``sin``/``acos`` the originals called.

No FMA: the originals are built for plain x86-64 (SSE2, no contraction), so ``a*b + c`` rounds twice there
and in numpy alike.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

Num = Any  # a float or a float64 ndarray (elementwise)
Matrix = list[list[Num]]
Vec = list[Num]


def libm(fn: Callable[[float], float], x: Num) -> Num:
    """``fn`` (a ``math`` function) on a float, or elementwise on an array, with the C library's rounding."""
    if isinstance(x, np.ndarray):
        return np.array([fn(v) for v in x.ravel().tolist()], dtype=np.float64).reshape(x.shape)
    return fn(x)


def zero() -> Matrix:
    return [[0.0] * 4 for _ in range(4)]


def identity() -> Matrix:
    m = zero()
    for i in range(4):
        m[i][i] = 1.0
    return m


def rotation(axis: int, angle: Num) -> Matrix:
    """Rotation about principal axis 0 (X), 1 (Y) or 2 (Z) by ``angle`` radians (libvec's signs)."""
    c, s = libm(math.cos, angle), libm(math.sin, angle)
    m = zero()
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[axis][axis] = 1.0
    m[i][i] = c
    m[j][j] = c
    m[i][j] = s
    m[j][i] = -s
    m[3][3] = 1.0
    return m


def axis_rotation(a: Vec, angle: Num) -> Matrix:
    """Rotation by ``angle`` about the unit vector ``a``: diagonal ``a_i² + (1 − a_i²) cos``, off-diagonal
    ``(a_i a_j)(1 − cos) ± a_k sin`` with + on (0,1), (1,2), (2,0) and − on their transposes."""
    c, s = libm(math.cos, angle), libm(math.sin, angle)
    omc = 1.0 - c
    x, y, z = a[0], a[1], a[2]
    return [
        [x * x + (1.0 - x * x) * c, x * y * omc + z * s, x * z * omc - y * s, 0.0],
        [x * y * omc - z * s, y * y + (1.0 - y * y) * c, y * z * omc + x * s, 0.0],
        [x * z * omc + y * s, y * z * omc - x * s, z * z + (1.0 - z * z) * c, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]


def multiply(a: Matrix, b: Matrix) -> Matrix:
    """``a · b``, each entry ``((a_i0 b_0j + a_i1 b_1j) + a_i2 b_2j) + a_i3 b_3j``."""
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] + a[i][3] * b[3][j]
             for j in range(4)] for i in range(4)]


def transpose(m: Matrix) -> Matrix:
    return [[m[j][i] for j in range(4)] for i in range(4)]


def transform4(v: Vec, m: Matrix) -> Vec:
    """Homogeneous row vector (x y z w) · M, all four columns."""
    return [v[0] * m[0][j] + v[1] * m[1][j] + v[2] * m[2][j] + v[3] * m[3][j] for j in range(4)]


def transform_point(v: Vec, m: Matrix) -> Vec:
    """(x y z 1) · M, xyz only (the translation row added last)."""
    return [v[0] * m[0][j] + v[1] * m[1][j] + v[2] * m[2][j] + m[3][j] for j in range(3)]


def transform_vector(v: Vec, m: Matrix) -> Vec:
    """(x y z 0) · M without the w terms: xyz only."""
    return [v[0] * m[0][j] + v[1] * m[1][j] + v[2] * m[2][j] for j in range(3)]


def dot(a: Vec, b: Vec) -> Num:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def dot4(a: Vec, b: Vec) -> Num:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]


def cross(a: Vec, b: Vec) -> Vec:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def normalized(v: Vec) -> Vec:
    """v / |v| component by component, |v| = sqrt of :func:`dot`; a zero vector is returned unchanged."""
    sq = dot(v, v)
    d = np.sqrt(sq) if isinstance(sq, np.ndarray) else math.sqrt(sq)  # sqrt is exactly rounded in both
    if isinstance(d, np.ndarray):
        safe = np.where(d > 0.0, d, 1.0)
        return [np.where(d > 0.0, c / safe, c) for c in v[:3]]
    if d > 0.0:
        return [v[0] / d, v[1] / d, v[2] / d]
    return list(v[:3])
