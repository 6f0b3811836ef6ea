"""Polygons as arrays: :class:`PolygonSet` (a run of consecutive polygon objects), :class:`ObjectList` (a scene's
objects, with its polygon runs held as sets), and :func:`validate_polygons` (every polygon check, vectorised).

A scene of a million triangles (SPD's tetra at size 10) cannot be a million Python objects: a polygon is held
as a slice of one array, as mesh triangles already are (:mod:`harness.scene.mesh`):

* ``PolygonSet.vertices`` (V, 3) float64 and ``offsets`` (P + 1,) int64: polygon k is
  ``vertices[offsets[k]:offsets[k + 1]]``; ``material_index`` (P,) int32 into ``materials`` (names, first use
  first); ``normals`` (V, 3) float64 raw per-vertex normals or None (all the set's polygons have them, or none);
  ``digest`` = SHA-256 of all of them (:func:`set_digest`);
* :class:`ObjectList` is the ``Scene.objects`` sequence: indexing and iteration give the same
  :class:`~harness.scene.model.Polygon` objects as before (built on access, cheap for one), so every consumer
  keeps working, while ``parts`` gives spheres, planes, meshes and sets as stored. Its runs are **canonical**:
  every maximal run of consecutive polygons is one set, however the scene was built (a TOML file's polygon
  tables, an NFF file's ``p`` entities, a tuple of Polygon objects), so the content hash
  (:meth:`Scene.content_hash <harness.scene.model.Scene.content_hash>`, which hashes a set by its digest) is
  the same for the same polygons from any format;
* :func:`validate_polygons` checks a set's polygons together, with the scalar validator's rules and messages:
  coincident vertices, zero area (Newell's normal), planarity (:data:`~harness.scene.validate.PLANAR_TOL`·extent
  or :data:`~harness.scene.validate.PRINTED_PLANAR_TOL`·M), and simplicity — the O(n²) edge-crossing test only
  for polygons of more than 3 vertices, one numpy pass per polygon. Triangles, the common case, are checked
  all at once.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

_DIGEST_TAG = b"rtbench-polygons/1"


def set_digest(vertices: np.ndarray, offsets: np.ndarray, materials: Sequence[str], material_index: np.ndarray,
               normals: np.ndarray | None) -> str:
    """SHA-256 of a polygon set: counts, float64 vertices, int64 offsets, the material names and per-polygon
    indices, the raw normals (when given), all little-endian."""
    h = hashlib.sha256(_DIGEST_TAG)
    h.update(struct.pack("<qqq", vertices.shape[0], offsets.shape[0] - 1, int(normals is not None)))
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(offsets, dtype="<i8").tobytes())
    h.update("\0".join(materials).encode())
    h.update(np.ascontiguousarray(material_index, dtype="<i4").tobytes())
    if normals is not None:
        h.update(np.ascontiguousarray(normals, dtype="<f8").tobytes())
    return "sha256:" + h.hexdigest()


@dataclass(frozen=True, eq=False)
class PolygonSet:
    """A run of consecutive polygon objects as arrays (module doc); equal when the digests are equal."""

    vertices: np.ndarray
    offsets: np.ndarray
    materials: tuple[str, ...]
    material_index: np.ndarray
    normals: np.ndarray | None
    digest: str

    @classmethod
    def build(cls, vertices: Any, offsets: Any, materials: Sequence[str], material_index: Any,
              normals: Any = None) -> PolygonSet:
        v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
        off = np.ascontiguousarray(offsets, dtype=np.int64)
        mi = np.ascontiguousarray(material_index, dtype=np.int32)
        # canonical materials: the used names, first use first (so any reader's set of the same polygons is equal)
        uniq, first = np.unique(mi, return_index=True)
        order = uniq[np.argsort(first)]
        if len(order) != len(materials) or not np.array_equal(order, np.arange(len(order))):
            remap = np.zeros(max(len(materials), 1), dtype=np.int32)
            remap[order] = np.arange(len(order), dtype=np.int32)
            mi = np.ascontiguousarray(remap[mi])
            materials = [materials[i] for i in order.tolist()]
        nr = None if normals is None else np.ascontiguousarray(normals, dtype=np.float64).reshape(-1, 3)
        for a in (v, off, mi) + ((nr,) if nr is not None else ()):
            a.setflags(write=False)
        return cls(v, off, tuple(materials), mi, nr, set_digest(v, off, materials, mi, nr))

    @classmethod
    def of(cls, polygons: Sequence[Any]) -> PolygonSet:
        """The set of Polygon objects (each with ``vertices``, ``material`` and optionally ``normals``)."""
        counts = [len(p.vertices) for p in polygons]
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        names = list(dict.fromkeys(p.material for p in polygons))
        index = {n: i for i, n in enumerate(names)}
        verts = np.array([x for p in polygons for x in p.vertices], dtype=np.float64).reshape(-1, 3)
        has = [getattr(p, "normals", None) is not None for p in polygons]
        normals = (np.array([x for p in polygons for x in p.normals], dtype=np.float64)  # type: ignore[attr-defined]
                   if has and all(has) else None)
        return cls.build(verts, offsets, names, [index[p.material] for p in polygons], normals)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, PolygonSet) and other.digest == self.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def __len__(self) -> int:
        return int(self.offsets.shape[0]) - 1

    def __repr__(self) -> str:
        return f"PolygonSet({len(self)} polygons, {self.vertices.shape[0]} vertices, {self.digest[:19]}…)"

    @property
    def used_materials(self) -> list[str]:
        """The materials its polygons use, first use first."""
        first = np.unique(self.material_index, return_index=True)[1]
        return [self.materials[int(self.material_index[i])] for i in np.sort(first)]

    def polygon(self, k: int) -> Any:
        from harness.scene.model import Polygon

        a, b = int(self.offsets[k]), int(self.offsets[k + 1])
        verts = tuple((x, y, z) for x, y, z in self.vertices[a:b].tolist())
        normals = None if self.normals is None else tuple((x, y, z) for x, y, z in self.normals[a:b].tolist())
        return Polygon(vertices=verts, material=self.materials[int(self.material_index[k])], normals=normals)

    def polygon_dicts(self) -> list[dict[str, Any]]:
        """Every polygon in the scene schema's dict form (``Scene.to_dict()``)."""
        rows = self.vertices.tolist()
        off = self.offsets.tolist()
        names = [self.materials[i] for i in self.material_index.tolist()]
        out = [{"type": "polygon", "vertices": rows[off[k]:off[k + 1]], "material": names[k]}
               for k in range(len(names))]
        if self.normals is not None:  # raw, as given (the smooth-shading schema: one per vertex)
            nrows = self.normals.tolist()
            for k, d in enumerate(out):
                d["normals"] = nrows[off[k]:off[k + 1]]
        return out

    @staticmethod
    def concatenate(sets: Sequence[PolygonSet]) -> PolygonSet:
        if len(sets) == 1:
            return sets[0]
        names = list(dict.fromkeys(n for s in sets for n in s.materials))
        index = {n: i for i, n in enumerate(names)}
        starts = np.cumsum([0] + [s.vertices.shape[0] for s in sets[:-1]])
        offsets = np.concatenate([[0]] + [s.offsets[1:] + st for s, st in zip(sets, starts, strict=True)])
        mi = np.concatenate([np.array([index[n] for n in s.materials], np.int32)[s.material_index] for s in sets])
        normals = (np.concatenate([s.normals for s in sets])  # type: ignore[misc]
                   if all(s.normals is not None for s in sets) else None)
        return PolygonSet.build(np.concatenate([s.vertices for s in sets]), offsets, names, mi, normals)


