"""rings — objects of six pentagonal rings (each ring five cylinders joined by five spheres) through the
edge midpoints of a dodecahedron, stacked in a pyramid seen from its point, with a white wall behind for the
shadows; three lights. SPD rings.c.

Definition. The 30 ring points: a pentagon in the xy plane, radius 1/(1 + ρ) (ρ = 0.07412, the cylinder and
sphere radius), points at 2πv/5 from +x; five more pentagons, each that one turned about x by
2·acos(cos(π/3)/sin(π/5)) (twice the dodecahedron's face-to-face half angle) and then about z by
π(2(p − 1) + 1)/5, p = 1..5. Ring r is points 5r..5r+4; element e of a ring is the cylinder from point e to
the ring's previous point (e − 1, wrapping to e + 4 at the ring's start) and a sphere at point e, the ring's
colour (red, green, blue, cyan, magenta, yellow) written at its start. Objects: layer d = 0..n−1 at
y = (d + 1)/sin(π/8), a (d + 1) × (d + 1) grid at x, z = 2i − d (z outer, x inner loop). The wall: the plane
y = (n + 1)/sin(π/8), wide enough for the 45° view + 1 %.

Primitives per object 30 cylinders + 30 spheres: 5n(n + 1)(2n + 1)·2 + 1 (n = 7: 8 401, SPD's table).
Up is +z; the eye at (−1, −1/sin(π/8), 0.5) looks along +y into the pyramid, which sits right of and below
the picture's centre, as in SPD docs/rings.png (tests/harness/spd/test_spd_orientation).
Range 1..75: 8.6 M primitives at 75 (≈ 700 MB of NFF).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from harness.spd import arith, nff

NAME = "rings"
DEFAULT_SIZE = 7
MIN_SIZE = 1
MAX_SIZE = 75
RANGE_NOTE = "10 n(n+1)(2n+1) cylinders and spheres: 75 is 8.6 M (≈700 MB of NFF)"
SUMMARY = "pyramid of dodecahedral ring objects: 5n(n+1)(2n+1) cylinders and as many spheres + 1 wall, 3 lights"

RADIUS = 0.07412
SPREAD_OUT = 1.0
#: objects formatted at once (30 cylinders + 30 spheres each)
BLOCK_OBJECTS = 256
COLORS = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 1.0), (1.0, 0.0, 1.0), (1.0, 1.0, 0.0))
WALL = nff.Surface((1.0, 1.0, 1.0), ka=0.0, kd=1.0, ks=0.0, ks_spec=0.0, highlight_deg=0.0, kt=0.0, ior=0.0)


def ring_surface(r: int) -> nff.Surface:
    return nff.Surface(COLORS[r], ka=0.0, kd=0.5, ks=0.2, ks_spec=0.3, highlight_deg=37.0, kt=0.0, ior=0.0)


def primitives(size: int) -> int:
    return 10 * size * (size + 1) * (2 * size + 1) + 1


def ring_points(minor_radius: float = RADIUS) -> list[list[float]]:
    scale = 1.0 / (1.0 + minor_radius)
    pts = [[scale * math.cos(v * 2.0 * math.pi / 5.0), scale * math.sin(v * 2.0 * math.pi / 5.0), 0.0]
           for v in range(5)]
    tilt = arith.rotation(0, 2.0 * math.acos(math.cos(math.pi / 3.0) / math.sin(math.pi / 5.0)))
    for p in range(1, 6):
        turn = arith.rotation(2, math.pi * (2.0 * (p - 1) + 1.0) / 5.0)
        pts.extend(arith.transform_point(arith.transform_point(pts[v], tilt), turn) for v in range(5))
    return pts


def spread() -> tuple[float, float, float]:
    """(the eye's distance 1/sin(π/8), layer step in y, step in x and z)."""
    s = 1.0 / math.sin(math.pi / 8.0)
    if SPREAD_OUT <= s:
        return s, s / SPREAD_OUT, 1.0
    return s, 1.0, SPREAD_OUT / s


def header(size: int) -> str:
    s, y_diff, _ = spread()
    eye = (-1.0, -s, 0.5)
    wy = y_diff * (size + 1)
    wx = 1.01 * (wy - eye[1]) * math.tan(math.pi / 8.0)
    wall = [(wx + eye[0], wy, wx + eye[2]), (-wx + eye[0], wy, wx + eye[2]),
            (-wx + eye[0], wy, -wx + eye[2]), (wx + eye[0], wy, -wx + eye[2])]
    return (nff.background((0.078, 0.361, 0.753))
            + nff.view(eye, (eye[0], eye[1] + 1.0, eye[2]), (0.0, 0.0, 1.0), 45.0, 1.0, (512, 512))
            + "".join(nff.light(p) for p in ((3.0, -s, 3.0), (-4.0, -s, 1.0), (2.0, -s, -4.0)))
            + WALL.nff() + nff.polygon(wall))


def _object_template() -> str:
    element = "c %g %g %g %g %g %g %g %g\ns %g %g %g %g\n"
    return "".join(ring_surface(r).nff().replace("%", "%%") + element * 5 for r in range(6))


def chunks(size: int) -> Iterator[str]:
    yield header(size)
    _, y_diff, xz_diff = spread()
    pts = np.array(ring_points())  # (30, 3)
    prev = np.array([e + 4 if e % 5 == 0 else e - 1 for e in range(30)])
    template = _object_template()
    for d in range(size):
        grid = np.array([(xz_diff * float(2 * i - d), y_diff * float(d + 1), xz_diff * float(2 * k - d))
                         for k in range(d + 1) for i in range(d + 1)])  # (objects, 3): x, y, z
        base = pts[None, :, :] + grid[:, None, :]
        apex = pts[prev][None, :, :] + grid[:, None, :]
        r = np.full(base.shape[:2] + (1,), RADIUS)
        rows = np.concatenate([base, r, apex, r, base, r], axis=2)  # (objects, 30, 12)
        for start in range(0, rows.shape[0], BLOCK_OBJECTS):
            yield nff.rows_text(template, rows[start:start + BLOCK_OBJECTS].reshape(-1, 30 * 12))


def generate(size: int) -> str:
    return "".join(chunks(size))
