#!/usr/bin/env python3
"""How long a million-triangle NFF takes to load: read, validate, hash (issue 26's size target: under 10 s).

    .venv/bin/python tools/nff_size_bench.py [--level 10] [--keep FILE]

Writes SPD's tetra at size ``level`` — a recursive tetrahedron: 4^(level − 1) tetrahedra of 4 triangles each, so
4^level triangles, every one a ``p 3`` printed with ``%g`` as SPD's lib does — generated with numpy (not SPD's
program), then times the reader (:func:`harness.scene.nff_format.nff_to_dict`, its polygons as arrays), the
validator (:func:`harness.scene.scene_from_dict`: every polygon's checks, vectorised) and
:meth:`Scene.content_hash`, and prints the peak resident memory of this process (``ru_maxrss``).
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def tetra_triangles(level: int) -> np.ndarray:
    """(4^level, 3, 3): the faces of 4^(level − 1) tetrahedra, SPD tetra's recursion (each tetrahedron → the 4 at
    its corners, half the size), counter-clockwise seen from outside."""
    s = 1.0 / np.sqrt(2.0)
    corners = np.array([[[1, 1, 1], [-1, -1, 1], [-1, 1, -1], [1, -1, -1]]], dtype=np.float64) * s
    for _ in range(level - 1):
        centre = corners  # (N, 4, 3) → (4N, 4, 3): the sub-tetrahedron at corner c = (corner c + all)/2
        corners = ((centre[:, :, None, :] + centre[:, None, :, :]) / 2.0).reshape(-1, 4, 3)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return corners[:, faces].reshape(-1, 3, 3)


def write_tetra(path: Path, level: int) -> int:
    tris = tetra_triangles(level)
    head = ("# tetra -s {level}: {n} triangles (numpy, rtbench tools/nff_size_bench.py)\nv\nfrom 1.022846 -3.177154 "
            "-2.174512\nat -0.004103 -0.009576 0.004103\nup -0.816497 -0.408248 0.408248\nangle 45\nhither 1\n"
            "resolution 512 512\nb 0.078 0.361 0.753\nl 1.86 8.7 -3.1\nf 1 0.75 0.33 1 0 100000 0 0\n")
    block = "p 3\n%g %g %g\n%g %g %g\n%g %g %g\n"
    with open(path, "w", encoding="ascii") as f:
        f.write(head.format(level=level, n=len(tris)))
        flat = tris.reshape(-1, 9)
        for a in range(0, len(flat), 65536):
            chunk = flat[a:a + 65536]
            f.write((block * len(chunk)) % tuple(chunk.ravel().tolist()))
    return len(tris)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", type=int, default=10)
    ap.add_argument("--keep", type=Path, help="write the NFF here (default: a temporary file)")
    args = ap.parse_args(argv)
    from harness.scene import scene_from_dict
    from harness.scene.nff_format import nff_to_dict

    with tempfile.TemporaryDirectory() as tmp:
        path = args.keep or Path(tmp) / f"tetra-{args.level}.nff"
        t = time.perf_counter()
        n = write_tetra(path, args.level)
        print(f"wrote {path}: {n} triangles, {path.stat().st_size / 1e6:.1f} MB in {time.perf_counter() - t:.1f} s")
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        t0 = time.perf_counter()
        text = path.read_text(encoding="utf-8")
        d, _ = nff_to_dict(text, str(path), default_name=path.stem, blocks=True)
        t1 = time.perf_counter()
        scene = scene_from_dict(d, str(path), source=path)
        t2 = time.perf_counter()
        h = scene.content_hash()
        t3 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"read {t1 - t0:.2f} s · validate {t2 - t1:.2f} s · hash {t3 - t2:.2f} s · total {t3 - t0:.2f} s "
          f"({len(scene.objects)} objects, hash {h[:12]}…); peak RSS {peak:.0f} MB ({base:.0f} MB before reading)")
    return 0 if t3 - t0 < 10.0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
