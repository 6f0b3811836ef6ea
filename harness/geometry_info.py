"""What a scene's geometry is, and which acceleration path the reference tracer took for it (issue 16).

:func:`geometry_summary` counts a scene's objects by type and its meshes' triangles (with the zero-area
triangles dropped when they were read: :mod:`harness.scene.mesh`); :func:`acceleration_info` keeps, from a reference
render's ``extra`` (``reference_tracer.render``'s ``info``: ``bvh``, ``bvh_nodes``, and whatever the tracer adds
about its acceleration structures: keys starting ``bvh``, ``accel``, ``mesh`` or ``triangle``), the path it
took. Both go into ``results.json`` ``scenes.<name>.geometry`` / ``.acceleration`` and the report's scene
header; :func:`describe` is that one line.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from harness.scene import Mesh, Scene

ACCEL_PREFIXES = ("bvh", "accel", "mesh", "triangle")


def geometry_summary(scene: Scene) -> dict[str, Any]:
    """``{"objects", "by_type": {type: n}, "triangles", "meshes": [{object, file, vertices, triangles,
    dropped, digest}]}``."""
    by_type: dict[str, int] = {}
    for o in scene.objects:
        by_type[o.type] = by_type.get(o.type, 0) + 1
    meshes = [{"object": k, "file": o.file, "vertices": o.geometry.vertex_count,
               "triangles": o.geometry.triangle_count, "dropped": o.geometry.dropped, "digest": o.geometry.digest}
              for k, o in scene.meshes()]
    return {"objects": len(scene.objects), "by_type": by_type, "triangles": scene.triangle_count,
            "meshes": meshes}


def acceleration_info(extra: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The acceleration-path keys of a reference render's ``extra`` (module doc), or None when it has none."""
    if not isinstance(extra, Mapping):
        return None
    out = {k: v for k, v in extra.items() if isinstance(k, str) and k.startswith(ACCEL_PREFIXES)}
    return out or None


def describe(geometry: Mapping[str, Any] | None, accel: Mapping[str, Any] | None) -> str:
    """One line: ``"3 objects (1 mesh, 2 sphere), 5 120 mesh triangles · reference: BVH over 5 122 primitives,
    917 nodes"`` (from ``accel`` = reference_tracer.pack.accel_path when the render reported it, else from
    ``bvh``/``bvh_nodes``)."""
    parts = []
    if isinstance(geometry, Mapping) and geometry.get("objects"):
        types = ", ".join(f"{n} {t}" for t, n in sorted((geometry.get("by_type") or {}).items()))
        s = f"{geometry['objects']} objects ({types})"
        if geometry.get("triangles"):
            s += f", {_thousands(geometry['triangles'])} mesh triangles"
            dropped = sum(int(m.get("dropped") or 0) for m in geometry.get("meshes") or [])
            if dropped:
                s += f" ({dropped} zero-area dropped)"
        parts.append(s)
    path_info = accel.get("accel") if isinstance(accel, Mapping) else None
    if isinstance(path_info, Mapping) and "path" in path_info:  # reference_tracer.pack.accel_path
        prims, nodes = path_info.get("primitives"), path_info.get("nodes")
        if path_info["path"] == "bvh":
            s = f"reference: BVH over {_thousands(prims)} primitives, {_thousands(nodes)} nodes"
            if int(path_info.get("leaf_lanes") or 1) > 1:
                s += f", leaves tested {path_info['leaf_lanes']} triangles at a time"
        else:
            s = f"reference: brute force over {_thousands(prims)} primitives"
            if path_info.get("threshold") is not None:
                s += f" (a BVH above {path_info['threshold']})"
        parts.append(s)
    elif isinstance(accel, Mapping) and "bvh" in accel:
        if accel.get("bvh"):
            nodes = accel.get("bvh_nodes")
            path = "BVH" + (f", {_thousands(nodes)} nodes" if isinstance(nodes, int) else "")
        else:
            path = "no BVH (linear scan)"
        more = ", ".join(f"{k} {v}" for k, v in accel.items() if k not in ("bvh", "bvh_nodes"))
        parts.append(f"reference: {path}" + (f"; {more}" if more else ""))
    return " · ".join(parts)


def _thousands(n: Any) -> str:
    return f"{int(n):,}".replace(",", "\u202f")  # a narrow no-break space, as the report's other figures


def mesh_notes(scene: Scene) -> list[str]:
    """One line per mesh that lost zero-area triangles when read (for ``rtbench validate``)."""
    return [f"object[{k}] ({o.file or 'inline mesh'}): {o.geometry.dropped} zero-area triangle"
            f"{'s' if o.geometry.dropped != 1 else ''} dropped, {o.geometry.triangle_count} kept"
            for k, o in scene.meshes() if isinstance(o, Mesh) and o.geometry.dropped]