class ObjectList(Sequence):
    """A scene's objects (module doc): a sequence of the scene's objects (polygons built on access) over
    ``parts``, in which every maximal run of consecutive polygons is one :class:`PolygonSet`."""

    __slots__ = ("parts", "_starts")

    def __init__(self, items: Iterable[Any] = ()):
        from harness.scene.model import Polygon

        parts: list[Any] = []
        run: list[Any] = []  # consecutive Polygon objects and sets

        def flush() -> None:
            if run:
                sets = [x if isinstance(x, PolygonSet) else None for x in run]
                groups: list[PolygonSet] = []
                loose: list[Any] = []
                for x, s in zip(run, sets, strict=True):
                    if s is None and (not loose or (x.normals is None) == (loose[-1].normals is None)):
                        loose.append(x)
                        continue
                    if s is None:  # a polygon with normals after one without, or the reverse: a new set
                        groups.append(PolygonSet.of(loose))
                        loose = [x]
                        continue
                    if loose:
                        groups.append(PolygonSet.of(loose))
                        loose = []
                    groups.append(s)
                if loose:
                    groups.append(PolygonSet.of(loose))
                parts.extend(merge_runs(groups))
                run.clear()

        for o in (items.parts if isinstance(items, ObjectList) else items):
            if isinstance(o, PolygonSet | Polygon):
                run.append(o)
            else:
                flush()
                parts.append(o)
        flush()
        self.parts: tuple[Any, ...] = tuple(p for p in parts if not (isinstance(p, PolygonSet) and len(p) == 0))
        counts = [len(p) if isinstance(p, PolygonSet) else 1 for p in self.parts]
        self._starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def __len__(self) -> int:
        return int(self._starts[-1])

    def __getitem__(self, k: Any) -> Any:  # type: ignore[override]
        if isinstance(k, slice):
            return tuple(self[i] for i in range(*k.indices(len(self))))
        n = len(self)
        if k < 0:
            k += n
        if not 0 <= k < n:
            raise IndexError("object index out of range")
        j = int(np.searchsorted(self._starts, k, side="right")) - 1
        p = self.parts[j]
        return p.polygon(k - int(self._starts[j])) if isinstance(p, PolygonSet) else p

    def __iter__(self) -> Iterator[Any]:
        for p in self.parts:
            if isinstance(p, PolygonSet):
                for k in range(len(p)):
                    yield p.polygon(k)
            else:
                yield p

    def indexed_parts(self) -> Iterator[tuple[int, Any]]:
        """(global index of the part's first object, part)."""
        yield from zip(self._starts.tolist(), self.parts, strict=False)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, ObjectList):
            return self.parts == other.parts
        if isinstance(other, tuple | list):
            return self.parts == ObjectList(other).parts
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self.parts)

    def __add__(self, other: Any) -> tuple[Any, ...]:
        return tuple(self) + tuple(other)

    def __repr__(self) -> str:
        return f"ObjectList({list(self.parts)!r})"


