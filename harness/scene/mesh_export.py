"""Meshes as files, for programs that read a scene from disk (command engines, a scene handed to a user).

On a render worker a scene's meshes exist only as geometry (they travelled in the cell, :mod:`harness.scene.mesh_store`;
the worker has no copy of the original file, and ``Scene.referenced_files()`` of a scene parsed from a cell's
TOML is empty). :func:`export_meshes` writes each mesh's **world-space** geometry (the transform already
applied) as a binary little-endian PLY with ``double`` x, y, z (exact: no rounding of the float64 vertices the
reference tracer sees) and ``int`` vertex indices in the scene's triangle order (winding kept: normal
``(b − a) × (c − a)``), named by digest (``meshes/<16 hex digits>.ply``: the same mesh is written once).
:func:`file_form_dict` is ``Scene.to_dict()`` with each mesh's arrays replaced by ``"file"`` (relative to the
directory written into; no transform key: the file is already in world space), JSON-serialisable;
:func:`file_form_toml` is that as a scene file. rtbench reading such a scene back rounds the vertices to
float32 like any mesh file (:mod:`harness.scene.mesh`): exact when they were float32 values to begin with.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from harness.scene import Scene, dict_to_toml
from harness.scene.mesh import MeshGeometry

MESH_DIR = "meshes"


def write_ply(path: Path, geometry: MeshGeometry) -> None:
    """A binary PLY of ``geometry`` (module doc)."""
    v = np.ascontiguousarray(geometry.vertices, "<f8")
    props = ["x", "y", "z"]
    if geometry.vertex_normals is not None:  # a smooth mesh: its raw world vertex normals after x y z
        v = np.ascontiguousarray(np.concatenate([v, geometry.vertex_normals], axis=1), "<f8")
        props += ["nx", "ny", "nz"]
    t = geometry.triangles
    head = ["ply", "format binary_little_endian 1.0", "comment rtbench world-space mesh " + geometry.digest,
            f"element vertex {len(v)}", *(f"property double {p}" for p in props),
            f"element face {len(t)}", "property list uchar int vertex_indices", "end_header"]
    rec = np.zeros(len(t), dtype=[("n", "u1"), ("i", "<i4", 3)])
    rec["n"], rec["i"] = 3, t
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(("\n".join(head) + "\n").encode())
        fh.write(v.tobytes())
        fh.write(rec.tobytes())
    tmp.replace(path)


def mesh_files(scene: Scene) -> dict[int, str]:
    """Object index → the relative file name :func:`export_meshes` gives each mesh (named by digest), without
    writing anything (the engine inputs a report shows name the files before a render writes them)."""
    return {k: f"{MESH_DIR}/{o.geometry.digest.removeprefix('sha256:')[:16]}.ply" for k, o in scene.meshes()}


def export_meshes(scene: Scene, directory: Path) -> dict[int, str]:
    """Write every mesh of ``scene`` under ``directory`` (module doc); object index → file, relative."""
    out = mesh_files(scene)
    geometry = dict(scene.meshes())
    written: set[str] = set()
    for k, rel in out.items():
        if rel not in written:
            write_ply(Path(directory) / rel, geometry[k].geometry)
            written.add(rel)
    return out


def file_form_dict(scene: Scene, files: dict[int, str]) -> dict[str, Any]:
    """``scene.to_dict()`` with every mesh as ``{"type": "mesh", "file", "material", "triangle_materials"?}``
    (``files`` from :func:`export_meshes`)."""
    d = scene.to_dict()
    for k, o in enumerate(d["object"]):
        if o["type"] == "mesh":
            new: dict[str, Any] = {"type": "mesh", "file": files[k], "material": o["material"]}
            if "normals" in o:  # the PLY holds nx ny nz (raw)
                new["smooth"] = True
            if "triangle_materials" in o:
                new["triangle_materials"] = list(o["triangle_materials"])
            d["object"][k] = new
    return d


def file_form_toml(scene: Scene, files: dict[int, str]) -> str:
    """:func:`file_form_dict` as a scene file."""
    return dict_to_toml(file_form_dict(scene, files))
