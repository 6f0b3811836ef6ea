"""tetra — a recursive tetrahedral pyramid (Sierpiński tetrahedron), after the scene Glassner (IEEE CG&A,
October 1984) and Kay & Kajiya (SIGGRAPH '86) timed; visualised first by Mandelbrot and Norton. SPD tetra.c.

Definition: a tetrahedron is four alternate corners of a cube, centre c, half-width w: c + w·(dx, dy, dz)
with dx·dy·dz = +1, taken in the order (−,−,+), (−,+,−), (+,−,−), (+,+,+). Size factor n: at n = 1 the
tetrahedron (c = 0, w = 1) is written as 4 triangles; at n > 1 it is replaced by the four tetrahedra of
size n − 1 with centres c + (w/2)·d (d the four corners, same order) and half-width w/2, depth first.
Faces of a leaf, corners 0..3: (0 1 2), (3 2 1), (2 3 0), (1 0 3) — counter-clockwise seen from outside.
All coordinates are dyadic rationals: every sum is exact, so the vectorised levels equal the recursion.

Primitives: 4ⁿ triangles (n = 6: 4 096, SPD's table). One red diffuse surface, one light, 81 % background.
Orientation: the view's up is (−1, −1, 1) (a tilted world), the eye below (z < 0): projected, corner
(−1, −1, +1) is the apex at the top of the picture, (−1, +1, −1) the lower left, (+1, −1, −1) the bottom
front, (+1, +1, +1) the lower right — as SPD docs/tetra.png shows it (tests/harness/spd/test_spd_orientation).
Range 1..12: 4¹² = 16.8 M triangles (≈ 1.2 GB of NFF) is where SPD's "size factor" stops being a scene.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from harness.spd import nff

NAME = "tetra"
DEFAULT_SIZE = 6
MIN_SIZE = 1
MAX_SIZE = 12
RANGE_NOTE = "4^size triangles: 12 is 16.8 M (≈1.2 GB of NFF)"
SUMMARY = "recursive tetrahedral pyramid: 4^size triangles, 1 light"

CORNERS = np.array([(-1, -1, 1), (-1, 1, -1), (1, -1, -1), (1, 1, 1)], dtype=np.float64)
FACES = ((0, 1, 2), (3, 2, 1), (2, 3, 0), (1, 0, 3))
#: leaves vectorised at once (4 triangles each): ≈ 10 MB of arrays
BLOCK_LEAVES = 1 << 15

SURFACE = nff.Surface((1.0, 0.2, 0.2), ka=0.0, kd=1.0, ks=0.0, ks_spec=0.0, highlight_deg=0.0, kt=0.0, ior=0.0)


def primitives(size: int) -> int:
    return 4 ** size


def header() -> str:
    return (nff.background((0.078, 0.361, 0.753))
            + nff.view((1.022846, -3.177154, -2.174512), (-0.004103, -0.004103, 0.216539),
                       (-0.816497, -0.816497, 0.816497), 45.0, 1.0, (512, 512))
            + nff.light((2.0, -18.0, -5.0))
            + SURFACE.nff())


def _expand(centers: np.ndarray, half: float) -> np.ndarray:
    """Children (4 per centre, node-major) of tetrahedra with half-width ``half``: c + (d·half)/2."""
    offsets = CORNERS * half / 2.0
    return (centers[:, None, :] + offsets[None, :, :]).reshape(-1, 3)


def _leaf_triangles(centers: np.ndarray, half: float) -> np.ndarray:
    corners = centers[:, None, :] + CORNERS[None, :, :] * half  # (n, 4, 3)
    return corners[:, FACES, :].reshape(-1, 3, 3)  # (n·4, 3, 3), faces in order per leaf


def chunks(size: int) -> Iterator[str]:
    yield header()
    levels = size - 1  # subdivisions between the root and the leaves
    block_levels = 0
    while block_levels < levels and 4 ** (block_levels + 1) <= BLOCK_LEAVES:
        block_levels += 1
    top_levels = levels - block_levels
    tops = np.zeros((1, 3))
    half = 1.0
    for _ in range(top_levels):
        tops = _expand(tops, half)
        half /= 2.0
    for top in tops:
        centers, h = top[None, :], half
        for _ in range(block_levels):
            centers = _expand(centers, h)
            h /= 2.0
        yield nff.triangles(_leaf_triangles(centers, h))


def generate(size: int) -> str:
    return "".join(chunks(size))
