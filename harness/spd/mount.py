"""mount — a fractal mountain (Carpenter's midpoint displacement, extended to a square grid) with a pyramid of
four glass spheres in front of it, after Peter Watterberg's composition. SPD mount.c, with its *original* hash
(the one the 1987 table was made with; SPD's JENKINS_HASH alternative is not this database).

Definition. Size factor n; the grid has N = 2ⁿ cells a side over x, y ∈ [−1, 1], corner heights 0.
A square (lower-left cell (i, j), width w cells, corner heights ll lr ur ul) with w > 1 gets five new heights,
each the mean of its neighbours plus ``rise · gauss(21 + hash(a, b))`` at grid point (a, b):
lower (i+w/2, j), right (i+w, j+w/2), upper (i+w/2, j+w), left (i, j+w/2) from the two corners of that edge,
middle (i+w/2, j+w/2) = mean of four + 1.4142136 · rise · gauss; rise = (w/2 · 2/N) · roughness, roughness
= √(r² − 1), r = 2 / 2^(1/(D − 1)), fractal dimension D = 2.2. Then it recurses into LL, LR, UR, UL. A
square of width 1 is written as two triangles, corners (0 1 2) and (2 3 0) counter-clockwise from LL.

hash(a, b) = ((a ≪ (23 − n)) + (b ≪ (15 − n)) + (a ≪ (7 − n))) mod 2¹⁶ — SPD's "old, buggy" hash (it repeats:
the mountain shows patterns at low sizes). gauss(seed) is SPD's portable Numerical-Recipes-style polar
method on the linear congruential generator x' = (28411 + 8121·x) mod 134456: draw pairs from the seed until
v1² + v2² < 1 (v = 2x/134456 − 1), return v1·√(−2 ln r / r). Bit-exact: the same double operations, the C
library's log; every seed (21 … 65556) is tabulated once.

Range 1..7: the hash shifts by 7 − n bits, negative for n ≥ 8 — undefined behaviour in C (x86-64 masks the
count; another compiler gives another mountain), so the original defines no mountain there.
Primitives: 2·4ⁿ triangles + 4 spheres (n = 6: 8 196, SPD's table). Up is +z (the view's up); the eye at
(−1.6, 1.6, 1.7) looks at the origin; the spheres stand at (−0.8, 0.8), between the eye and the mountain,
projected into the upper middle of the picture: the top one highest, the other three below it (centre, left,
right) — as SPD docs/mount.png shows them (tests/harness/spd/test_spd_orientation).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import lru_cache

from harness.spd import arith, nff

NAME = "mount"
DEFAULT_SIZE = 6
MIN_SIZE = 1
MAX_SIZE = 7
RANGE_NOTE = "the original hash shifts by (7 - size) bits: negative, undefined in C, from size 8"
SUMMARY = "fractal mountain (SPD's original hash) and 4 glass spheres: 2*4^size triangles + 4 spheres, 1 light"

FRACTAL_DIMENSION = 2.2
MOUNTAIN_NO = 21
CORNER = -1.0
WIDTH = 2.0

# the pseudo-random generator (Numerical Recipes' portable LCG constants, as SPD uses them)
_M, _A, _C = 134456, 8121, 28411

GLASS = nff.Surface((1.0, 1.0, 1.0), ka=0.0, kd=0.1, ks=0.1, ks_spec=0.4, highlight_deg=6.7, kt=0.9, ior=1.5)
ROCK = nff.Surface((0.5, 0.45, 0.35), ka=0.0, kd=1.0, ks=0.0, ks_spec=0.0, highlight_deg=0.0, kt=0.0, ior=0.0)


def primitives(size: int) -> int:
    return 2 * 4 ** size + 4


def spd_hash(a: int, b: int, size: int) -> int:
    """SPD's original grid hash (defined for size ≤ 7)."""
    return ((a << (23 - size)) + (b << (15 - size)) + (a << (7 - size))) & 0xFFFF


