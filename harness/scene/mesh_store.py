"""The mesh store: mesh geometry by content digest, in this process, and its transport to render workers.

A scene written by :meth:`harness.scene.Scene.to_toml` names each mesh by its digest (``geometry =
"sha256:…"``, :mod:`harness.scene.mesh`) instead of 10⁶ numbers; reading that TOML back looks the digest up here.
Every :class:`~harness.scene.mesh.MeshGeometry` the scene model builds is registered (:func:`put`), so a scene
round-trips through TOML in the process that loaded it.

Transport (no shared filesystem, as the rest of a cell): the client packs the meshes a cell needs into
``CellJob.meshes`` = {digest: :func:`pack` bytes} (:func:`payloads`); the worker calls :func:`install` before it
parses the cell's TOML. Installing a digest the worker already holds costs nothing (no decode, no hash), and
the worker keeps the last :data:`KEEP_BYTES` of geometry, so a worker decodes each mesh once. The bytes are
little-endian: ``MAGIC``, V and T (int64), the float64 world vertices, the int32 triangles, and for a smooth
mesh (``MAGIC_SMOOTH``) the float64 world vertex normals; :func:`unpack`
recomputes the digest and refuses a blob that does not match its name.
"""

from __future__ import annotations

import struct
import threading
import weakref
from collections import OrderedDict
from collections.abc import Iterable, Mapping

import numpy as np

from harness.scene.mesh import MeshGeometry, digest_of

MAGIC = b"RTMESH1\n"
MAGIC_SMOOTH = b"RTMESH1N"
#: Geometry bytes kept alive in this process beyond the scenes that use them (the most recently used first):
#: enough for the canonical mesh scenes and a 1 M-triangle benchmark mesh (24 MB of vertices + 12 MB of indices).
KEEP_BYTES = 256 * 2**20

_lock = threading.Lock()
_live: weakref.WeakValueDictionary[str, MeshGeometry] = weakref.WeakValueDictionary()
_kept: OrderedDict[str, MeshGeometry] = OrderedDict()


class MeshStoreError(KeyError):
    """A digest this process does not hold, or a blob whose content does not match its digest."""


def _nbytes(g: MeshGeometry) -> int:
    return int(g.vertices.nbytes + g.triangles.nbytes + (0 if g.vertex_normals is None else g.vertex_normals.nbytes))


def put(geometry: MeshGeometry) -> MeshGeometry:
    """Register ``geometry`` (returns the instance already held under its digest, if any)."""
    with _lock:
        held = _live.get(geometry.digest)
        if held is None:
            _live[geometry.digest] = held = geometry
        _kept[held.digest] = held
        _kept.move_to_end(held.digest)
        total = sum(_nbytes(g) for g in _kept.values())
        while len(_kept) > 1 and total > KEEP_BYTES:
            _, old = _kept.popitem(last=False)
            total -= _nbytes(old)
        return held


def get(digest: str) -> MeshGeometry | None:
    """The geometry held under ``digest``, or None."""
    with _lock:
        return _live.get(digest)


def pack(geometry: MeshGeometry) -> bytes:
    """The transport bytes of ``geometry`` (module doc)."""
    vn = geometry.vertex_normals
    return b"".join([MAGIC if vn is None else MAGIC_SMOOTH,
                     struct.pack("<qq", geometry.vertex_count, geometry.triangle_count),
                     np.ascontiguousarray(geometry.vertices, "<f8").tobytes(),
                     np.ascontiguousarray(geometry.triangles, "<i4").tobytes(),
                     b"" if vn is None else np.ascontiguousarray(vn, "<f8").tobytes()])


def unpack(digest: str, blob: bytes) -> MeshGeometry:
    """The geometry in ``blob``; :class:`MeshStoreError` when it is malformed or not ``digest``'s content."""
    head = len(MAGIC) + 16
    if blob[:len(MAGIC)] not in (MAGIC, MAGIC_SMOOTH) or len(blob) < head:
        raise MeshStoreError(f"{digest}: not a mesh-store blob")
    smooth = blob[:len(MAGIC)] == MAGIC_SMOOTH
    nv, nt = struct.unpack("<qq", blob[len(MAGIC):head])
    size = head + 24 * nv + 12 * nt + (24 * nv if smooth else 0)
    if len(blob) != size:
        raise MeshStoreError(f"{digest}: blob of {len(blob)} bytes, expected {size}")
    v = np.frombuffer(blob, "<f8", 3 * nv, head).reshape(nv, 3).astype(np.float64)
    t = np.frombuffer(blob, "<i4", 3 * nt, head + 24 * nv).reshape(nt, 3).astype(np.int32)
    vn = (np.frombuffer(blob, "<f8", 3 * nv, head + 24 * nv + 12 * nt).reshape(nv, 3).astype(np.float64)
          if smooth else None)
    if digest_of(v, t, vn) != digest:
        raise MeshStoreError(f"{digest}: the blob's content has another digest (corrupted in transport?)")
    v.setflags(write=False)
    t.setflags(write=False)
    if vn is not None:
        vn.setflags(write=False)
    return MeshGeometry(vertices=v, triangles=t, digest=digest, vertex_normals=vn)


def payloads(geometries: Iterable[MeshGeometry]) -> dict[str, bytes]:
    """{digest: bytes} of the distinct geometries (what a cell carries)."""
    return {g.digest: pack(g) for g in {g.digest: g for g in geometries}.values()}


def install(blobs: Mapping[str, bytes]) -> int:
    """Make every digest of ``blobs`` available in this process (worker side); returns how many were new."""
    new = 0
    for digest, blob in blobs.items():
        if get(digest) is None:
            put(unpack(digest, blob))
            new += 1
        else:
            put(get(digest))  # type: ignore[arg-type]  # refresh its place in the keep list
    return new