@dataclass(frozen=True)
class PolygonBlock:
    """P consecutive polygon objects of a scene dict's ``object`` list, given as arrays (a reader's fast path: the
    NFF reader's ``p`` entities; :func:`harness.scene.validate.scene_from_dict` validates them as it validates
    polygon tables, naming ``object[k]`` by their place among the objects). ``lines``: each polygon's line in
    its file, or None. ``normals``: raw per-vertex normals (NFF ``pp``) or None."""

    vertices: np.ndarray
    offsets: np.ndarray
    materials: tuple[str, ...]
    material_index: np.ndarray
    normals: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.offsets.shape[0]) - 1

    def polygon_dicts(self) -> list[dict[str, Any]]:
        """The block as polygon tables (the TOML schema's form; ``normals`` when given)."""
        return PolygonSet.polygon_dicts(self)  # type: ignore[arg-type]


def merge_runs(groups: Sequence[PolygonSet]) -> list[PolygonSet]:
    """Adjacent sets as few as possible: each maximal run of sets that all have normals, or all have none, as one
    (a set's polygons all have raw normals or none do). The same polygons in the same order give the same sets,
    whichever reader built them, so their digests — and the scene's content hash — agree."""
    out: list[PolygonSet] = []
    run: list[PolygonSet] = []
    for g in groups:
        if run and (g.normals is None) != (run[-1].normals is None):
            out.append(PolygonSet.concatenate(run))
            run = []
        run.append(g)
    if run:
        out.append(PolygonSet.concatenate(run))
    return out


# ---------------------------------------------------------------------------------------------------------
# Validation


def validate_polygons(vertices: np.ndarray, offsets: np.ndarray, planar_tol: float,
                      printed_tol: float, coincident_tol: float) -> tuple[int, str] | None:
    """The first invalid polygon of a set and the validator's message for it (None: all valid): coincident
    vertices, zero area, non-planar, self-intersecting — in that order per polygon, the first polygon first."""
    counts = np.diff(offsets)
    first_bad: list[tuple[int, str]] = []
    tri = np.flatnonzero(counts == 3)
    if tri.size:
        bad = _triangles(vertices, offsets[tri], coincident_tol)
        if bad is not None:
            first_bad.append((int(tri[bad[0]]), bad[1]))
    for k in np.flatnonzero(counts != 3).tolist():
        if first_bad and k > first_bad[0][0]:
            break
        msg = _polygon(vertices[offsets[k]:offsets[k + 1]], planar_tol, printed_tol, coincident_tol)
        if msg is not None:
            first_bad.append((k, msg))
            break
    return min(first_bad) if first_bad else None


def _norm3(d: np.ndarray) -> np.ndarray:
    """|d| row by row, in the scalar helpers' order of operations (harness.scene.vectors._norm)."""
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])


def _triangles(v: np.ndarray, start: np.ndarray, coincident_tol: float) -> tuple[int, str] | None:
    """Triangles (vertices v[start + 0..2]): coincident vertices and zero area (planar and simple by nature)."""
    a, b, c = v[start], v[start + 1], v[start + 2]
    d01, d02, d12 = _norm3(a - b), _norm3(a - c), _norm3(b - c)
    extent = np.maximum(np.maximum(d01, d02), d12)
    lim = coincident_tol * extent
    co01, co02, co12 = d01 <= lim, d02 <= lim, d12 <= lim
    # Newell's normal relative to the first vertex, its three edge terms summed in the scalar validator's order
    r1, r2 = b - a, c - a

    def axis(i: int, j: int) -> np.ndarray:
        t0 = (0.0 - r1[:, i]) * (0.0 + r1[:, j])
        t1 = (r1[:, i] - r2[:, i]) * (r1[:, j] + r2[:, j])
        t2 = (r2[:, i] - 0.0) * (r2[:, j] + 0.0)
        return ((0.0 + t0) + t1) + t2

    nx, ny, nz = axis(1, 2), axis(2, 0), axis(0, 1)
    area2 = np.sqrt(nx * nx + ny * ny + nz * nz)
    degenerate = (extent == 0.0) | (area2 <= 1e-12 * extent * extent)
    bad = co01 | co02 | co12 | degenerate
    if not bad.any():
        return None
    i = int(np.flatnonzero(bad)[0])
    for (j, k), co in (((0, 1), co01), ((0, 2), co02), ((1, 2), co12)):
        if co[i]:
            return i, f"vertices {j} and {k} coincide; expected distinct vertices"
    return i, "degenerate polygon (zero area); expected ≥ 3 non-collinear vertices"


