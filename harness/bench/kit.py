"""Shared pieces of the intersection-throughput benchmarks: ray sets, scenes, the yardsticks and the DRAM bound.

Everything a benchmark needs except the timing itself lives here (the timing is :mod:`harness.bench.driver`'s,
the kernels are ``reference_tracer.bench_entry``'s).

* **Ray sets** (:func:`sphere_rays`, :func:`plane_rays`, ...) are deterministic (seeded) ``(N, 3)``
  C-contiguous (AoS) origin and direction arrays — the layout of ``reference_tracer``'s batch kernels in the
  requested dtype; about half of the rays hit the target.
* **The yardsticks**: :func:`copy_bound` streams the bytes a ray kernel must touch (reads the 6 ray
  components, writes one value per ray) and does nothing else — the kernel of :func:`dram_bound`;
  :func:`compute_bound` does 4 analytic ray–sphere tests per ray in registers (a compute yardstick). Both are
  information (× bound, × compute), never the gate.
* **The DRAM bound** (:func:`dram_bound`): the streaming bandwidth of this machine at the kernel's thread count,
  measured on working sets several times larger than the last-level cache, so that it is a bound on any kernel
  that streams its rays from memory (see its docstring).
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numba as nb
import numpy as np

# ---------------------------------------------------------------------------------------------------------
# Ray sets


def _aos(v: np.ndarray, dtype: type) -> np.ndarray:
    """``(N, 3)`` rows as the C-contiguous AoS array of ``dtype`` (the reference tracer's batch layout)."""
    return np.ascontiguousarray(v, dtype)


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def sphere_rays(n: int, dtype: type = np.float32, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``n`` rays from ``(0, 0, 5)`` in a cone around ``−z``; about half hit the unit sphere at the origin."""
    rng = np.random.default_rng(seed)
    o = np.zeros((n, 3), np.float64)
    o[:, 2] = 5.0
    # aim at a disc of radius 1.4 in the z = 0 plane: hit fraction ≈ (1/1.4)² ≈ 0.5
    r = 1.4 * np.sqrt(rng.random(n))
    phi = rng.random(n) * 2 * math.pi
    target = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros(n)], axis=1)
    d = _unit_rows(target - o)
    return _aos(o, dtype), _aos(d, dtype)


def plane_rays(n: int, dtype: type = np.float32, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """``n`` rays from ``(0, 1, 3)`` in uniformly random directions (about half hit the plane ``y = 0``)."""
    rng = np.random.default_rng(seed)
    o = np.tile(np.array([0.0, 1.0, 3.0]), (n, 1))
    d = _unit_rows(rng.normal(size=(n, 3)))
    return _aos(o, dtype), _aos(d, dtype)


def polygon_rays(n: int, dtype: type = np.float32, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """``n`` rays from ``(0, 0, 4)`` at points of the square ``[−1.2, 1.2]²`` of ``z = 0`` (the polygons')."""
    rng = np.random.default_rng(seed)
    o = np.tile(np.array([0.0, 0.0, 4.0]), (n, 1))
    target = np.zeros((n, 3))
    target[:, :2] = rng.uniform(-1.2, 1.2, size=(n, 2))
    d = _unit_rows(target - o)
    return _aos(o, dtype), _aos(d, dtype)


def cone_rays(n: int, dtype: type = np.float32, seed: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """``n`` rays from random points of the sphere of radius 4 about the origin towards random points of the cube
    ``[−1.3, 1.3]³``: the cone benchmarks' primitives (axis y from −1 to 1, radius ≤ 1) are hit from outside, at
    grazing angles and through their open ends (more than half hit)."""
    rng = np.random.default_rng(seed)
    o = 4.0 * _unit_rows(rng.normal(size=(n, 3)))
    target = rng.uniform(-1.3, 1.3, size=(n, 3))
    d = _unit_rows(target - o)
    return _aos(o, dtype), _aos(d, dtype)


#: The cone benchmarks' primitives: (base, base_radius, apex, apex_radius), axis y from −1 to 1.
CONES = {"cylinder": ((0.0, -1.0, 0.0), 1.0, (0.0, 1.0, 0.0), 1.0),
         "true": ((0.0, -1.0, 0.0), 1.0, (0.0, 1.0, 0.0), 0.0)}


#: A convex hexagon and a concave 8-vertex star-like "L + notch" polygon, both in ``z = 0``, facing ``+z``.
CONVEX_POLYGON = np.array([[math.cos(a), math.sin(a), 0.0] for a in np.linspace(0, 2 * math.pi, 7)[:-1]])
CONCAVE_POLYGON = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [0.3, 1.0, 0.0],
                            [0.3, -0.2, 0.0], [-0.3, -0.2, 0.0], [-0.3, 1.0, 0.0], [-1.0, 1.0, 0.0]])
TRIANGLE = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.2, 0.0]])


