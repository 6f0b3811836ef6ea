"""Triangle meshes of the scene format: reading PLY/OBJ, the object transform, validation, the content digest.

Conventions (README "Conventions"; the reference tracer's input, docs/TEAM.md):

* a mesh is **arrays end to end**: ``vertices`` (V, 3) float64 in **world space** (the transform applied),
  ``triangles`` (T, 3) int32 indices into them; never one Python object per triangle;
* each triangle is a polygon of the lecture model: the geometric normal of triangle (a, b, c) is
  ``(b − a) × (c − a)`` (right-handed: counter-clockwise seen from the front); **flat shaded** unless the scene
  says ``smooth = true``: then the file's own vertex normals (PLY ``nx ny nz``, OBJ ``vn``; an error when it has
  none — never normals computed by trimesh) are read as float32, transformed by the inverse transpose of the
  transform (float64), and kept raw (:attr:`MeshGeometry.vertex_normals`; an OBJ's by its faces' ``v//vn``
  references, one normal per vertex); every engine normalises them and
  shades by README "Smooth patches";
* files are read with trimesh (``process=False``: the file's vertex order and indices are kept; polygons with
  more than three vertices are fanned into triangles by trimesh); vertex coordinates are rounded to
  **float32** as read, so an ASCII and a binary PLY of the same mesh give bit-identical geometry (and digest);
* the transform (scene keys, all optional): ``scale`` (a number or [sx, sy, sz]), ``rotate`` ([rx, ry, rz]
  degrees, right-handed about x, then y, then z), ``translate`` ([tx, ty, tz]); world = T·Rz·Ry·Rx·S·local,
  evaluated in float64. Or ``matrix`` (4 rows of 4 numbers, row-major, last row [0, 0, 0, 1]; alone). A
  transform with a negative determinant (a mirror) reverses every triangle's vertex order, so the geometric
  normal keeps the side the file's winding gave it (pbrt's ``transformSwapsHandedness``); a singular one is
  an error;
* a triangle whose area is zero by :data:`DEGENERATE_TOL` (world space) is dropped and counted
  (:attr:`MeshGeometry.dropped`); a mesh left with no triangle is an error;
* :attr:`MeshGeometry.digest` = SHA-256 of the world float64 vertices and int32 triangles (little-endian,
  with their counts), and of the world float64 vertex normals after them when the mesh has them (another tag:
  a flat mesh's digest is what it always was): the content address of the mesh store
  (:mod:`harness.scene.mesh_store`) and the part of :meth:`harness.scene.Scene.content_hash` that covers the
  geometry.
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: The file types read (trimesh's loaders for them).
MESH_SUFFIXES = (".ply", ".obj")
#: A triangle is degenerate (dropped) when |(b − a) × (c − a)| ≤ DEGENERATE_TOL · (longest edge)²: the same
#: relative zero-area test as the polygon validator's (harness.scene.validate, ``area2 <= 1e-12·extent²``).
DEGENERATE_TOL = 1e-12
#: A transform matrix is singular when |det| ≤ SINGULAR_TOL · (largest |entry| of its 3×3 part)³.
SINGULAR_TOL = 1e-12
#: Largest vertex or triangle count (the indices are int32).
MAX_ELEMENTS = 2**31 - 1
_DIGEST_TAG = b"rtbench-mesh/1"
_DIGEST_TAG_NORMALS = b"rtbench-mesh/1+normals"


class MeshError(ValueError):
    """A mesh problem; ``field`` is the scene field it belongs to (``file``, ``matrix``, ...)."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


