"""tree — a branching tree after Aono & Kunii (IEEE CG&A, May 1984) on a green square field, seven lights.
SPD tree.c.

Definition. A branch is the unit segment (0,0,0)–(0,0,1) carried by a 4 × 4 matrix M (row vectors): a cone
from base b = (0,0,0)·M, radius 0.15·s, to apex a = (0,0,1)·M, radius 0.67 × the base radius, and a sphere
of the apex radius at the apex; s is the branch's scale (1 for the trunk, × 0.67 each generation). Its two
children carry Rᵢ·M with Rᵢ = Rx(βᵢ)·Rz(δᵢ)·Sᵢ, Sᵢ a uniform scale by the contraction cᵢ and a translation by
(0, 0, 1) (to the parent's apex): branch 0 β = 40°, δ = 90°, c = 0.65; branch 1 β = 25°, δ = 90° + 140°,
c = 0.70. Written in pre-order (branch: cone, sphere; then child 0's subtree, then child 1's).

Size factor n = generations below the trunk: 2ⁿ⁺¹ − 1 cones and as many spheres + 1 polygon (n = 11:
8 191, SPD's table). Up is +z (on screen too): the eye at (4.5, 0.4, 2) looks at (0, 0, 1.5), the trunk
stands bottom centre on the field, the crown's outline as in SPD docs/tree.png (and not as its mirror:
tests/harness/spd/test_spd_orientation).
Range 1..22: 2²³ − 1 cones and spheres at 22 (≈ 1 GB of NFF).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from harness.spd import arith, nff, preorder

NAME = "tree"
DEFAULT_SIZE = 11
MIN_SIZE = 1
MAX_SIZE = 22
RANGE_NOTE = "2^(size+1) - 1 cones and spheres: 22 is 8.4 M each (≈1 GB of NFF)"
SUMMARY = "Aono-Kunii tree: 2^(size+1)-1 cones and spheres + 1 field polygon, 7 lights"

BRANCHES = ((40.0, 90.0, 0.65), (25.0, 140.0 + 90.0, 0.70))  # (branch angle°, divergence°, contraction)
DIAMETER_RATIO = 0.67
WIDTH_HEIGHT_RATIO = 0.15
#: branches computed at once (17 arrays each): ≈ 5 MB
BLOCK_NODES = 1 << 15

FIELD = nff.Surface((0.2, 0.7, 0.2), ka=0.0, kd=1.0, ks=0.0, ks_spec=0.0, highlight_deg=0.0, kt=0.0, ior=0.0)
BARK = nff.Surface((0.55, 0.4, 0.2), ka=0.0, kd=1.0, ks=0.0, ks_spec=0.0, highlight_deg=0.0, kt=0.0, ior=0.0)
LIGHTS = ((-5.0, 5.0, 50.0), (30.0, -30.0, 30.0), (-40.0, -30.0, 20.0), (10.0, 30.0, 40.0),
          (-30.0, 40.0, 10.0), (50.0, 25.0, 20.0), (-10.0, -60.0, 30.0))


def primitives(size: int) -> int:
    return 2 * (2 ** (size + 1) - 1) + 1


def branch_matrices() -> list[arith.Matrix]:
    out = []
    for angle, divergence, contraction in BRANCHES:
        turn = arith.multiply(arith.rotation(0, angle * math.pi / 180.0),
                              arith.rotation(2, divergence * math.pi / 180.0))
        step = arith.identity()
        step[0][0] = step[1][1] = step[2][2] = contraction
        step[3][2] = 1.0
        out.append(arith.multiply(turn, step))
    return out


def _expander(rs: list[arith.Matrix]) -> Callable[[preorder.State], preorder.State]:
    def expand(state: preorder.State) -> preorder.State:
        *flat, scale = state
        m = [flat[4 * i:4 * i + 4] for i in range(4)]
        kids = [arith.multiply(r, m) for r in rs]
        fields = [np.stack([k[i][j] for k in kids], axis=1).ravel() for i in range(4) for j in range(4)]
        return (*fields, np.repeat(scale * DIAMETER_RATIO, 2))
    return expand


def _emit(state: preorder.State) -> np.ndarray:
    *flat, scale = state
    m = [flat[4 * i:4 * i + 4] for i in range(4)]
    base = arith.transform_point([0.0, 0.0, 0.0], m)
    apex = arith.transform_point([0.0, 0.0, 1.0], m)
    rb = scale * WIDTH_HEIGHT_RATIO
    ra = rb * DIAMETER_RATIO
    return np.stack([*base, rb, *apex, ra, *apex, ra], axis=1)


def header() -> str:
    return (nff.background((0.078, 0.361, 0.753))
            + nff.view((4.5, 0.4, 2.0), (0.0, 0.0, 1.5), (0.0, 0.0, 1.0), 45.0, 1.0, (512, 512))
            + "".join(nff.light(p) for p in LIGHTS))


def chunks(size: int) -> Iterator[str]:
    yield header()
    yield FIELD.nff()
    yield nff.polygon([(50.0, 50.0, 0.0), (-50.0, 50.0, 0.0), (-50.0, -50.0, 0.0), (50.0, -50.0, 0.0)])
    yield BARK.nff()
    ident = arith.identity()
    root = (*(np.array([float(ident[i][j])]) for i in range(4) for j in range(4)), np.array([1.0]))
    for rows in preorder.blocks(root, _expander(branch_matrices()), _emit, 2, size, BLOCK_NODES):
        yield nff.rows_text("c %g %g %g %g %g %g %g %g\ns %g %g %g %g\n", rows)


def generate(size: int) -> str:
    return "".join(chunks(size))
