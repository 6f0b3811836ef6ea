"""Time to first hit on meshes: load + validate + build + trace, with bytes per triangle and peak RSS.

``python -m harness.bench.first_hit [--levels 3,4,5,6,7,8] [--precision float32]`` (run by ``rtbench bench
--first-hit``): for each displaced icosphere (:mod:`harness.bench.meshes`, 20·4^level triangles: 1.3 k … 1.3 M)
the parent writes a binary PLY (trimesh, not timed), then a **fresh child process** per mesh — so its peak RSS
is that mesh's — loads the reference kernels from numba's cache (timed apart: ``kernels_s``; a cold cache compiles
them) and then times, stage by stage, on the mesh:

* ``load``: read the PLY (``harness.scene.mesh.read_mesh_file``, trimesh; its own fallback to ``trimesh.load``
  when this checkout has no ``harness.scene.mesh``);
* ``validate``: ``harness.scene.mesh.build_geometry`` (finite vertices, indices in range, zero-area triangles
  dropped; the fallback: the same checks in numpy);
* ``build``: ``pack_scene`` — the packed arrays and the acceleration structure (BVH build + collapse);
* ``trace``: the closest hit of one ray through the mesh's centre (the first hit).

``first_hit_s`` is their sum. ``bytes_per_triangle`` = the packed scene's arrays (acceleration structure
included) / triangles; ``peak_rss_mib`` = the child's ``ru_maxrss`` (its whole life: Python, numba, the
kernels, the mesh in trimesh's, the loader's and the packer's arrays). One JSON object per line on stdout.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

#: the directory holding ``harness/`` and ``reference_tracer/``: the child's cwd and the first entry of its path
ROOT = Path(__file__).resolve().parents[2]
LEVELS = (3, 4, 5, 6, 7, 8)


def _load_validate(path: Path) -> tuple[np.ndarray, np.ndarray, float, float]:
    try:
        from harness.scene import mesh as hm
    except ImportError:  # a checkout without the mesh loader: trimesh and the same checks in numpy
        hm = None
    t0 = time.perf_counter()
    if hm is not None:
        verts, faces, _ = hm.read_mesh_file(path)
        t1 = time.perf_counter()
        geo, _ = hm.build_geometry(verts, faces, np.eye(4), where=str(path))
        v, f = np.asarray(geo.vertices), np.asarray(geo.triangles)
    else:
        import trimesh

        m = trimesh.load(str(path), process=False, force="mesh")
        verts, faces = np.asarray(m.vertices, np.float64), np.asarray(m.faces)
        t1 = time.perf_counter()
        if not np.isfinite(verts).all() or faces.min() < 0 or faces.max() >= len(verts):
            raise ValueError(f"{path}: invalid mesh")
        a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
        n = np.cross(b - a, c - a)
        v, f = verts, faces[np.einsum("ij,ij->i", n, n) > 0.0].astype(np.int32)
    t2 = time.perf_counter()
    return v, f, t1 - t0, t2 - t1


def child(path: Path, precision: str) -> dict[str, Any]:
    """One mesh in this (fresh) process: the stages' seconds, sizes and peak RSS (module docstring)."""
    sys.path.insert(0, str(ROOT))
    t0 = time.perf_counter()
    import reference_tracer as rt
    from reference_tracer.batch import closest_hit_batch
    from reference_tracer.pack import accel_path, pack_scene, packed_bytes

    rt.compile_kernels(precision, batch=True)
    kernels_s = time.perf_counter() - t0
    v, f, load_s, validate_s = _load_validate(path)
    t1 = time.perf_counter()
    ps = pack_scene({"material": {"m": {"color": [0.8, 0.8, 0.8]}},
                     "object": [{"type": "mesh", "vertices": v, "triangles": f, "material": "m"}]}, precision)
    t2 = time.perf_counter()
    dt = np.dtype(precision).type
    c = 0.5 * (v.min(axis=0) + v.max(axis=0))
    o = np.array([c + [0.0, 0.0, 10.0 * float(np.ptp(v, axis=0).max())]], dt)
    t, obj = closest_hit_batch(ps, o, np.array([[0.0, 0.0, -1.0]], dt))
    t3 = time.perf_counter()
    assert obj[0] == 0, "the first ray must hit the mesh"
    nbytes = packed_bytes(ps)
    return {"triangles": int(len(f)), "precision": precision, "kernels_s": kernels_s, "load_s": load_s,
            "validate_s": validate_s, "build_s": t2 - t1, "trace_s": t3 - t2,
            "first_hit_s": load_s + validate_s + (t3 - t1), "bytes_per_triangle": nbytes["total"] / len(f),
            "accel_bytes_per_triangle": nbytes["accel"] / len(f), "accel": accel_path(ps),
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def measure(levels: tuple[int, ...] = LEVELS, precision: str = "float32") -> list[dict[str, Any]]:
    """Write each mesh's PLY, run :func:`child` on it in a fresh process; the children's results."""
    sys.path.insert(0, str(ROOT))
    import trimesh

    from harness.bench.meshes import icosphere

    out = []
    with tempfile.TemporaryDirectory(prefix="rtbench-first-hit-") as tmp:
        for level in levels:
            v, f = icosphere(level)
            path = Path(tmp) / f"icosphere-{level}.ply"
            trimesh.Trimesh(v.astype(np.float32), f, process=False).export(str(path), encoding="binary")
            del v, f
            proc = subprocess.run([sys.executable, "-m", "harness.bench.first_hit", "--child", str(path),
                                   "--precision", precision], capture_output=True, text=True, check=False,
                                  cwd=str(ROOT))
            if proc.returncode != 0:
                raise RuntimeError(f"first-hit child failed on level {level}: {proc.stderr[-2000:]}")
            out.append({"level": level, **json.loads(proc.stdout.strip().splitlines()[-1])})
            path.unlink()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--levels", default=",".join(map(str, LEVELS)))
    parser.add_argument("--precision", default="float32", choices=("float32", "float64"))
    parser.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.precision)))
        return 0
    for row in measure(tuple(int(x) for x in args.levels.split(",")), args.precision):
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