@dataclass(frozen=True, eq=False)
class MeshGeometry:
    """A validated triangle mesh in world space (read-only arrays); equal when the digests are equal."""

    vertices: np.ndarray  # (V, 3) float64, world space
    triangles: np.ndarray  # (T, 3) int32
    digest: str  # "sha256:<hex>" (module doc)
    dropped: int = 0  # zero-area triangles dropped when it was built
    vertex_normals: np.ndarray | None = None  # (V, 3) float64 world, raw (not unit); None: flat shaded

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MeshGeometry) and other.digest == self.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def __repr__(self) -> str:
        return (f"MeshGeometry({self.vertex_count} vertices, {self.triangle_count} triangles, "
                f"{self.digest[:19]}…, dropped={self.dropped}{', smooth' if self.smooth else ''})")

    @property
    def smooth(self) -> bool:
        """Smooth shaded: it has vertex normals."""
        return self.vertex_normals is not None

    @property
    def vertex_count(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def triangle_count(self) -> int:
        return int(self.triangles.shape[0])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the vertices the triangles use."""
        used = self.vertices[np.unique(self.triangles)]
        return used.min(axis=0), used.max(axis=0)

    def normals(self) -> np.ndarray:
        """(T, 3) unit geometric normals ``normalize((b − a) × (c − a))`` (module doc)."""
        v, t = self.vertices, self.triangles
        n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def digest_of(vertices: np.ndarray, triangles: np.ndarray, normals: np.ndarray | None = None) -> str:
    """The content digest of world vertices (float64), triangles (int32) and vertex normals (float64, when
    given) (module doc)."""
    h = hashlib.sha256(_DIGEST_TAG if normals is None else _DIGEST_TAG_NORMALS)
    h.update(struct.pack("<qq", vertices.shape[0], triangles.shape[0]))
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(triangles, dtype="<i4").tobytes())
    if normals is not None:
        h.update(np.ascontiguousarray(normals, dtype="<f8").tobytes())
    return "sha256:" + h.hexdigest()


def file_has_vertex_normals(path: Path) -> bool:
    """Whether the file itself stores vertex normals: a PLY header with ``property … nx``, an OBJ ``vn`` line
    (trimesh computes normals for a file without them; those are not the file's)."""
    with path.open("rb") as fh:
        data = fh.read() if path.suffix.lower() == ".obj" else fh.read(1 << 16)
    if path.suffix.lower() == ".ply":
        header = data.split(b"end_header", 1)[0]
        return any(line.split()[-1:] == [b"nx"] for line in header.splitlines() if line.startswith(b"property"))
    return any(line.startswith(b"vn ") or line.startswith(b"vn\t") for line in data.splitlines())


# ---------------------------------------------------------------------------------------------------------
# Reading


def read_mesh_file(path: Path, smooth: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The raw (vertices float32 → float64, triangles int64, vertex normals float32 → float64 or None) of a
    PLY or OBJ file; the normals only with ``smooth`` (then an error when the file has none).
    ``MeshError('file', …)`` when it is missing, of another type, or unreadable."""
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError("file", f"{path}: expected a {' or '.join(MESH_SUFFIXES)} file")
    if not path.is_file():
        raise MeshError("file", f"{path}: file not found")
    import logging

    try:
        import trimesh
    except ImportError as exc:
        raise MeshError("file", f"{path}: reading mesh files needs trimesh ({exc}); install it with "
                                "tools/bootstrap.sh or: .venv/bin/python -m pip install trimesh") from None
    logging.getLogger("trimesh").setLevel(logging.ERROR)  # its warnings about ignored properties are noise here
    try:
        mesh = trimesh.load(str(path), file_type=path.suffix.lower()[1:], process=False, force="mesh",
                            maintain_order=True, skip_materials=True)
        verts = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces)
    except IndexError as exc:  # trimesh's OBJ loader indexes the vertex array with the file's indices
        raise MeshError("file", f"{path}: a face index is out of range ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - any parser failure of a third-party loader is an unreadable file
        raise MeshError("file", f"{path}: cannot read the mesh ({type(exc).__name__}: {exc})") from None
    if faces.size == 0:
        faces = np.zeros((0, 3), np.int64)
    if verts.ndim != 2 or verts.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError("file", f"{path}: expected vertices (V, 3) and triangles (T, 3), got "
                                f"{verts.shape} and {faces.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        verts32 = verts.astype(np.float32)
    normals = None
    if smooth:
        if not file_has_vertex_normals(path):
            raise MeshError("smooth", f"{path}: smooth = true, but the file has no vertex normals (PLY nx ny nz, "
                                      "OBJ vn); add them, or remove smooth")
        normals = _raw_ply_normals(mesh) if path.suffix.lower() == ".ply" else _obj_normals(path, verts.shape[0])
        if normals is None or normals.shape != verts.shape:
            raise MeshError("smooth", f"{path}: the vertex normals do not match the {verts.shape[0]} vertices")
        with np.errstate(over="ignore", invalid="ignore"):
            normals = normals.astype(np.float32).astype(np.float64)
    return verts32.astype(np.float64), faces.astype(np.int64), normals


def _raw_ply_normals(mesh: Any) -> np.ndarray | None:
    """A PLY's ``nx ny nz`` as the file holds them (trimesh's ``vertex_normals`` are normalised copies), or
    None when trimesh kept no raw PLY data (not a PLY)."""
    try:
        data = mesh.metadata["_ply_raw"]["vertex"]["data"]
        return np.concatenate([np.asarray(data[k], np.float64).reshape(-1, 1) for k in ("nx", "ny", "nz")], axis=1)
    except (KeyError, TypeError, ValueError):
        return None


def _obj_normals(path: Path, count: int) -> np.ndarray:
    """Per-vertex normals of an OBJ, raw (trimesh's loader re-derives and normalises them): the ``vn`` lines,
    assigned to vertices by the faces' ``v//vn`` (or ``v/vt/vn``) references; a vertex given two different
    normals is an error (split it), one given none too."""
    vn: list[list[float]] = []
    of = np.full(count, -1, np.int64)
    nv = 0
    for raw in path.read_text(errors="replace").splitlines():
        parts = raw.split("#", 1)[0].split()
        if not parts:
            continue
        if parts[0] == "v":
            nv += 1
        elif parts[0] == "vn":
            vn.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            for tok in parts[1:]:
                fields = tok.split("/")
                if len(fields) < 3 or not fields[2]:
                    raise MeshError("smooth", f"{path}: face corner {tok!r} names no normal (expected v//vn)")
                vi, ni = int(fields[0]), int(fields[2])
                vi = vi - 1 if vi > 0 else nv + vi
                ni = ni - 1 if ni > 0 else len(vn) + ni
                if not (0 <= vi < count and 0 <= ni < len(vn)):
                    raise MeshError("smooth", f"{path}: face corner {tok!r} is out of range")
                if of[vi] >= 0 and vn[of[vi]] != vn[ni]:
                    raise MeshError("smooth", f"{path}: vertex {vi + 1} has two different normals; split it "
                                              "into one vertex per normal")
                of[vi] = ni
    if (of < 0).any():
        raise MeshError("smooth", f"{path}: vertex {int(np.flatnonzero(of < 0)[0]) + 1} has no normal")
    return np.asarray(vn, np.float64)[of].reshape(count, 3)


# ---------------------------------------------------------------------------------------------------------
# The transform


def transform_matrix(obj: Mapping[str, Any]) -> np.ndarray | None:
    """The 4×4 world-from-local matrix of a mesh object's transform keys (module doc), or None for the
    identity. Raises ``MeshError(key, …)`` naming the bad key."""
    keys = [k for k in ("scale", "rotate", "translate", "matrix") if k in obj]
    if not keys:
        return None
    if "matrix" in obj:
        if len(keys) > 1:
            raise MeshError("matrix", f"give either matrix or scale/rotate/translate, not both ({', '.join(keys)})")
        m = _numbers(obj["matrix"], "matrix", (4, 4), "4 rows of 4 numbers")
        if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
            raise MeshError("matrix", f"expected the last row [0, 0, 0, 1] (an affine transform), got {m[3].tolist()}")
    else:
        s = obj.get("scale", 1.0)
        if isinstance(s, int | float) and not isinstance(s, bool):
            s = [s, s, s]
        sv = _numbers(s, "scale", (3,), "a number or [sx, sy, sz]")
        rv = np.radians(_numbers(obj.get("rotate", [0.0, 0.0, 0.0]), "rotate", (3,), "[rx, ry, rz] in degrees"))
        tv = _numbers(obj.get("translate", [0.0, 0.0, 0.0]), "translate", (3,), "[tx, ty, tz]")
        m = np.eye(4)
        m[:3, :3] = _rot(2, rv[2]) @ _rot(1, rv[1]) @ _rot(0, rv[0]) @ np.diag(sv)
        m[:3, 3] = tv
    a = m[:3, :3]
    scale = float(np.abs(a).max())
    if scale == 0.0 or abs(float(np.linalg.det(a))) <= SINGULAR_TOL * scale**3:
        raise MeshError(keys[0], "the transform is singular (it flattens the mesh); expected det ≠ 0")
    return m


def _rot(axis: int, angle: float) -> np.ndarray:
    """The right-handed rotation by ``angle`` radians about axis 0/1/2 (x/y/z)."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _numbers(value: Any, key: str, shape: tuple[int, ...], what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != shape or isinstance(value, str) or _has_bool(value):
        raise MeshError(key, f"expected {what}, got {value!r}"[:300])
    if not np.isfinite(arr).all():
        raise MeshError(key, f"expected finite numbers, got {value!r}"[:300])
    return arr


def _has_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    if isinstance(value, Sequence) and not isinstance(value, str):
        return any(_has_bool(v) for v in value)
    return False


# ---------------------------------------------------------------------------------------------------------
# Validation


def build_geometry(vertices: Any, triangles: Any, matrix: np.ndarray | None = None, *,
                   max_coordinate: float = math.inf, where: str = "",
                   normals: Any = None) -> tuple[MeshGeometry, np.ndarray]:
    """Validate raw arrays, apply ``matrix`` and drop zero-area triangles.

    Returns the geometry and the boolean mask of the input triangles kept. ``MeshError(field, …)`` for
    non-finite or out-of-bound vertices, out-of-range indices or an empty mesh (``where`` prefixes nothing:
    the caller names the object; the message names the file when given)."""
    src = f"{where}: " if where else ""
    try:
        v = np.array(vertices, dtype=np.float64, copy=True)
        t = np.asarray(triangles)
    except (TypeError, ValueError) as exc:
        raise MeshError("vertices", f"{src}expected numeric arrays ({exc})") from None
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError("vertices", f"{src}expected a (V, 3) array of vertices, got shape {v.shape}")
    if t.size == 0:
        t = np.zeros((0, 3), np.int64)
    if t.ndim != 2 or t.shape[1] != 3 or not (t.dtype.kind in "iu" or (t.dtype.kind == "f" and
                                                                        np.array_equal(t, np.round(t)))):
        raise MeshError("triangles", f"{src}expected a (T, 3) array of integer vertex indices, got shape "
                                     f"{t.shape} of {t.dtype}")
    if v.shape[0] > MAX_ELEMENTS or t.shape[0] > MAX_ELEMENTS:
        raise MeshError("triangles", f"{src}more than {MAX_ELEMENTS} vertices or triangles (int32 indices)")
    t = t.astype(np.int64)
    if t.shape[0] == 0:
        raise MeshError("triangles", f"{src}empty mesh: no triangles; expected at least one")
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise MeshError("vertices", f"{src}{int(bad.sum())} non-finite vertices (first: vertex {j} = "
                                    f"{v[j].tolist()}); expected finite coordinates")
    out_of_range = (t < 0) | (t >= v.shape[0])
    if out_of_range.any():
        k = int(np.flatnonzero(out_of_range.any(axis=1))[0])
        raise MeshError("triangles", f"{src}{int(out_of_range.any(axis=1).sum())} triangles index a vertex out "
                                     f"of range (first: triangle {k} = {t[k].tolist()}); expected indices in "
                                     f"[0, {v.shape[0] - 1}]")
    vn = None if normals is None else _vertex_normals(normals, v.shape[0], src)
    if matrix is not None:
        if vn is not None:  # normals transform by the inverse transpose (a mirror included)
            vn = vn @ np.linalg.inv(matrix[:3, :3])
        v = v @ matrix[:3, :3].T + matrix[:3, 3]
        if np.linalg.det(matrix[:3, :3]) < 0:
            t = t[:, [0, 2, 1]]  # a mirror: keep the geometric normal on the file's side (module doc)
    if not np.isfinite(v).all() or np.abs(v).max() > max_coordinate:
        j = int(np.flatnonzero((~np.isfinite(v) | (np.abs(v) > max_coordinate)).any(axis=1))[0])
        raise MeshError("vertices", f"{src}vertex {j} is at {v[j].tolist()} in world space; expected |x| ≤ "
                                    f"{max_coordinate:g} (keeps every engine's image finite)")
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    longest2 = np.maximum(np.maximum(((b - a) ** 2).sum(1), ((c - b) ** 2).sum(1)), ((a - c) ** 2).sum(1))
    keep = area2 > DEGENERATE_TOL * longest2
    if not keep.any():
        raise MeshError("triangles", f"{src}empty mesh: all {t.shape[0]} triangles have zero area; expected at "
                                     "least one non-degenerate triangle")
    t32 = np.ascontiguousarray(t[keep], dtype=np.int32)
    if vn is not None:
        tiny = (vn * vn).sum(axis=1) < np.finfo(np.float64).tiny
        if tiny.any() or not np.isfinite(vn).all():
            j = int(np.flatnonzero(tiny | ~np.isfinite(vn).all(axis=1))[0])
            raise MeshError("normals", f"{src}vertex normal {j} is {vn[j].tolist()} in world space; expected a "
                                       "finite, non-zero vector")
        vn.setflags(write=False)
    v.setflags(write=False)
    t32.setflags(write=False)
    geo = MeshGeometry(vertices=v, triangles=t32, digest=digest_of(v, t32, vn), dropped=int((~keep).sum()),
                       vertex_normals=vn)
    return geo, keep


def _vertex_normals(normals: Any, count: int, src: str) -> np.ndarray:
    """Raw vertex normals as a (V, 3) float64 copy: one finite, non-zero vector per vertex."""
    try:
        vn = np.array(normals, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise MeshError("normals", f"{src}expected a numeric array ({exc})") from None
    if vn.shape != (count, 3):
        raise MeshError("normals", f"{src}expected ({count}, 3) vertex normals (one per vertex), got shape "
                                   f"{vn.shape}")
    bad = ~np.isfinite(vn).all(axis=1) | ((vn * vn).sum(axis=1) < np.finfo(np.float64).tiny)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise MeshError("normals", f"{src}{int(bad.sum())} zero or non-finite vertex normals (first: {j} = "
                                   f"{vn[j].tolist()}); expected finite, non-zero vectors")
    return vn


def load_mesh(path: Path, obj: Mapping[str, Any], max_coordinate: float = math.inf) -> tuple[MeshGeometry,
                                                                                               np.ndarray]:
    """Read ``path`` and build its world-space geometry with the object's transform keys (module doc)."""
    matrix = transform_matrix(obj)
    verts, faces, normals = read_mesh_file(path, smooth=bool(obj.get("smooth", False)))
    return build_geometry(verts, faces, matrix, max_coordinate=max_coordinate, where=str(path), normals=normals)