def _polygon(v: np.ndarray, planar_tol: float, printed_tol: float, coincident_tol: float) -> str | None:
    """One polygon of n ≠ 3 vertices: the scalar validator's checks, messages and order of operations, each
    check one numpy pass (Newell's sums sequential, as the scalar loop)."""
    n = v.shape[0]
    dist = _norm3(v[:, None, :] - v[None, :, :])
    extent = float(dist.max())
    close = np.triu(dist <= coincident_tol * extent, k=1)
    if close.any():
        j, k = (int(x) for x in np.argwhere(close)[0])
        return f"vertices {j} and {k} coincide; expected distinct vertices"
    r = v - v[0]
    nx_ = np.roll(r, -1, axis=0)
    nrm = [sum(((r[:, i] - nx_[:, i]) * (r[:, j] + nx_[:, j])).tolist()) for i, j in ((1, 2), (2, 0), (0, 1))]
    area2 = float(np.sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]))
    if extent == 0.0 or area2 <= 1e-12 * extent * extent:
        return "degenerate polygon (zero area); expected ≥ 3 non-collinear vertices"
    unit_n = np.array(nrm) / area2
    allowed = max(planar_tol * extent, printed_tol * float(np.abs(v).max()))
    off = np.abs(r[:, 0] * unit_n[0] + r[:, 1] * unit_n[1] + r[:, 2] * unit_n[2])
    if (off > allowed).any():
        j = int(np.flatnonzero(off > allowed)[0])
        return (f"non-planar polygon: vertex {j} is {off[j]:.3g} off the plane of the others; expected all vertices "
                "in one plane")
    if n > 3:
        crossing = crossing_edges(v, unit_n, extent)
        if crossing is not None:
            (a0, a1), (b0, b1) = crossing
            return (f"self-intersecting polygon: edges {a0}–{a1} and {b0}–{b1} cross or touch; expected a simple "
                    "polygon (edges meet only at their shared vertices)")
    return None


def crossing_edges(v: np.ndarray, unit_n: np.ndarray, extent: float) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """The first pair (in the scalar test's order: edge i, then edge j > i + 1) of non-adjacent edges of a planar
    polygon that cross or touch, all pairs in one numpy pass (:func:`harness.scene.vectors._crossing_edges`'s
    arithmetic: the 2-D projection dropping the normal's dominant axis, orientations within 1e-12 of zero
    count as touching)."""
    n = v.shape[0]
    if n < 4:
        return None
    drop = int(np.argmax(np.abs(unit_n)))
    keep = [i for i in range(3) if i != drop]
    pts = (v[:, keep] - v[0, keep]) / extent
    eps = 1e-12
    i, j = np.triu_indices(n, k=2)
    sel = ~((i == 0) & (j == n - 1))
    i, j = i[sel], j[sel]
    p, q = pts[i], pts[(i + 1) % n]
    r, s = pts[j], pts[(j + 1) % n]

    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        d = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        return np.where(np.abs(d) <= eps, 0, np.sign(d)).astype(np.int8)

    def on_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        return ((np.minimum(a[:, 0], b[:, 0]) - eps <= c[:, 0]) & (c[:, 0] <= np.maximum(a[:, 0], b[:, 0]) + eps)
                & (np.minimum(a[:, 1], b[:, 1]) - eps <= c[:, 1]) & (c[:, 1] <= np.maximum(a[:, 1], b[:, 1]) + eps))

    o1, o2, o3, o4 = orient(p, q, r), orient(p, q, s), orient(r, s, p), orient(r, s, q)
    hit = (((o1 * o2 < 0) & (o3 * o4 < 0)) | ((o1 == 0) & on_segment(p, q, r)) | ((o2 == 0) & on_segment(p, q, s))
           | ((o3 == 0) & on_segment(r, s, p)) | ((o4 == 0) & on_segment(r, s, q)))
    if not hit.any():
        return None
    m = int(np.flatnonzero(hit)[0])
    a, b = int(i[m]), int(j[m])
    return (a, (a + 1) % n), (b, (b + 1) % n)