def gauss(seed: int) -> float:
    """SPD's Gaussian deviate for ``seed`` (see the module docstring)."""
    x2 = seed
    while True:
        x1 = (_C + x2 * _A) % _M
        x2 = (_C + x1 * _A) % _M
        v1 = x1 * 2.0 * 1.0 / _M - 1.0
        v2 = x2 * 2.0 * 1.0 / _M - 1.0
        r = v1 * v1 + v2 * v2
        if r < 1.0:
            return v1 * math.sqrt(-2.0 * math.log(r) / r)


@lru_cache(maxsize=1)
def _gauss_table() -> tuple[float, ...]:
    return tuple(gauss(MOUNTAIN_NO + h) for h in range(1 << 16))


def roughness() -> float:
    ratio = 2.0 / math.exp(math.log(2.0) / (FRACTAL_DIMENSION - 1.0))
    return math.sqrt(ratio * ratio - 1.0)


def sphere_pyramid(center: tuple[float, float, float], radius: float) -> list[tuple[float, float, float]]:
    """Four touching spheres: one above ``center`` by r·√(3/2), three around it, the top one's offset turned
    by acos(−1/3) about (1, 1, 0)/√2 and then by 0°, 120°, 240° about z."""
    axis = arith.normalized([1.0, 1.0, 0.0])
    pt = [0.0, 0.0, radius * math.sqrt(3.0 / 2.0)]
    out = [(center[0] + pt[0], center[1] + pt[1], center[2] + pt[2])]
    tilted = arith.transform_vector(pt, arith.axis_rotation(axis, math.acos(-1.0 / 3.0)))
    for i in range(3):
        p = arith.transform_vector(tilted, arith.rotation(2, i * 2.0 * math.pi / 3.0))
        out.append((p[0] + center[0], p[1] + center[1], p[2] + center[2]))
    return out


def header() -> str:
    return (nff.background((0.078, 0.361, 0.753))
            + nff.view((-1.6, 1.6, 1.7), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 45.0, 0.01, (512, 512))
            + nff.light((-100.0, -100.0, 100.0)))


def _mountain(size: int) -> Iterator[str]:
    n_pts = 1 << size
    fn = float(n_pts)
    rough = roughness()
    table = _gauss_table()
    out: list[str] = []

    # a leaf's triangles are written directly: their xy extent (2/N) keeps them far from nff.polygon's 1e-6 removal
    def grow(width: int, x: int, y: int, ll: float, lr: float, ur: float, ul: float) -> None:
        if width == 1:
            lx = CORNER + x * WIDTH / fn
            rx = CORNER + (x + 1) * WIDTH / fn
            ly = CORNER + y * WIDTH / fn
            uy = CORNER + (y + 1) * WIDTH / fn
            out.append("p 3\n%g %g %g\n%g %g %g\n%g %g %g\np 3\n%g %g %g\n%g %g %g\n%g %g %g\n" % (
                lx, ly, ll, rx, ly, lr, rx, uy, ur, rx, uy, ur, lx, uy, ul, lx, ly, ll))
            return
        h = width >> 1
        rise = h * WIDTH / fn * rough
        lower = (ll + lr) / 2.0 + rise * table[spd_hash(x + h, y, size)]
        right = (lr + ur) / 2.0 + rise * table[spd_hash(x + width, y + h, size)]
        upper = (ur + ul) / 2.0 + rise * table[spd_hash(x + h, y + width, size)]
        left = (ul + ll) / 2.0 + rise * table[spd_hash(x, y + h, size)]
        middle = (ll + lr + ur + ul) / 4.0 + 1.4142136 * rise * table[spd_hash(x + h, y + h, size)]
        grow(h, x, y, ll, lower, middle, left)
        grow(h, x + h, y, lower, lr, right, middle)
        grow(h, x + h, y + h, middle, right, ur, upper)
        grow(h, x, y + h, left, middle, upper, ul)

    grow(n_pts, 0, 0, 0.0, 0.0, 0.0, 0.0)
    yield "".join(out)


def chunks(size: int) -> Iterator[str]:
    yield header()
    yield GLASS.nff()
    yield "".join(nff.sphere(c, 0.17) for c in sphere_pyramid((-0.8, 0.8, 1.0), 0.17))
    yield ROCK.nff()
    yield from _mountain(size)


def generate(size: int) -> str:
    return "".join(chunks(size))