def random_spheres(count: int, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """``count`` spheres in the cube ``[−10, 10]³`` whose total cross-section is about constant in ``count``.

    The radius falls as ``count^(-1/2)`` so that roughly the same fraction of the scaling rays hits something
    whatever the count: cost growth then measures the search, not a changing hit rate.
    """
    rng = np.random.default_rng(seed)
    if count == 1:
        return np.zeros((1, 3)), np.array([3.0])
    centers = rng.uniform(-10.0, 10.0, size=(count, 3))
    radii = np.full(count, 3.0 / math.sqrt(count))
    return centers, radii


def scaling_rays(n: int, dtype: type = np.float32, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """``n`` rays from ``(0, 0, 30)`` towards points of the square ``[−10, 10]²`` in ``z = 0``."""
    rng = np.random.default_rng(seed)
    o = np.tile(np.array([0.0, 0.0, 30.0]), (n, 1))
    target = np.zeros((n, 3))
    target[:, :2] = rng.uniform(-10.0, 10.0, size=(n, 2))
    d = _unit_rows(target - o)
    return _aos(o, dtype), _aos(d, dtype)


def shadow_rays(n: int, light: tuple[float, float, float] = (4.0, 8.0, 3.0), dtype: type = np.float32,
                seed: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shadow rays from points on the floor ``y = 0`` (square ``[−3, 3]²``) to a point light.

    Returns ``(origins, unit directions, tmax = distance to the light)``: an any-hit query per ray.
    """
    rng = np.random.default_rng(seed)
    o = np.zeros((n, 3))
    o[:, 0] = rng.uniform(-3.0, 3.0, n)
    o[:, 2] = rng.uniform(-3.0, 3.0, n)
    to_light = np.asarray(light)[None, :] - o
    dist = np.linalg.norm(to_light, axis=1)
    d = to_light / dist[:, None]
    return (_aos(o, dtype), _aos(d, dtype),
            np.ascontiguousarray(dist, dtype))


#: The blockers of the shadow benchmark: the canonical scene's three spheres plus a ring of small ones.
def shadow_blockers() -> tuple[np.ndarray, np.ndarray]:
    centers = [[-1.2, 1.0, 0.0], [1.2, 1.0, 0.0], [0.0, 0.6, 1.5]]
    radii = [1.0, 1.0, 0.6]
    for k in range(7):
        a = 2 * math.pi * k / 7
        centers.append([2.5 * math.cos(a), 0.3, 2.5 * math.sin(a)])
        radii.append(0.3)
    return np.array(centers), np.array(radii)


# ---------------------------------------------------------------------------------------------------------
# Calibration: the memory-bandwidth bound


@nb.njit(parallel=True, cache=True, error_model="numpy")
def _copy_bound(o: np.ndarray, d: np.ndarray, out: np.ndarray) -> None:
    for i in nb.prange(o.shape[0]):
        out[i] = o[i, 0] + o[i, 1] + o[i, 2] + d[i, 0] + d[i, 1] + d[i, 2]


def copy_bound(o: np.ndarray, d: np.ndarray, out: np.ndarray) -> None:
    """The calibration kernel: read every ray component once, write one value per ray; no other work."""
    _copy_bound(o, d, out)


#: the compute calibration's spheres (centre x, y, z, radius): fixed, so the work per ray never changes
_CALIB_SPHERES = np.array([[0.0, 0.0, 0.0, 1.0], [0.5, 0.3, -1.0, 0.7], [-0.6, -0.2, -2.0, 1.2],
                           [0.2, -0.5, 1.0, 0.4]])


@nb.njit(parallel=True, cache=True, error_model="numpy")
def _compute_bound(o: np.ndarray, d: np.ndarray, spheres: np.ndarray, out: np.ndarray) -> None:
    for i in nb.prange(o.shape[0]):
        best = np.inf
        for k in range(spheres.shape[0]):
            fx = o[i, 0] - spheres[k, 0]
            fy = o[i, 1] - spheres[k, 1]
            fz = o[i, 2] - spheres[k, 2]
            r = spheres[k, 3]
            a = d[i, 0] * d[i, 0] + d[i, 1] * d[i, 1] + d[i, 2] * d[i, 2]
            hb = fx * d[i, 0] + fy * d[i, 1] + fz * d[i, 2]
            s = hb / a
            lx = fx - s * d[i, 0]
            ly = fy - s * d[i, 1]
            lz = fz - s * d[i, 2]
            disc = a * (r * r - (lx * lx + ly * ly + lz * lz))
            if disc >= 0.0:
                sq = np.sqrt(disc)
                q = -hb - sq if hb > 0 else -hb + sq
                t = min(q / a, (fx * fx + fy * fy + fz * fz - r * r) / q)
                if 0.0 < t < best:
                    best = t
        out[i] = best


def compute_bound(o: np.ndarray, d: np.ndarray, out: np.ndarray) -> None:
    """The compute calibration: 4 analytic ray–sphere tests per ray in registers (fixed spheres), same rays.

    Not a bound but a yardstick of compute-bound numba code: other users' load slows it the way it slows the
    intersection kernels (the streaming copy reacts differently: it is limited by caches and memory), so the
    ratio to it (``ratio_to_compute``) is the steadier normalised figure for compute-bound kernels."""
    _compute_bound(o, d, _CALIB_SPHERES.astype(o.dtype), out)


def llc_bytes() -> int:
    """Size of the largest (last-level) CPU cache from sysfs; 32 MiB when the machine does not say."""
    best = 0
    base = "/sys/devices/system/cpu/cpu0/cache"
    try:
        for entry in os.listdir(base):
            if not entry.startswith("index"):
                continue
            with open(os.path.join(base, entry, "size")) as f:
                raw = f.read().strip().upper()
            mult = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}.get(raw[-1:], 1)
            best = max(best, int(raw.rstrip("KMG")) * mult)
    except (OSError, ValueError):
        pass
    return best or 32 << 20


#: the bound's working set, in multiples of the last-level cache: 4× so that at most a quarter of it can be
#: served from cache on any replacement policy
DRAM_WORKING_SET_LLC = 4
#: at least this many bytes whatever the cache size says
DRAM_WORKING_SET_MIN = 64 << 20


def dram_bound(dtype: str = "float32", repeats: int = 5) -> dict[str, Any]:
    """DRAM streaming bandwidth (bytes/s) of a ray kernel's access pattern at numba's current thread count.

    The pattern is a ray kernel's: read the 6 components of a ray, write one value of the rays' dtype
    (``7 · itemsize`` bytes per ray, :func:`bytes_per_ray`). The working set is
    ``max(DRAM_WORKING_SET_LLC · LLC, DRAM_WORKING_SET_MIN)`` bytes, so the data streams from DRAM, not from a
    cache. Two implementations, best of ``repeats`` each, and the faster one is the bound: numba's ``prange``
    copy (:func:`copy_bound`, the thread count of the kernel under test) and numpy's row reduction of an
    ``(N, 6)`` array into ``(N,)`` (one thread). A kernel measured above the bound is a measurement error
    (its data did not stream from DRAM, or the clock is wrong), and the driver says so.
    """
    dt = np.dtype(dtype)
    per_ray = bytes_per_ray(dt)
    working = max(DRAM_WORKING_SET_LLC * llc_bytes(), DRAM_WORKING_SET_MIN)
    n = working // per_ray + 1
    rng = np.random.default_rng(11)
    o = rng.random((n, 3)).astype(dt)
    d = rng.random((n, 3)).astype(dt)
    od = np.concatenate([o, d], axis=1)
    out = np.empty(n, dt)
    copy_bound(o[:16], d[:16], out[:16])  # compile
    best = {"numba": math.inf, "numpy": math.inf}
    for _ in range(repeats):
        t0 = time.perf_counter()
        copy_bound(o, d, out)
        best["numba"] = min(best["numba"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        np.sum(od, axis=1, out=out)
        best["numpy"] = min(best["numpy"], time.perf_counter() - t0)
    method = min(best, key=lambda k: best[k])
    return {"bytes_per_s": n * per_ray / best[method], "method": method, "working_set_bytes": int(n * per_ray),
            "llc_bytes": llc_bytes(), "threads": nb.get_num_threads(),
            "seconds": {k: v for k, v in best.items()}}


def bytes_per_ray(dtype: Any) -> int:
    """Bytes the bound streams per ray: 6 components read + 1 value written."""
    return 7 * np.dtype(dtype).itemsize


def spheres_scene(centers: np.ndarray, radii: np.ndarray) -> dict[str, Any]:
    """A scene dict (TOML schema) of the given spheres, for ``reference_tracer.pack_scene``."""
    return {
        "scene": {"name": "bench-spheres", "max_depth": 1},
        "camera": {"eye": [0.0, 0.0, 30.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                   "width": 8, "height": 8, "samples": 1},
        "light": [],
        "material": {"m": {"color": [0.5, 0.5, 0.5], "ka": 0.1, "kd": 0.7, "ks": 0.0, "n": 10.0, "kr": 0.0,
                           "kt": 0.0, "ior": 1.0}},
        "object": [{"type": "sphere", "center": [float(x) for x in c], "radius": float(r), "material": "m"}
                   for c, r in zip(centers, radii, strict=True)],
    }


def newell_normal(verts: np.ndarray) -> np.ndarray:
    """Unit normal of a planar polygon by Newell's method (right-hand rule over the vertex order)."""
    n = np.zeros(3)
    m = len(verts)
    for i in range(m):
        a, b = verts[i], verts[(i + 1) % m]
        n += [(a[1] - b[1]) * (a[2] + b[2]), (a[2] - b[2]) * (a[0] + b[0]), (a[0] - b[0]) * (a[1] + b[1])]
    return n / np.linalg.norm(n)


# ---------------------------------------------------------------------------------------------------------
# The canonical frame


def frame_scene(size: int) -> dict[str, Any]:
    """The canonical benchmark scene (TOML-schema dict): a mirror, a glass and a diffuse sphere on a plane,
    two
    point lights, max_depth 4, ``size × size`` pixels, one sample per pixel."""
    return {
        "scene": {"name": "bench-frame", "max_depth": 4, "ambient": [0.1, 0.1, 0.1],
                  "background": [0.05, 0.05, 0.1],
                  "description": "Benchmark frame: mirror, glass, diffuse sphere on a plane, two lights."},
        "camera": {"eye": [0.0, 2.0, 7.0], "look_at": [0.0, 0.8, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                   "width": size, "height": size, "samples": 1},
        "light": [{"position": [4.0, 8.0, 3.0], "intensity": [0.8, 0.8, 0.8]},
                  {"position": [-5.0, 6.0, 4.0], "intensity": [0.5, 0.5, 0.6]}],
        "material": {
            "mirror": {"color": [0.9, 0.9, 0.9], "ka": 0.0, "kd": 0.1, "ks": 0.8, "n": 200.0, "kr": 0.8},
            "glass": {"color": [1.0, 1.0, 1.0], "ka": 0.0, "kd": 0.05, "ks": 0.5, "n": 100.0, "kr": 0.1,
                      "kt": 0.85, "ior": 1.5},
            "diffuse": {"color": [0.8, 0.2, 0.1], "ka": 0.1, "kd": 0.8, "ks": 0.2, "n": 30.0, "kr": 0.0},
            "floor": {"color": [0.7, 0.7, 0.7], "ka": 0.1, "kd": 0.8, "ks": 0.0, "kr": 0.0},
        },
        "object": [
            {"type": "sphere", "center": [-1.3, 1.0, 0.0], "radius": 1.0, "material": "mirror"},
            {"type": "sphere", "center": [1.3, 1.0, 0.3], "radius": 1.0, "material": "glass"},
            {"type": "sphere", "center": [0.0, 0.6, 1.8], "radius": 0.6, "material": "diffuse"},
            {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "floor"},
        ],
    }
