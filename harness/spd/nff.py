"""How SPD's library prints each entity in NFF (read from its output code, lib*.c of the SPD repository).

Every number is C's ``%g`` (6 significant digits, shortest of fixed/exponent form); Python's ``%g`` is the same
correctly rounded conversion, ties to even included (checked against glibc's printf on 2^-k values and on
±0), so a Python float prints exactly as the C double it equals. The layout, one entity after another:

    b R G B                               background (SPD prints it *before* the view)
    v / from X Y Z / at X Y Z / up X Y Z / angle A / hither H / resolution W H      (seven lines)
    l X Y Z                               a light: position only (SPD never writes the optional colour)
    f R G B Kd Ks Shine T ior             a surface; Shine = ln ½ / ln cos(angle) (see :class:`Surface`)
    c Bx By Bz Br Ax Ay Az Ar             cone/cylinder on ONE line (NFF.TXT draws it on three; SPD's
                                          library writes one, and the fixtures are what it writes)
    s X Y Z R                             sphere
    p N / N lines "X Y Z"                 polygon, after SPD's removal of adjacent vertices < 1e-6 apart
    pp 3 / 3 lines "X Y Z Nx Ny Nz"       polygonal patch (SPD's are all triangles)

The block writers (``spheres``, ``cones``, ``triangles``, ``patches``) format many rows in one ``%``
operation on a repeated template — C speed, ≈0.1 µs a number — which is what keeps tetra at size 10
(9.4 M numbers) to seconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: SPD's lib_output_polygon drops a vertex closer than this to the next one (EPSILON2 of def.h, non-Mac).
DUPLICATE_VERTEX_DISTANCE = 1.0e-6

#: Rows per ``%`` operation of the block writers: ~1–4 MB of text, so memory stays flat at any size.
BLOCK_ROWS = 1 << 15

Vec = Sequence[float]


def g(x: float) -> str:
    """One number as C's ``%g``."""
    return "%g" % x


@dataclass(frozen=True)
class Surface:
    """SPD's surface (lib_output_color's arguments): ``color``, ambient ``ka``, diffuse ``kd``, reflected
    ``ks``, highlight strength ``ks_spec``, ``highlight_deg`` (the half angle where the Phong highlight falls
    to 50 %), transmitted ``kt``, index of refraction ``ior``. NFF carries ``kd ks shine kt ior``: ka and
    ks_spec are not written; shine = ln ½ / ln cos(angle), 100000 for angle ≤ 0, 1 for angle ≥ 90°."""

    color: tuple[float, float, float]
    ka: float
    kd: float
    ks: float
    ks_spec: float
    highlight_deg: float
    kt: float
    ior: float

    @property
    def shine(self) -> float:
        angle = math.pi * self.highlight_deg / 180.0
        if angle <= 0.0:
            return 100000.0
        if angle >= math.pi / 2.0:
            return 1.0
        return math.log(0.5) / math.log(math.cos(angle))

    def nff(self) -> str:
        r, gr, b = self.color
        return "f %s\n" % " ".join(g(v) for v in (r, gr, b, self.kd, self.ks, self.shine, self.kt, self.ior))


def background(color: Vec) -> str:
    return "b %g %g %g\n" % tuple(color)


def view(eye: Vec, at: Vec, up: Vec, angle: float, hither: float, resolution: tuple[int, int]) -> str:
    """The ``v`` entity; SPD's databases all pass aspect 1 (not written) and 512 × 512."""
    return ("v\nfrom %g %g %g\nat %g %g %g\nup %g %g %g\nangle %g\nhither %g\nresolution %d %d\n"
            % (*eye, *at, *up, angle, hither, *resolution))


def light(position: Vec) -> str:
    return "l %g %g %g\n" % tuple(position[:3])


def sphere(center: Vec, radius: float) -> str:
    return "s %g %g %g %g\n" % (center[0], center[1], center[2], radius)


def cone(base: Vec, base_radius: float, apex: Vec, apex_radius: float) -> str:
    return "c %g %g %g %g %g %g %g %g\n" % (base[0], base[1], base[2], base_radius,
                                              apex[0], apex[1], apex[2], apex_radius)


def _distance(a: Vec, b: Vec) -> float:
    d0, d1, d2 = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


def polygon(vertices: Sequence[Vec]) -> str:
    """``p N`` as lib_output_polygon writes it: walking the ring, a vertex closer than
    :data:`DUPLICATE_VERTEX_DISTANCE` to its successor is removed (the walk then compares the same position
    again); fewer than 3 left → nothing is written."""
    verts = [tuple(v[:3]) for v in vertices]
    i = 0
    while i < len(verts):
        if _distance(verts[i], verts[(i + 1) % len(verts)]) < DUPLICATE_VERTEX_DISTANCE:
            del verts[i]
        else:
            i += 1
    if len(verts) < 3:
        return ""
    return "p %d\n" % len(verts) + "".join("%g %g %g\n" % v for v in verts)


def _rows(template: str, values: np.ndarray) -> str:
    """``template`` once per row of the 2-D array ``values`` (its %-fields in row order)."""
    n = values.shape[0]
    if n == 0:
        return ""
    return (template * n) % tuple(values.ravel().tolist())


def rows_text(template: str, values: np.ndarray) -> str:
    return "".join(_rows(template, values[i:i + BLOCK_ROWS]) for i in range(0, values.shape[0], BLOCK_ROWS))


def spheres(rows: np.ndarray) -> str:
    """Rows (n, 4) of x y z r."""
    return rows_text("s %g %g %g %g\n", np.asarray(rows, dtype=np.float64).reshape(-1, 4))


def cones(rows: np.ndarray) -> str:
    """Rows (n, 8) of base x y z r, apex x y z r."""
    return rows_text("c %g %g %g %g %g %g %g %g\n", np.asarray(rows, dtype=np.float64).reshape(-1, 8))


def short_edge_mask(tris: np.ndarray) -> np.ndarray:
    """(n,) True where a triangle (n, 3, 3) has an edge shorter than :data:`DUPLICATE_VERTEX_DISTANCE`:
    lib_output_polygon would drop it (two vertices left). Same arithmetic as :func:`_distance`."""
    bad = np.zeros(tris.shape[0], dtype=bool)
    for i in range(3):
        d = tris[:, i, :] - tris[:, (i + 1) % 3, :]
        bad |= np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]) < DUPLICATE_VERTEX_DISTANCE
    return bad


def triangles(tris: np.ndarray) -> str:
    """Polygons ``p 3`` from vertices (n, 3, 3), in order, as lib_output_polygon writes them."""
    tris = np.asarray(tris, dtype=np.float64).reshape(-1, 3, 3)
    bad = short_edge_mask(tris)
    if bad.any():
        tris = tris[~bad]
    return rows_text("p 3\n%g %g %g\n%g %g %g\n%g %g %g\n", tris.reshape(-1, 9))


def patches(verts: np.ndarray, normals: np.ndarray) -> str:
    """Triangular patches ``pp 3`` from vertices and normals, each (n, 3, 3). SPD's polypatch output splits a
    patch into triangles; a triangle passes through unchanged (no vertex removal)."""
    v = np.asarray(verts, dtype=np.float64).reshape(-1, 3, 3)
    nr = np.asarray(normals, dtype=np.float64).reshape(-1, 3, 3)
    rows = np.concatenate([v, nr], axis=2).reshape(-1, 18)
    return rows_text("pp 3\n" + "%g %g %g %g %g %g\n" * 3, rows)
