"""Triangle meshes of the scene format: reading PLY/OBJ, the object transform, validation, the content digest.

Conventions (README "Conventions"; the reference tracer's input, docs/TEAM.md):

* a mesh is **arrays end to end**: ``vertices`` (V, 3) float64 in **world space** (the transform applied),
  ``triangles`` (T, 3) int32 indices into them; never one Python object per triangle;
* each triangle is a polygon of the lecture model, **flat shaded**: the geometric normal of triangle (a, b, c)
  is ``(b − a) × (c − a)`` (right-handed: counter-clockwise seen from the front); vertex normals in the file
  are ignored, and a scene asking for them (``smooth = true``) is rejected (no engine path has them yet);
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
  with their counts): the content address of the mesh store (:mod:`harness.scene.mesh_store`) and the part of
  :meth:`harness.scene.Scene.content_hash` that covers the geometry.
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

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MeshGeometry) and other.digest == self.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def __repr__(self) -> str:
        return (f"MeshGeometry({self.vertex_count} vertices, {self.triangle_count} triangles, "
                f"{self.digest[:19]}…, dropped={self.dropped})")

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


def digest_of(vertices: np.ndarray, triangles: np.ndarray) -> str:
    """The content digest of world vertices (float64) and triangles (int32) (module doc)."""
    h = hashlib.sha256(_DIGEST_TAG)
    h.update(struct.pack("<qq", vertices.shape[0], triangles.shape[0]))
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(triangles, dtype="<i4").tobytes())
    return "sha256:" + h.hexdigest()


# ---------------------------------------------------------------------------------------------------------
# Reading


def read_mesh_file(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The raw (vertices float32 → float64, triangles int64) of a PLY or OBJ file; ``MeshError('file', …)``
    when it is missing, of another type, or unreadable."""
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
    return verts32.astype(np.float64), faces.astype(np.int64)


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
                   max_coordinate: float = math.inf, where: str = "") -> tuple[MeshGeometry, np.ndarray]:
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
    if matrix is not None:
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
    v.setflags(write=False)
    t32.setflags(write=False)
    geo = MeshGeometry(vertices=v, triangles=t32, digest=digest_of(v, t32), dropped=int((~keep).sum()))
    return geo, keep


def load_mesh(path: Path, obj: Mapping[str, Any], max_coordinate: float = math.inf) -> tuple[MeshGeometry,
                                                                                               np.ndarray]:
    """Read ``path`` and build its world-space geometry with the object's transform keys (module doc)."""
    matrix = transform_matrix(obj)
    verts, faces = read_mesh_file(path)
    return build_geometry(verts, faces, matrix, max_coordinate=max_coordinate, where=str(path))
