"""gears — a cube of meshed gears above a reflective square, some of them transmitters; five lights.
SPD gears.c. Each gear face is one concave polygon of 144 vertices (4 per tooth, 36 teeth): the test of a
polygon inside/outside routine.

Definition. Size factor n: n × n × n gears, outer radius R = 1 / (n − (n − 1)·0.1/2), centres
(−1 + R + i·R·1.9, −1 + R + j·R·1.9, 1 − k/n) for i, j, k < n (x fastest, then y, then z), thickness
t = min(0.1, 1/(2n)), turned by π/36 when i + j + k is odd (so neighbours mesh). A tooth at angle θ (tooth
angle τ = 2π/36) has the points: outer radius 0.995·R at θ − 0.19τ and θ + 0.19τ, inner radius 0.9·R at
θ + 0.3τ and θ + 0.7τ (each (r, 0, z) turned about z). The top face (z = centre) takes θ = offset + 2πm/36,
m = 0..35, counter-clockwise from above; then one rectangle per edge of it down to z − t (p, p − t, q − t, q
for consecutive points p, q); the bottom face (z − t) takes θ = offset − 2πm/36 with τ negated — the mirror
order, counter-clockwise from below. Colour: rgb = 0.01 + frac((3i+2j+k+1)·5/7), 0.01 + frac((3j+2k+i+1)·3/7),
0.01 + frac((3k+2i+j+1)·2/7), divided by its largest; a gear with (4i + 2j + k) mod 5 = 0 is a transmitter
(kd 0.2, kt 0.8, ior 1.1, ks 0), the others diffuse. The ground: z = 0, |x|, |y| ≤ 2, reflective (ks 0.6).

Primitives: n³ · (2 + 144) polygons + 1 (n = 4: 9 345, SPD's table). Up is +z; the eye at (−1.1, −2.1, 2.6)
looks down at the gears; the top layer's one white gear projects to (0.13, 0.10) of the screen, where SPD
docs/gears.png has its white pixels (tests/harness/spd/test_spd_orientation).
Range 1..40: 40³ · 146 = 9.3 M polygons (≈1 GB of NFF).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from harness.spd import arith, nff

NAME = "gears"
DEFAULT_SIZE = 4
MIN_SIZE = 1
MAX_SIZE = 40
RANGE_NOTE = "size^3 gears of 146 polygons: 40 is 9.3 M polygons (≈1 GB of NFF)"
SUMMARY = "meshed gears, some transmitting: 146*size^3 polygons + 1 ground, 5 lights"

TEETH = 36
OUTER_EDGE_RATIO = 0.995
INNER_EDGE_RATIO = 0.9
EDGE_DIFF = 1.0 - INNER_EDGE_RATIO
DEPTH_RATIO = 0.1
#: (fraction of the tooth angle, radius: 0 outer / 1 inner) of a tooth's four points
TOOTH = ((-0.19, 0), (0.19, 0), (0.3, 1), (0.7, 1))

GROUND = nff.Surface((1.0, 0.85, 0.7), ka=0.0, kd=0.3, ks=0.6, ks_spec=0.3, highlight_deg=37.0, kt=0.0, ior=0.0)
LIGHTS = ((2.0, 4.0, 4.0), (-2.0, 4.0, 3.0), (2.0, -2.5, 2.5), (-1.0, -4.0, 2.0), (-1.111, -2.121, 2.626))


def primitives(size: int) -> int:
    return size ** 3 * (2 + 4 * TEETH) + 1


def _frac(x: float) -> float:
    return x - int(x)


def gear_surface(i: int, j: int, k: int) -> nff.Surface:
    rgb = [0.01 + _frac((i * 3 + j * 2 + k + 1) * 5.0 / 7.0),
           0.01 + _frac((j * 3 + k * 2 + i + 1) * 3.0 / 7.0),
           0.01 + _frac((k * 3 + i * 2 + j + 1) * 2.0 / 7.0)]
    top = max(max(rgb[0], rgb[1]), rgb[2])
    color = (rgb[0] / top, rgb[1] / top, rgb[2] / top)
    if (i * 4 + j * 2 + k) % 5 == 0:
        return nff.Surface(color, ka=0.0, kd=0.2, ks=0.0, ks_spec=0.0, highlight_deg=0.0, kt=0.8, ior=1.1)
    return nff.Surface(color, ka=0.0, kd=1.0, ks=0.0, ks_spec=0.0, highlight_deg=0.0, kt=0.0, ior=0.0)


def _face(center: list[float], offset: float, outer: float, inner: float, z: float, sign: float) -> np.ndarray:
    """The 144 points (144, 3) of a face at height ``z`` (relative), θ stepping by ``sign``·2π/36."""
    tooth = 2.0 * math.pi / TEETH
    t = sign * tooth
    pts = np.empty((TEETH * 4, 3))
    for m in range(TEETH):
        step = 2.0 * math.pi * m / TEETH
        theta = offset + step if sign > 0 else offset - step
        for q, (frac, which) in enumerate(TOOTH):
            rot = arith.rotation(2, theta + frac * t)
            p = arith.transform_vector([outer if which == 0 else inner, 0.0, z], rot)
            pts[m * 4 + q] = (p[0] + center[0], p[1] + center[1], p[2] + center[2])
    return pts


def gear(center: list[float], offset: float, outer: float, inner: float, thickness: float) -> str:
    top = _face(center, offset, outer, inner, 0.0, 1.0)
    out = [nff.polygon(top.tolist())]
    nxt = np.roll(top, -1, axis=0)
    lower, nxt_lower = top.copy(), nxt.copy()
    lower[:, 2] -= thickness
    nxt_lower[:, 2] -= thickness
    # the side rectangles skip nff.polygon's vertex removal: their edges are ≥ min(t, tooth spacing) ≫ 1e-6
    sides = np.stack([top, lower, nxt_lower, nxt], axis=1)  # (144, 4, 3)
    out.append(nff.rows_text("p 4\n" + "%g %g %g\n" * 4, sides.reshape(-1, 12)))
    out.append(nff.polygon(_face(center, offset, outer, inner, -thickness, -1.0).tolist()))
    return "".join(out)


def header() -> str:
    return (nff.background((0.078, 0.361, 0.753))
            + nff.view((-1.1, -2.1, 2.6), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 45.0, 1.0, (512, 512))
            + "".join(nff.light(p) for p in LIGHTS))


def chunks(size: int) -> Iterator[str]:
    yield header()
    yield GROUND.nff()
    yield nff.polygon([(2.0, 2.0, 0.0), (-2.0, 2.0, 0.0), (-2.0, -2.0, 0.0), (2.0, -2.0, 0.0)])
    radius = 1.0 / (float(size) - float(size - 1) * EDGE_DIFF / 2.0)
    zero = [-1.0 + radius, -1.0 + radius, 1.0]
    step = [radius * (2.0 - EDGE_DIFF), radius * (2.0 - EDGE_DIFF), -1.0 / float(size)]
    thickness = min(DEPTH_RATIO, 1.0 / (2.0 * float(size)))
    for k in range(size):
        cz = zero[2] + float(k) * step[2]
        for j in range(size):
            cy = zero[1] + float(j) * step[1]
            for i in range(size):
                cx = zero[0] + float(i) * step[0]
                yield gear_surface(i, j, k).nff()
                angle = math.pi * float((i + j + k) % 2) / float(TEETH)
                yield gear([cx, cy, cz], angle, OUTER_EDGE_RATIO * radius, (1.0 - EDGE_DIFF) * radius, thickness)


def generate(size: int) -> str:
    return "".join(chunks(size))
