"""Shared pieces of the intersection-throughput benchmarks: ray sets, the calibration kernel, batch drivers.

Everything a benchmark needs except the timing itself lives here so that the test modules stay declarative.

* **Ray sets** (:func:`sphere_rays`, :func:`plane_rays`, ...) are deterministic (seeded) ``(N, 3)``
  C-contiguous (AoS) origin and direction arrays — the layout of ``reference_tracer``'s batch kernels in the
  requested dtype; about half of the rays hit the target.
* **The calibration kernel** (:func:`copy_bound`) is the memory-bandwidth bound: a numba ``prange`` kernel
  that streams the same bytes an intersection kernel must touch (reads the 6 ray components, writes one output
  value per ray) and does nothing else. Its throughput in rays/s is the denominator of ``fraction_of_bound``.
  Bytes per ray: float32 24 B read + 4 B written = 28 B; float64 48 B + 8 B = 56 B.
* **Batch drivers** (:func:`plane_batch`, :func:`polygon_batch`) run a per-ray kernel of
  :mod:`reference_tracer` over every ray (``prange``) where the reference tracer has no batch kernel of its
  own (ray/plane, ray/polygon); everything else calls the reference tracer's own batch kernels.
* **The slowdown knob**: ``RTBENCH_BENCH_SLOWDOWN=k`` (integer ≥ 1) makes every kernel under test do its whole
  work ``k`` times per timed call (the peer and the calibration are untouched). It exists to prove end to end
  that the CI gate catches a regression (``tests/harness/test_bench_gate.py``).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

import numba as nb
import numpy as np

# ---------------------------------------------------------------------------------------------------------
# Configuration


def slowdown() -> int:
    """The deliberate-regression factor from ``RTBENCH_BENCH_SLOWDOWN`` (1 = none)."""
    raw = os.environ.get("RTBENCH_BENCH_SLOWDOWN", "1").strip() or "1"
    try:
        k = int(raw)
    except ValueError as exc:
        raise ValueError(f"RTBENCH_BENCH_SLOWDOWN: expected an integer ≥ 1, got {raw!r}") from exc
    if k < 1:
        raise ValueError(f"RTBENCH_BENCH_SLOWDOWN: expected an integer ≥ 1, got {k}")
    return k


def quick() -> bool:
    """True for the quick (CI) configuration: ``RTBENCH_BENCH_QUICK=1`` (set by ``rtbench bench --quick``)."""
    return os.environ.get("RTBENCH_BENCH_QUICK", "0").strip() not in ("", "0", "false", "no")


def threads() -> int:
    """Worker threads for numba and drjit: ``RTBENCH_BENCH_THREADS`` (default: 1 in the quick CI
    configuration — a per-core figure does not depend on how many cores other users hold — and every core
    in the full one)."""
    import numba

    raw = os.environ.get("RTBENCH_BENCH_THREADS", "").strip()
    n = int(raw) if raw else (1 if quick() else 0)
    return n if n > 0 else numba.config.NUMBA_NUM_THREADS


#: Ray counts and repetitions of the two configurations. The gate compares like with like: a baseline
#: records the configuration it was made with.
CONFIGS: dict[str, dict[str, int]] = {
    "full": {"rays": 1 << 20, "shadow_rays": 1 << 20, "scaling_rays": 1 << 20, "frame": 512, "rounds": 30,
             "frame_rounds": 3, "scaling_rounds": 5},
    "quick": {"rays": 1 << 17, "shadow_rays": 1 << 15, "scaling_rays": 1 << 15, "frame": 128, "rounds": 41,
              "frame_rounds": 11, "scaling_rounds": 15},
}


def config() -> dict[str, int]:
    return CONFIGS["quick" if quick() else "full"]


def config_name() -> str:
    return "quick" if quick() else "full"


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


def bytes_per_ray(dtype: Any) -> int:
    """Bytes the calibration kernel streams per ray: 6 components read + 1 value written."""
    return 7 * np.dtype(dtype).itemsize


def timer_name() -> str:
    """``RTBENCH_BENCH_TIMER``: ``cpu`` (process CPU time, all threads: a call pre-empted by another user's
    process is not charged for the time it waited) or ``wall`` (perf_counter). Default: cpu in the quick (CI)
    configuration, wall in the full one (whose Mrays/s are the throughput figures of the targets)."""
    raw = os.environ.get("RTBENCH_BENCH_TIMER", "").strip().lower()
    if raw in ("cpu", "wall"):
        return raw
    if raw:
        raise ValueError(f"RTBENCH_BENCH_TIMER: expected 'cpu' or 'wall', got {raw!r}")
    return "cpu" if quick() else "wall"


def clock() -> Callable[[], float]:
    """The clock of :func:`timer_name` (seconds)."""
    return time.process_time if timer_name() == "cpu" else time.perf_counter


def time_once(fn: Callable[[], Any]) -> float:
    """Seconds of one call of ``fn`` on :func:`clock`."""
    c = clock()
    t0 = c()
    fn()
    return c() - t0


class Interleaved:
    """Times companions (the calibration kernel, a peer) once per benchmark round, inside pytest-benchmark's
    untimed ``setup`` hook, so that the kernel and its normalisers see the same machine load.

    ``best(name)`` is the minimum over the rounds: on a shared machine the minimum is the least disturbed run.
    """

    def __init__(self, companions: dict[str, Callable[[], Any]]):
        self.companions = companions
        self.times: dict[str, list[float]] = {k: [] for k in companions}

    def setup(self) -> None:
        for name, fn in self.companions.items():
            self.times[name].append(time_once(fn))

    def best(self, name: str) -> float:
        return min(self.times[name])


# ---------------------------------------------------------------------------------------------------------
# Batch drivers around reference_tracer's per-ray kernels (it has no batch kernel for these)

try:
    from reference_tracer import ray_plane_t as _ray_plane_t
    from reference_tracer import ray_polygon_t as _ray_polygon_t
except ImportError:  # pragma: no cover — the benchmarks skip without the reference tracer
    _ray_plane_t = _ray_polygon_t = None


@nb.njit(parallel=True, cache=True)
def _plane_driver(o, d, q, n, tmin, tmax, out):  # noqa: ANN001, ANN202
    qq = (q[0], q[1], q[2])
    nn = (n[0], n[1], n[2])
    for i in nb.prange(o.shape[0]):
        out[i] = _ray_plane_t((o[i, 0], o[i, 1], o[i, 2]), (d[i, 0], d[i, 1], d[i, 2]), qq, nn, tmin, tmax)


@nb.njit(parallel=True, cache=True)
def _polygon_driver(o, d, verts, n, tmin, tmax, out):  # noqa: ANN001, ANN202
    nn = (n[0], n[1], n[2])
    for i in nb.prange(o.shape[0]):
        out[i] = _ray_polygon_t((o[i, 0], o[i, 1], o[i, 2]), (d[i, 0], d[i, 1], d[i, 2]), verts, nn,
                                tmin, tmax)


def plane_batch(o: np.ndarray, d: np.ndarray, q: np.ndarray, n: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``reference_tracer.ray_plane_t`` over every ray (prange), t ∈ (0, ∞) in the rays' dtype."""
    dt = o.dtype.type
    _plane_driver(o, d, q.astype(dt), n.astype(dt), dt(0.0), dt(np.inf), out)
    return out


