"""Generated test meshes (numpy, deterministic, no downloads) and a PLY/OBJ writer for them.

Every generator returns ``(vertices (V, 3) float64, triangles (T, 3) int32)`` with **outward,
counter-clockwise** triangles (geometric normal ``(b − a) × (c − a)``, right-handed) where the mesh is closed:

* :func:`icosphere` — the unit icosahedron subdivided ``level`` times (20·4^level triangles: level 5 = 20 480,
  level 8 = 1 310 720), vertices on the unit sphere; ``displace`` adds seeded radial noise (the issue's
  "displaced icosphere", so no two facets are alike);
* :func:`height_field` — an n×m grid over [−1, 1]² in the x–z plane with seeded noisy heights y (open, normals
  towards +y);
* :func:`thin_slab` — a closed box subdivided n×n per face, flattened to a thickness of ``thickness`` (a thin
  feature) with seeded in-plane jitter of 1e-7 × the side (many near-coplanar triangles);
* :func:`write_ply` / :func:`write_obj` — binary or ASCII PLY (float32 vertices, int32 indices), OBJ.

``tools/make_scenes.py`` (or ``python -m tests.meshgen``) regenerates the canonical scenes' mesh files
(scenes/meshes/*.ply); ``make_scenes.py --check`` verifies the committed files equal them byte for byte.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def icosphere(level: int, displace: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The subdivided unit icosahedron (module doc); ~1 s for level 8 (1.3 M triangles)."""
    p = (1.0 + 5.0 ** 0.5) / 2.0
    v = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p], [0, -1, -p],
                  [0, 1, -p], [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], np.float64)
    t = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
                  [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], np.int64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(level):
        edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        lo, hi = np.minimum(edges[:, 0], edges[:, 1]), np.maximum(edges[:, 0], edges[:, 1])
        uniq, inverse = np.unique(lo * len(v) + hi, return_inverse=True)  # 1-D keys: 10× faster than axis=0
        mid = v[uniq // len(v)] + v[uniq % len(v)]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = inverse.reshape(3, -1) + len(v)  # midpoint of edge (0,1), (1,2), (2,0) of each triangle
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        ab, bc, ca = m[0], m[1], m[2]
        t = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1),
                            np.stack([ab, bc, ca], 1)])
        v = np.concatenate([v, mid])
    if displace:
        v = v * (1.0 + displace * np.random.default_rng(seed).uniform(-1.0, 1.0, (len(v), 1)))
    return v, t.astype(np.int32)


def height_field(n: int, m: int | None = None, amplitude: float = 0.1, seed: int = 0,
                 noise: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """An (n × m)-cell grid, 2·n·m triangles, heights = amplitude·((1 − noise)·smooth bumps + noise·seeded
    uniform noise in [−1, 1]) (module doc)."""
    m = n if m is None else m
    xs, zs = np.meshgrid(np.linspace(-1.0, 1.0, n + 1), np.linspace(-1.0, 1.0, m + 1), indexing="ij")
    rng = np.random.default_rng(seed)
    y = amplitude * ((1.0 - noise) * np.sin(3.0 * xs) * np.cos(2.0 * zs) + noise * rng.uniform(-1.0, 1.0, xs.shape))
    v = np.stack([xs, y, zs], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a = (i * (m + 1) + j).ravel()
    b, c, d = a + (m + 1), a + (m + 1) + 1, a + 1  # (i+1, j), (i+1, j+1), (i, j+1)
    # counter-clockwise seen from +y: x → then z ↓ is clockwise from above, so a, d, c / a, c, b
    t = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])
    return v, t.astype(np.int32)


