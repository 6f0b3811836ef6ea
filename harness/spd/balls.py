"""balls — the sphereflake: a sphere with nine spheres of a third its radius on it, each again with nine, on
a beige square floor; three lights. SPD balls.c.

Definition. A node is a sphere (centre c, radius r) and the direction d (unit, pointing away from its parent;
+z for the root) with the ratio q = 1/3. The nine child *offsets* are fixed: three unit vectors (1, 1, 0)/√2,
(1, 0, −1)/√2, (0, 1, −1)/√2 turned by asin(2/√6) about (1, −1, 0)/√2, each set of three turned again by 0°,
120° and 240° about z: six on the equator 60° apart and three at 54.74° elevation. For a node
they are turned from +z onto d (identity when d_z ≥ 0.9999, a half turn about y when d_z ≤ −0.9999, else a
turn by acos(d_z) about (ẑ × d)/|ẑ × d|), scaled by s = r (1 + q) and added to c: child centre c + s·o,
radius r·q, direction (child − c)/s (not renormalised: SPD's next level sees its rounding). Written in
pre-order (parent, then each child's subtree). Root: c = 0, r = 0.5. The floor: z = −0.5, |x|, |y| ≤ 12.

Size factor n = levels of children: Σ_{k=0..n} 9ᵏ spheres + 1 polygon (n = 4: 7 382, SPD's table).
Up is +z (on screen too): the eye at (2.1, 1.3, 1.7) looks down at the flake, the floor below it, as SPD
docs/balls.png shows it (tests/harness/spd/test_spd_orientation).
Range 1..7: 9ⁿ grows tenfold a level; 7 is 5.4 M spheres (≈ 230 MB of NFF).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from harness.spd import arith, nff, preorder

NAME = "balls"
DEFAULT_SIZE = 4
MIN_SIZE = 1
MAX_SIZE = 7
RANGE_NOTE = "9 children a sphere: size 7 is 5.4 M spheres (≈230 MB of NFF)"
SUMMARY = "sphereflake: sum of 9^k (k = 0..size) spheres + 1 floor polygon, 3 lights"

RATIO = 1.0 / 3.0
#: nodes computed at once (:mod:`harness.spd.preorder`): 66 430 at size 5 → 2 blocks, ≈ 30 MB
BLOCK_NODES = 1 << 16
FLOOR = nff.Surface((1.0, 0.75, 0.33), ka=0.2, kd=0.8, ks=0.0, ks_spec=0.0, highlight_deg=0.0, kt=0.0, ior=1.0)
MIRROR = nff.Surface((1.0, 0.9, 0.7), ka=0.0, kd=0.5, ks=0.5, ks_spec=0.5, highlight_deg=37.0, kt=0.0, ior=1.0)


def primitives(size: int) -> int:
    return (9 ** (size + 1) - 1) // 8 + 1


def child_offsets() -> list[list[float]]:
    """The nine child offsets (homogeneous, w = 0) relative to a +z parent, in SPD's order."""
    dist = 1.0 / math.sqrt(2.0)
    trio = [[dist, dist, 0.0, 0.0], [dist, 0.0, -dist, 0.0], [0.0, dist, -dist, 0.0]]
    tilt = arith.axis_rotation(arith.normalized([1.0, -1.0, 0.0]), math.asin(2.0 / math.sqrt(6.0)))
    trio = [arith.transform4(v, tilt) for v in trio]
    out = []
    for k in range(3):
        turn = arith.rotation(2, k * 2.0 * math.pi / 3.0)
        out.extend(arith.transform4(v, turn) for v in trio)
    return out


def _to_direction(dx: np.ndarray, dy: np.ndarray, dz: np.ndarray) -> arith.Matrix:
    """Per node, the matrix taking +z onto (dx, dy, dz) (see the module docstring), as 16 arrays."""
    n = dx.shape[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = arith.normalized(arith.cross([np.zeros(n), np.zeros(n), np.ones(n)], [dx, dy, dz]))
        cos_angle = 0.0 * dx + 0.0 * dy + 1.0 * dz
        # the clip only touches nodes the identity or the half turn takes (|d_z| ≥ 0.9999); acos is the C one
        general = arith.axis_rotation(axis, arith.libm(math.acos, np.clip(cos_angle, -1.0, 1.0)))
    flip = arith.rotation(1, math.pi)
    ident = arith.identity()
    up, down = dz >= 0.9999, dz <= -0.9999
    return [[np.where(up, ident[i][j], np.where(down, flip[i][j], general[i][j])) for j in range(4)]
            for i in range(4)]


def _expander(offsets: list[list[float]]) -> Callable[[preorder.State], preorder.State]:
    def expand(state: preorder.State) -> preorder.State:
        cx, cy, cz, r, dx, dy, dz = state
        m = _to_direction(dx, dy, dz)
        scale = r * (1.0 + RATIO)
        kids = []
        for o in offsets:
            p = arith.transform4(o, m)
            x, y, z = p[0] * scale + cx, p[1] * scale + cy, p[2] * scale + cz
            kids.append((x, y, z, r * RATIO, (x - cx) / scale, (y - cy) / scale, (z - cz) / scale))
        # node-major: node i's nine children together
        return tuple(np.stack([kid[f] for kid in kids], axis=1).ravel() for f in range(7))
    return expand


def _emit(state: preorder.State) -> np.ndarray:
    return np.stack(state[:4], axis=1)


def header() -> str:
    return (nff.background((0.078, 0.361, 0.753))
            + nff.view((2.1, 1.3, 1.7), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 45.0, 0.01, (512, 512))
            + "".join(nff.light(p) for p in ((4.0, 3.0, 2.0), (1.0, -4.0, 4.0), (-3.0, 1.0, 5.0))))


def chunks(size: int) -> Iterator[str]:
    yield header()
    yield FLOOR.nff()
    yield nff.polygon([(12.0, 12.0, -0.5), (-12.0, 12.0, -0.5), (-12.0, -12.0, -0.5), (12.0, -12.0, -0.5)])
    yield MIRROR.nff()
    root = tuple(np.array([v]) for v in (0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 1.0))
    for rows in preorder.blocks(root, _expander(child_offsets()), _emit, 9, size, BLOCK_NODES):
        yield nff.spheres(rows)


def generate(size: int) -> str:
    return "".join(chunks(size))