def polygon_batch(o: np.ndarray, d: np.ndarray, verts: np.ndarray, n: np.ndarray,
                  out: np.ndarray) -> np.ndarray:
    """``reference_tracer.ray_polygon_t`` over every ray (prange), t ∈ (0, ∞) in the rays' dtype."""
    dt = o.dtype.type
    _polygon_driver(o, d, verts, n.astype(dt), dt(0.0), dt(np.inf), out)
    return out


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


def accelerated(count: int) -> bool:
    """Whether the reference tracer's ``accel="auto"`` uses its BVH for ``count`` bounded objects."""
    from reference_tracer import BVH_THRESHOLD

    return count > BVH_THRESHOLD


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


def image_of(out: Any) -> np.ndarray | None:
    """The image in whatever ``reference_tracer.render`` returned (an array, a tuple or an object)."""
    if isinstance(out, np.ndarray):
        return out
    if isinstance(out, tuple) and out and isinstance(out[0], np.ndarray):
        return out[0]
    for name in ("image", "img"):
        value = getattr(out, name, None)
        if value is None and isinstance(out, dict):
            value = out.get(name)
        if isinstance(value, np.ndarray):
            return value
    return None


def rays_total(out: Any) -> int | None:
    """Total rays traced, when the render result reports them (``rays["total"]`` or ``rays_total``)."""
    candidates: list[Any] = []
    for name in ("rays", "stats"):
        candidates.append(out.get(name) if isinstance(out, dict) else getattr(out, name, None))
    if isinstance(out, tuple):
        candidates.extend(x for x in out[1:] if isinstance(x, dict))
    for c in candidates:
        if isinstance(c, dict):
            for key in ("total", "rays_total"):
                if isinstance(c.get(key), int | np.integer) and c[key] > 0:
                    return int(c[key])
    return None