def thin_slab(n: int = 16, thickness: float = 1e-3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A closed box [−1, 1] × [−t/2, t/2] × [−1, 1], n×n quads per face (12·n² triangles, module doc)."""
    g = np.linspace(-1.0, 1.0, n + 1)
    verts, tris = [], []
    base = 0
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u_ax, v_ax = [(1, 2), (2, 0), (0, 1)][axis]
            uu, vv = np.meshgrid(g, g, indexing="ij")
            p = np.zeros(uu.shape + (3,))
            p[..., axis], p[..., u_ax], p[..., v_ax] = sign, uu, vv
            verts.append(p.reshape(-1, 3))
            i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
            a = (i * (n + 1) + j).ravel() + base
            b, c, d = a + (n + 1), a + (n + 1) + 1, a + 1
            # (u, v, axis) is right-handed: (b − a) × (d − a) = +axis direction
            q = [np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
            if sign < 0:
                q = [x[:, [0, 2, 1]] for x in q]
            tris += q
            base += (n + 1) ** 2
    v = np.concatenate(verts)
    t = np.concatenate(tris)
    # merge the face grids' shared border vertices (exact grid values: rounding is only a key)
    _, first, inverse = np.unique(np.round(v, 12), axis=0, return_index=True, return_inverse=True)
    v, t = v[first], inverse.ravel()[t]
    v[:, 1] *= thickness / 2.0
    v[:, [0, 2]] += 1e-7 * np.random.default_rng(seed).uniform(-1.0, 1.0, (len(v), 2))
    return v, t.astype(np.int32)


def write_ply(path: Path, vertices: np.ndarray, triangles: np.ndarray, binary: bool = True,
              normals: np.ndarray | None = None) -> None:
    """A PLY file with float32 x, y, z (and nx, ny, nz when ``normals`` are given) and uchar-count int32
    vertex_indices (little-endian when binary)."""
    v = np.asarray(vertices, np.float32)
    if normals is not None:
        v = np.concatenate([v, np.asarray(normals, np.float32)], axis=1)
    t = np.asarray(triangles, np.int32)
    props = ["x", "y", "z"] + (["nx", "ny", "nz"] if normals is not None else [])
    head = ["ply", "format binary_little_endian 1.0" if binary else "format ascii 1.0",
            f"element vertex {len(v)}", *(f"property float {p}" for p in props),
            f"element face {len(t)}", "property list uchar int vertex_indices", "end_header"]
    with open(path, "wb") as fh:
        fh.write(("\n".join(head) + "\n").encode())
        if binary:
            fh.write(np.ascontiguousarray(v).astype("<f4").tobytes())
            rec = np.zeros(len(t), dtype=[("n", "u1"), ("i", "<i4", 3)])
            rec["n"], rec["i"] = 3, t
            fh.write(rec.tobytes())
        else:
            fh.write("".join(" ".join(repr(x) for x in row) + "\n" for row in v.tolist()).encode())  # exact
            fh.write("".join(f"3 {a} {b} {c}\n" for a, b, c in t.tolist()).encode())


def write_obj(path: Path, vertices: np.ndarray, triangles: np.ndarray, normals: np.ndarray | None = None) -> None:
    """An OBJ file (1-based indices); vertices (and ``vn`` normals, one per vertex, ``f a//a …``) written as
    their float32 values."""
    v = np.asarray(vertices, np.float32).astype(np.float64)
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
    if normals is None:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(triangles).tolist()]
    else:
        n = np.asarray(normals, np.float32).astype(np.float64)
        lines += [f"vn {x!r} {y!r} {z!r}" for x, y, z in n.tolist()]
        lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}"
                  for a, b, c in np.asarray(triangles).tolist()]
    Path(path).write_text("\n".join(lines) + "\n")


#: The canonical scenes' mesh files: name → generator (scenes/meshes/NAME.ply, binary).
CANONICAL_MESHES = {
    "icosphere-l4": lambda: icosphere(4, displace=0.0),  # 5 120 triangles: the glass mesh
    # 3 200 triangles: the mirror mesh. Gentle ripples (noise 5 %): where the engines' float32/float64 rays
    # fall on different sides of a shared edge, the two facets' normals differ by ~1°, not tens of degrees —
    # with 50 % noise (dihedral angles of tens of degrees and facets reflecting into each other) Mitsuba's
    # float32 reflections flipped to other objects at 3 of 76 800 pixels (66 dB, one ray count off).
    "ripples-40": lambda: height_field(40, amplitude=0.12, seed=7, noise=0.05),
}


def canonical_bytes() -> dict[str, bytes]:
    """name → the binary PLY bytes of each canonical mesh (what :func:`write_canonical` writes)."""
    import tempfile

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, gen in CANONICAL_MESHES.items():
            v, t = gen()
            write_ply(Path(tmp) / "m.ply", v, t, binary=True)
            out[name] = (Path(tmp) / "m.ply").read_bytes()
    return out


def write_canonical(directory: Path = ROOT / "scenes" / "meshes") -> list[Path]:
    """Write scenes/meshes/NAME.ply for every :data:`CANONICAL_MESHES` entry (tools/make_scenes.py calls it)."""
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for name, data in canonical_bytes().items():
        path = directory / f"{name}.ply"
        path.write_bytes(data)
        out.append(path)
    return out


if __name__ == "__main__":
    for p in write_canonical():
        print(p)
