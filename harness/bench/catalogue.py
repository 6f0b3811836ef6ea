"""The benchmarks of the throughput gate: what each one times, on which inputs, and how its output is checked.

One :class:`Benchmark` per row of ``rtbench bench``. Its inputs are regenerated from fixed seeds by
:func:`make_inputs` in every process that needs them (the head worker, the base worker, the Mitsuba peer and
the driver's oracle), so every process times and checks the very same rays; :func:`input_hash` of them is
compared across the processes and printed in the JSON.

Ray sets (see :mod:`~harness.bench.kit`): about half of the rays hit the target, so the hit/miss branch is exercised
both ways. Sizes are per configuration (``quick`` for CI, ``full`` for the figures of the targets).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from harness.bench import kit as B
from harness.bench import meshes as BM


@dataclass(frozen=True)
class Benchmark:
    """``name`` is the row name; ``kernel`` the :mod:`reference_tracer.bench_entry` kernel it times; ``peer``
    says what Mitsuba runs on the same rays (None: Mitsuba has no counterpart)."""

    name: str
    kernel: str
    dtype: str
    objects: int
    peer: str | None
    description: str
    configs: tuple[str, ...] = ("quick", "full")
    mesh: str = ""  # the benchmark mesh (harness.bench.meshes.MESH_LEVELS key) of a mesh-* kernel
    rays: str = ""  # its ray set: coherent | incoherent | shadow


#: quick: sized so each timed call lasts a few ms on one core; full: 1 M rays (the targets' configuration)
RAYS = {"quick": {"rays": 1 << 17, "shadow": 1 << 15, "scaling": {1: 1 << 17, 10: 1 << 17, 100: 1 << 16,
                                                                  1000: 1 << 15}, "frame": 96, "mesh": 1 << 15},
        "full": {"rays": 1 << 20, "shadow": 1 << 20, "scaling": {1: 1 << 20, 10: 1 << 20, 100: 1 << 20,
                                                                 1000: 1 << 20}, "frame": 512, "mesh": 1 << 20}}

SCALING_COUNTS = (1, 10, 100, 1000)
#: the benchmark meshes (harness.bench.meshes.MESH_LEVELS) and their triangle counts; the quick (CI) configuration
#: runs only the small ones
MESH_TRIANGLES = {"1k": 1280, "20k": 20480, "330k": 327680, "1m": 1310720}
QUICK_MESHES = ("20k",)

BENCHMARKS: tuple[Benchmark, ...] = (
    *(Benchmark(f"sphere[{form}-{dt}]", "sphere", dt, 1, "sphere",
                f"1 unit sphere, {form} quadratic, {dt}") for form in ("robust", "textbook")
      for dt in ("float32", "float64")),
    Benchmark("plane", "plane", "float32", 1, "plane", "the plane y = 0, rays in random directions"),
    Benchmark("polygon[convex]", "polygon", "float32", 1, "polygon", "a convex hexagon in z = 0"),
    Benchmark("polygon[concave]", "polygon", "float32", 1, "polygon", "a concave 8-gon in z = 0"),
    Benchmark("triangle", "triangle", "float32", 1, "triangle", "one triangle, watertight test"),
    Benchmark("cone[cylinder]", "cone", "float32", 1, None, "an open cylinder (r = 1, axis y ∈ [−1, 1]), "
              "rays from all sides"),
    Benchmark("cone[true]", "cone", "float32", 1, None, "an open true cone (base r = 1 at y = −1, apex at y = 1)"),
    Benchmark("any-hit-shadow", "any-hit", "float32", 10, "any-hit",
              "shadow rays from the floor to a light, 10 spheres, early exit"),
    *(Benchmark(f"closest-hit[{n}]", "closest-hit", "float32", n, "closest-hit",
                f"closest hit against {n} spheres (BVH above the tracer's threshold)") for n in SCALING_COUNTS),
    Benchmark("frame", "frame", "float64", 4, None,
              "a whole frame: mirror, glass and diffuse spheres on a plane, 2 lights, depth 4"),
    *(Benchmark(f"mesh[{m}-{r}]", "mesh-closest", "float32", MESH_TRIANGLES[m], "mesh-closest",
                f"closest hit, {r} rays, displaced icosphere of {MESH_TRIANGLES[m]} triangles",
                configs=("quick", "full") if m in QUICK_MESHES else ("full",), mesh=m, rays=r)
      for m in MESH_TRIANGLES for r in ("coherent", "incoherent")),
    *(Benchmark(f"mesh-shadow[{m}-{kind}]", "mesh-any-hit" if kind == "any-hit" else "mesh-closest", "float32",
                MESH_TRIANGLES[m], "mesh-any-hit" if kind == "any-hit" else "mesh-closest",
                f"shadow rays from the mesh to a light (~half blocked), {kind}, {MESH_TRIANGLES[m]} triangles",
                configs=("quick", "full") if m in QUICK_MESHES else ("full",), mesh=m, rays="shadow")
      for m in ("20k", "330k") for kind in ("any-hit", "closest")),
    # issue 26: closest hit on a smooth mesh plus the shading normal N_s at each hit (no Mitsuba counterpart
    # timed: its ray_intersect computes sh_frame in the same call, a different workload)
    Benchmark("mesh-smooth[20k-coherent]", "mesh-smooth-closest", "float32", MESH_TRIANGLES["20k"], None,
              "closest hit + interpolated shading normal, coherent rays, displaced icosphere of 20 480 smooth "
              "triangles (radial vertex normals of unequal raw lengths)", mesh="20k", rays="coherent"),
)
BY_NAME = {b.name: b for b in BENCHMARKS}


def benchmarks(config: str) -> tuple[Benchmark, ...]:
    """The benchmarks of configuration ``config`` (quick | full): the big meshes run in the full one only."""
    return tuple(b for b in BENCHMARKS if config in b.configs)


_MESH_CACHE: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def mesh(key: str) -> tuple[np.ndarray, np.ndarray]:
    """The benchmark mesh ``key`` (vertices float64, triangles int32), generated once per process."""
    if key not in _MESH_CACHE:
        _MESH_CACHE[key] = BM.icosphere(BM.MESH_LEVELS[key])
    return _MESH_CACHE[key]


def smooth_normals(v: np.ndarray) -> np.ndarray:
    """Raw vertex normals of a benchmark mesh: the radial direction from its box centre, scaled by
    0.5 … 2.9 by vertex index (unequal lengths: the kernel must normalise each)."""
    c = 0.5 * (v.min(axis=0) + v.max(axis=0))
    r = v - c
    return r / np.linalg.norm(r, axis=1, keepdims=True) * (0.5 + 0.6 * (np.arange(len(v)) % 5))[:, None]


def frame_size(config: str) -> int:
    return int(RAYS[config]["frame"])


def make_inputs(name: str, config: str, *, frame_scene: dict[str, Any] | None = None,
                threads: int = 1) -> dict[str, Any]:
    """The inputs of benchmark ``name`` in ``config`` (deterministic: fixed seeds). ``frame_scene`` is the
    normalised scene dict of the frame benchmark (the driver normalises it once and sends it)."""
    b = BY_NAME[name]
    sizes = RAYS[config]
    dt = np.dtype(b.dtype).type
    if b.kernel == "sphere":
        o, d = B.sphere_rays(sizes["rays"], dt)
        return {"origins": o, "dirs": d, "center": np.zeros(3), "radius": 1.0,
                "textbook": name.startswith("sphere[textbook")}
    if b.kernel == "plane":
        o, d = B.plane_rays(sizes["rays"], dt)
        return {"origins": o, "dirs": d, "point": np.zeros(3), "normal": np.array([0.0, 1.0, 0.0])}
    if b.kernel == "polygon":
        o, d = B.polygon_rays(sizes["rays"], dt)
        verts = B.CONVEX_POLYGON if "convex" in name else B.CONCAVE_POLYGON
        verts = np.asarray(verts, dt).astype(np.float64)
        return {"origins": o, "dirs": d, "vertices": verts, "normal": B.newell_normal(verts)}
    if b.kernel == "cone":
        o, d = B.cone_rays(sizes["rays"], dt)
        base, rb, apex, ra = B.CONES[name[len("cone["):-1]]
        return {"origins": o, "dirs": d, "base": np.asarray(base), "base_radius": rb, "apex": np.asarray(apex),
                "apex_radius": ra}
    if b.kernel == "triangle":
        o, d = B.polygon_rays(sizes["rays"], dt)
        return {"origins": o, "dirs": d, "vertices": np.asarray(B.TRIANGLE, np.float64)}
    if b.kernel == "any-hit":
        o, d, tmax = B.shadow_rays(sizes["shadow"], dtype=dt)
        centers, radii = B.shadow_blockers()
        return {"origins": o, "dirs": d, "tmax": tmax, "scene": B.spheres_scene(centers, radii),
                "centers": centers, "radii": radii}
    if b.kernel == "closest-hit":
        o, d = B.scaling_rays(sizes["scaling"][b.objects], dt)
        centers, radii = B.random_spheres(b.objects)
        return {"origins": o, "dirs": d, "scene": B.spheres_scene(centers, radii), "centers": centers,
                "radii": radii}
    if b.kernel == "mesh-smooth-closest":
        v, f = mesh(b.mesh)
        o, d = BM.primary_rays(v, sizes["mesh"], dt)
        return {"origins": o, "dirs": d, "vertices": v, "triangles": f, "normals": smooth_normals(v)}
    if b.kernel in ("mesh-closest", "mesh-any-hit"):
        v, f = mesh(b.mesh)
        n = sizes["mesh"]
        if b.rays == "shadow":
            o, d, tmax = BM.shadow_rays(v, f, n, dt)
            return {"origins": o, "dirs": d, "tmax": tmax, "vertices": v, "triangles": f}
        o, d = (BM.primary_rays if b.rays == "coherent" else BM.incoherent_rays)(v, n, dt)
        return {"origins": o, "dirs": d, "vertices": v, "triangles": f}
    if b.kernel == "frame":
        if frame_scene is None:
            raise ValueError("frame: the driver must pass the normalised frame scene")
        return {"scene": frame_scene, "precision": b.dtype, "threads": threads}
    raise ValueError(f"unknown benchmark {name!r}")


def n_rays(name: str, inputs: dict[str, Any]) -> int:
    """Rays of one call: the ray arrays' length, or the pixels × samples of a frame (primary rays)."""
    if BY_NAME[name].kernel == "frame":
        cam = inputs["scene"]["camera"]
        return int(cam["width"]) * int(cam["height"]) * int(cam.get("samples", 1)) ** 2
    return int(inputs["origins"].shape[0])


