"""teapot — the Utah teapot (32 bicubic Bézier patches, bottom included) tessellated into smooth triangles,
on a checkerboard meshed to the same degree; two lights. SPD teapot.c; the control points are data
(:mod:`harness.spd.teapot_data`).

Definition. Size factor n: each patch is sampled on an (n + 1) × (n + 1) grid of (s, t) = (a/n, b/n); a
point is P(s, t) = [s³ s² s 1] · M · G · Mᵀ · [t³ t² t 1]ᵀ per coordinate (M the Bézier basis, G the 4 × 4
control coordinates), its normal the unit ∂P/∂t × ∂P/∂s. Each grid cell (a, b) gives two triangles,
(a, b) (a, b+1) (a+1, b+1) and (a+1, b+1) (a+1, b) (a, b), written as patches (vertex + normal) cell by cell,
a outer, b inner, patch by patch. A triangle with two or more vertices on the z axis (|x|, |y| ≤ 10⁻⁴: the
lid's and the bottom's centres) is degenerate and dropped; with one such vertex its normal there is
(0, 0, 1) above z = 1.5 and (0, 0, −1) below. The checkerboard: n × n squares covering |x|, |y| ≤ 4 at
z = 0, first the white ones ((a + b) odd), then the grey ones; all surfaces reflective.

Primitives: 64n² − 8n patches + n² squares for n ≥ 2 (n = 12: 9 264, the SPD table's size, not the program's
default 6); n = 1 drops more (SPD warns "a size of 1 is not supported"; this module writes what SPD writes).
Up is +z; the eye at (4.86, 7.2, 5.4) looks down at the origin: the spout (+x) points to the picture's
left, the handle right, the lid up — as SPD docs/teapot.png shows it (tests/harness/spd/test_spd_orientation).
Range 1..350: 7.9 M triangles at 350 (≈1.5 GB of NFF).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from harness.spd import arith, nff
from harness.spd.teapot_data import PATCHES, VERTICES

NAME = "teapot"
DEFAULT_SIZE = 12
MIN_SIZE = 1
MAX_SIZE = 350
RANGE_NOTE = "64 n^2 triangles: 350 is 7.9 M (≈1.5 GB of NFF); 1 works but SPD calls it unsupported"
SUMMARY = "Utah teapot, 32 Bezier patches: 64n^2-8n smooth triangles + n^2 checker squares, 2 lights"

BEZIER = [[-1.0, 3.0, -3.0, 1.0], [3.0, -6.0, 3.0, 0.0], [-3.0, 3.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]
CUSP = 0.0001
#: triangles computed at once (whole patches)
BLOCK_TRIANGLES = 1 << 16
POT = nff.Surface((1.0, 0.5, 0.1), ka=0.0, kd=0.75, ks=0.25, ks_spec=0.25, highlight_deg=37.0, kt=0.0, ior=0.0)
WHITE = nff.Surface((1.0, 1.0, 1.0), ka=0.0, kd=0.5, ks=0.5, ks_spec=0.5, highlight_deg=30.0, kt=0.0, ior=0.0)
GREY = nff.Surface((0.5, 0.5, 0.5), ka=0.0, kd=0.5, ks=0.5, ks_spec=0.5, highlight_deg=30.0, kt=0.0, ior=0.0)
#: the two triangles of a grid cell, as (Δa, Δb) of their vertices
CELL = (((0, 0), (0, 1), (1, 1)), ((1, 1), (1, 0), (0, 0)))


def primitives(size: int) -> int:
    return 64 * size * size - 8 * size + size * size if size > 1 else len(triangles(PATCHES, 1)[0]) + 1


def _powers(u: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """[u³ u² u 1] and its derivative [3u² 2u 1 0], by SPD's running products."""
    one = np.ones_like(u)
    u2 = u * u
    return [u2 * u, u2, u, one], [u2 * 3.0, u * 2.0, one * 1.0, np.zeros_like(u)]


def _patch_grid(patch: tuple[int, ...], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Points and unit normals (n+1, n+1, 3) of one patch at (s, t) = (a/n, b/n)."""
    basis_t = arith.transpose(BEZIER)
    u = np.arange(n + 1, dtype=np.float64) / float(n)
    s, t = np.meshgrid(u, u, indexing="ij")
    sp, dsp = _powers(s)
    tp, dtp = _powers(t)
    point, sdir, tdir = [], [], []
    for axis in range(3):
        g = [[VERTICES[patch[4 * r + c]][axis] for c in range(4)] for r in range(4)]
        mgm = arith.multiply(arith.multiply(BEZIER, g), basis_t)
        at_s = arith.transform4(sp, mgm)
        point.append(arith.dot4(at_s, tp))
        sdir.append(arith.dot4(arith.transform4(dsp, mgm), tp))
        tdir.append(arith.dot4(at_s, dtp))
    normal = arith.normalized(arith.cross(tdir, sdir))
    return np.stack(point, axis=-1), np.stack(normal, axis=-1)


def triangles(patches: tuple[tuple[int, ...], ...], n: int) -> tuple[np.ndarray, np.ndarray]:
    """The triangles (T, 3, 3) of ``patches`` and their vertex normals, in SPD's order, degenerate ones
    dropped and cusp normals set."""
    verts, norms = [], []
    a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a, b = a.ravel(), b.ravel()
    for patch in patches:
        pts, nrm = _patch_grid(patch, n)
        idx = [[(a + da, b + db) for da, db in tri] for tri in CELL]
        v = np.stack([np.stack([pts[ia, ib] for ia, ib in tri], axis=1) for tri in idx], axis=1)
        w = np.stack([np.stack([nrm[ia, ib] for ia, ib in tri], axis=1) for tri in idx], axis=1)
        verts.append(v.reshape(-1, 3, 3))
        norms.append(w.reshape(-1, 3, 3))
    v, w = np.concatenate(verts), np.concatenate(norms)
    on_axis = (np.abs(v[:, :, 0]) <= CUSP) & (np.abs(v[:, :, 1]) <= CUSP)
    count = on_axis.sum(axis=1)
    keep = count <= 1
    w = w.copy()
    cusp = on_axis & (count == 1)[:, None]
    w[cusp] = np.where((v[cusp][:, 2] > 1.5)[:, None], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0])
    return v[keep], w[keep]


def _square(a: int, b: int, n: int) -> list[tuple[float, float, float]]:
    corners = ((0, 0), (1, 0), (1, 1), (0, 1))
    return [(4.0 * (2.0 * float(a + da) / float(n) - 1.0), 4.0 * (2.0 * float(b + db) / float(n) - 1.0), 0.0)
            for da, db in corners]


def header() -> str:
    return (nff.background((0.078, 0.361, 0.753))
            + nff.view((4.86, 7.2, 5.4), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 45.0, 1.0, (512, 512))
            + nff.light((-3.1, 9.8, 12.1)) + nff.light((11.3, 5.1, 8.8)))


def chunks(size: int) -> Iterator[str]:
    yield header()
    for surface, parity in ((WHITE, 1), (GREY, 0)):
        yield surface.nff()
        yield "".join(nff.polygon(_square(a, b, size)) for a in range(size) for b in range(size)
                      if (a + b) % 2 == parity)
    yield POT.nff()
    step = max(1, BLOCK_TRIANGLES // (2 * size * size))  # whole patches per block
    for first in range(0, len(PATCHES), step):
        yield nff.patches(*triangles(PATCHES[first:first + step], size))


def generate(size: int) -> str:
    return "".join(chunks(size))