def input_hash(inputs: dict[str, Any]) -> str:
    """SHA-256 (16 hex digits) over the inputs' arrays and scalars in key order (``threads`` excluded): two
    processes with the same hash timed the same work."""
    h = hashlib.sha256()
    for key in sorted(inputs):
        if key == "threads":
            continue
        value = inputs[key]
        h.update(key.encode())
        if isinstance(value, np.ndarray):
            h.update(str(value.dtype).encode() + str(value.shape).encode())
            h.update(np.ascontiguousarray(value).tobytes())
        else:
            h.update(repr(_canonical(value)).encode())
    return h.hexdigest()[:16]


def _canonical(value: Any) -> Any:
    if isinstance(value, dict):
        return sorted((k, _canonical(v)) for k, v in value.items())
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, float):
        return float(value).hex()
    return value


def bytes_per_ray(name: str) -> int | None:
    """Bytes a kernel must stream per ray: 6 ray components read + one ``t`` written (7 values); any-hit reads
    its tmax and writes a 1-byte bool instead of a ``t`` (7 values + 1 B), closest-hit also writes its int32
    object id (+4 B); None for a frame (not a streaming workload)."""
    b = BY_NAME[name]
    if b.kernel == "frame":
        return None
    size = np.dtype(b.dtype).itemsize
    return 7 * size + {"any-hit": 1, "closest-hit": 4, "mesh-any-hit": 1, "mesh-closest": 8,
                       "mesh-smooth-closest": 8 + 3 * size}.get(b.kernel, 0)
