"""The public entry points: :func:`render` a scene dict, :func:`compile_kernels` ahead of time."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from reference_tracer.camera import camera_array
from reference_tracer.jit_cache import PACKAGE_DIR, cache_dir_of, cache_dirs, has_entries
from reference_tracer.offset import OFFSET_MODES
from reference_tracer.pack import BVH_THRESHOLD, accel_path, pack_scene
from reference_tracer.precision import dtype_of
from reference_tracer.threads import run_interleaved
from reference_tracer.whitted import (
    N_RAY_KINDS,
    RAY_PRIMARY,
    RAY_REFLECTED,
    RAY_REFRACTED,
    RAY_SHADOW,
    render_rows,
    scratch,
)

QUADRATICS = ("robust", "textbook")

_compiled: dict[str, float] = {}
#: A compile that has not finished after this many seconds is announced (a load from numba's on-disk cache takes
#: 0.2–0.6 s here, a compile 3–10 s).
NOTICE_AFTER_S = 1.5
#: While compiling, the elapsed time is repeated this often.
NOTICE_EVERY_S = 15.0

#: Called with one line of text: ``compiling reference kernels (…)``, the elapsed time, ``… compiled in … s``.
CompileNotice = Callable[[str], None]


@dataclass
class TraceResult:
    """One render: ``image`` (H, W, 3) linear RGB in the working precision, row 0 at the top;
    ``rays`` counts by kind (primary, shadow, reflected, refracted, total); ``timing`` in seconds:
    ``render_s`` (kernel only), ``compile_s`` (JIT compile or on-disk cache load in this call, 0 if already
    loaded in this process), ``pack_s`` (scene → arrays, BVH build)."""

    image: np.ndarray
    rays: dict[str, int]
    timing: dict[str, float]
    info: dict[str, Any] = field(default_factory=dict)


def _warmup_scene() -> dict[str, Any]:
    """A 2×2 scene that reaches every code path (all primitive types, glass, mirror, BVH and brute force)."""
    return {
        "scene": {"max_depth": 3, "ambient": [0.1, 0.1, 0.1], "background": [0.0, 0.0, 0.0]},
        "camera": {"eye": [0.0, 0.0, 5.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                   "width": 2, "height": 2, "samples": 1},
        "light": [{"position": [2.0, 4.0, 4.0], "intensity": [1.0, 1.0, 1.0], "attenuation": [1.0, 0.0, 0.0]}],
        "material": {"glass": {"color": [1.0, 1.0, 1.0], "ks": 0.5, "kr": 0.5, "kt": 0.5, "ior": 1.5}},
        "object": [{"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 1.0, "material": "glass"},
                   {"type": "plane", "point": [0.0, -1.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "glass"},
                   {"type": "polygon", "vertices": [[-1.0, 1.0, -2.0], [1.0, 1.0, -2.0], [0.0, 2.0, -2.0]],
                    "material": "glass"},
                   {"type": "cone", "base": [1.0, -1.0, -1.0], "base_radius": 0.5, "apex": [1.0, 1.0, -1.0],
                    "apex_radius": 0.0, "material": "glass"}],
    }


def kernel_cache_dir() -> str:
    """Where numba writes the compiled kernels of this package (its cache locator's folder for the render kernel:
    ``__pycache__``, ``NUMBA_CACHE_DIR``'s folder, or the user-wide cache of a read-only install)."""
    return str(cache_dir_of(render_rows) or cache_dirs()[-1])


@contextmanager
def _announced(what: str, notify: CompileNotice | None) -> Iterator[None]:
    """Run the body (a compile or a cache load); when it takes longer than :data:`NOTICE_AFTER_S`, tell
    ``notify`` that ``what`` is compiling, where it will be cached, the elapsed time every
    :data:`NOTICE_EVERY_S`, and the total at the end. A load from the cache says nothing."""
    if notify is None:
        yield
        return
    t0 = time.perf_counter()
    done = threading.Event()
    announced = threading.Event()

    def watch() -> None:
        if done.wait(NOTICE_AFTER_S):
            return
        announced.set()
        notify(f"compiling {what} (not in numba's cache yet: first run on this machine, or the kernels changed; "
               f"cached in {kernel_cache_dir()})")
        while not done.wait(NOTICE_EVERY_S):
            notify(f"compiling {what}: {time.perf_counter() - t0:.0f} s")

    watcher = threading.Thread(target=watch, name="rtbench-compile-notice", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        watcher.join()
        if announced.is_set():
            notify(f"compiled {what} in {time.perf_counter() - t0:.1f} s")


@contextmanager
def _threads(threads: int | None) -> Iterator[int]:
    """Run with ``threads`` numba threads (None/0 = all), restoring the previous setting afterwards."""
    previous = numba.get_num_threads()
    n = numba.config.NUMBA_NUM_THREADS if not threads else max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    try:
        yield n
    finally:
        numba.set_num_threads(previous)


def compile_kernels(precision: str = "float64", *, batch: bool = False, bvh: bool = False,
                    notify: CompileNotice | None = None) -> float:
    """JIT-compile (or load from numba's on-disk cache) the render kernel for ``precision``; with ``bvh`` also
    the BVH builders, with ``batch`` also them and the batch kernels of :mod:`reference_tracer.batch` (which
    :func:`render` otherwise loads on first need, counted in its ``compile_s``). Returns the seconds spent (0.0
    when this process has already done it), so that compile time is reported apart from render time.
    ``notify`` hears about a compile that takes longer than a cache load (:func:`_announced`).

    On a machine whose cache has neither the render kernel nor the BVH builders (a first run) and more than one
    core, the builders compile in a second process (:func:`_start_bvh_helper`) while this one compiles the
    render kernel, and then load from the cache: numba compiles on one thread, behind a process-wide lock."""
    key = f"{precision}:{'batch' if batch else 'render'}"
    if key in _compiled:
        return _compile_bvh(notify) if bvh else 0.0
    t0 = time.perf_counter()
    helper = _start_bvh_helper() if (bvh or batch) and f"{precision}:render" not in _compiled else None
    try:
        _compile_render(precision, notify)
    except BaseException:  # an interrupted or failed compile does not wait for the helper
        if helper is not None:
            helper.kill()
            helper.wait()
        raise
    if helper is not None:
        _join_bvh_helper(helper, notify)
    if bvh or batch:
        _compile_bvh(notify)
    if batch:
        from reference_tracer import batch as b

        with _announced(f"the reference batch kernels ({precision})", notify):
            b.warm_up(precision)
        _compiled[key] = time.perf_counter() - t0
    return time.perf_counter() - t0


#: How long the render kernel's compile waits for the BVH helper process before compiling the builders itself:
#: ~30× the builders' compile time here (~4 s), so only a helper that hangs is cut short.
BVH_HELPER_TIMEOUT_S = 120.0


def _start_bvh_helper() -> subprocess.Popen[bytes] | None:
    """A process that compiles the BVH builders into numba's cache, when it pays: the builders and the render
    kernel are both missing from the cache (this process is about to compile for ~10 s; the builders take
    ~4 s) and there is a second core. It imports this package (its parent directory first on ``PYTHONPATH``)
    and writes the cache this process reads (same environment: ``NUMBA_CACHE_DIR``). None when it does not pay
    or cannot start (the builders then compile here, as before)."""
    from reference_tracer.bvh import _build_kernel

    if "bvh" in _compiled or available_cores() < 2 or has_entries(_build_kernel) or has_entries(render_rows):
        return None
    paths = [str(PACKAGE_DIR.parent), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    try:
        return subprocess.Popen([sys.executable, "-c", "from reference_tracer import api; api._compile_bvh()"],
                                env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    except OSError:
        return None


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS has one: a container's or ``taskset``'s
    limit, not the machine's count)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _join_bvh_helper(helper: subprocess.Popen[bytes], notify: CompileNotice | None) -> None:
    """Wait for the helper (killed after :data:`BVH_HELPER_TIMEOUT_S`); its exit status does not matter: the
    builders load from the cache it wrote or, if it failed, compile here."""
    with _announced("the BVH builders (in a second process)", notify):
        try:
            helper.wait(timeout=BVH_HELPER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            helper.kill()
            helper.wait()
        except BaseException:
            helper.kill()
            raise


def _compile_render(precision: str, notify: CompileNotice | None) -> None:
    """Load (or compile) the render kernel of ``precision`` once per process."""
    t0 = time.perf_counter()
    if f"{precision}:render" not in _compiled:
        # One call loads the one render kernel of this precision (a BVH scene has the same argument types).
        # The BVH builders are loaded only when a scene needs them (:func:`_compile_bvh`): process start-up of
        # a small scene pays for nothing else.
        with _announced(f"the reference render kernel ({precision})", notify):
            _render(_warmup_scene(), precision=precision, quadratic="robust", offset="scale-aware",
                    fixed_epsilon=1e-4, samples=1, max_depth=None, accel="none")
        _compiled[f"{precision}:render"] = time.perf_counter() - t0


def _compile_bvh(notify: CompileNotice | None = None) -> float:
    """Load (or compile) the BVH builders (float64, shared by both precisions); seconds spent, 0.0 if done."""
    if "bvh" in _compiled:
        return 0.0
    t0 = time.perf_counter()
    with _announced("the BVH builders", notify):
        pack_scene(_warmup_scene(), "float64", accel="bvh")
        from reference_tracer.bvh import build_bvh

        rng = np.random.default_rng(0)  # the parallel phase of a big build, on a small input
        c = rng.uniform(0.0, 1.0, (64, 3))
        build_bvh(np.concatenate([c, c + 0.01], axis=1), task_limit=16)
    _compiled["bvh"] = time.perf_counter() - t0
    return _compiled["bvh"]


def _needs_bvh(scene: Mapping[str, Any], accel: str, bvh_threshold: int) -> bool:
    """Whether :func:`~.pack.pack_scene` will build a BVH for ``scene`` (same rule)."""
    n = sum(1 if o.get("type") in ("sphere", "polygon", "cylinder", "cone") else
            (len(o.get("triangles", ())) if o.get("type") == "mesh" else 0) for o in scene.get("object", []))
    return n > 0 and (accel == "bvh" or (accel == "auto" and n > bvh_threshold))


def _render(scene: Mapping[str, Any], *, precision: str, quadratic: str, offset: str, fixed_epsilon: float,
            samples: int | None, max_depth: int | None, accel: str,
            bvh_threshold: int = BVH_THRESHOLD) -> TraceResult:
    dt = dtype_of(precision)
    if quadratic not in QUADRATICS:
        raise ValueError(f"quadratic must be one of {QUADRATICS}, got {quadratic!r}")
    if offset not in OFFSET_MODES:
        raise ValueError(f"offset must be one of {OFFSET_MODES}, got {offset!r}")
    t0 = time.perf_counter()
    ps = pack_scene(scene, precision, accel=accel, bvh_threshold=bvh_threshold)
    cam_d = scene["camera"]
    cam = camera_array(cam_d, dt)
    width = int(cam_d["width"])
    height = int(cam_d["height"])
    n = int(samples if samples is not None else cam_d.get("samples", 1))
    depth = int(max_depth if max_depth is not None else scene.get("scene", {}).get("max_depth", 4))
    if n < 1 or depth < 1:
        raise ValueError(f"samples and max_depth must be ≥ 1, got samples={n}, max_depth={depth}")
    image = np.zeros((height, width, 3), dt)
    counts = np.zeros((height, N_RAY_KINDS), np.int64)
    rows = scratch(height, depth, dt)
    pack_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    args = (ps, cam, width, height, n, depth, offset == "fixed", dt(fixed_epsilon), quadratic == "textbook", image,
            counts, *rows)
    # one nogil call per thread, rows interleaved (row r on thread r mod n: neighbouring rows cost alike)
    run_interleaved(render_rows, args, min(numba.get_num_threads(), height))
    render_s = time.perf_counter() - t1
    c = counts.sum(axis=0)
    rays = {"primary": int(c[RAY_PRIMARY]), "shadow": int(c[RAY_SHADOW]), "reflected": int(c[RAY_REFLECTED]),
            "refracted": int(c[RAY_REFRACTED])}
    rays["total"] = sum(rays.values())
    return TraceResult(image=image, rays=rays, timing={"render_s": render_s, "compile_s": 0.0, "pack_s": pack_s},
                       info={"bvh": ps.use_bvh, "bvh_nodes": int(ps.node_child.shape[0]), "accel": accel_path(ps),
                             "transparent_shadows": ps.transparent, "samples": n, "max_depth": depth})


def render(scene: Mapping[str, Any], *, precision: str = "float64", quadratic: str = "robust",
           offset: str = "scale-aware", fixed_epsilon: float = 1e-4, samples: int | None = None,
           max_depth: int | None = None, threads: int | None = None, accel: str = "auto",
           bvh_threshold: int = BVH_THRESHOLD, on_compile: CompileNotice | None = None) -> TraceResult:
    """Render the canonical scene dict with the lecture model (see the package docstring).

    ``samples``/``max_depth`` override the scene's values; ``threads`` None or 0 = all numba threads;
    ``accel`` ``"auto"`` (BVH above ``bvh_threshold`` spheres+polygons) | ``"bvh"`` | ``"none"``;
    ``on_compile`` is told when the kernels this render needs are being compiled (not when they load from the
    cache), with the elapsed time.
    """
    with _threads(threads) as n_threads:
        compile_s = compile_kernels(precision, bvh=_needs_bvh(scene, accel, bvh_threshold), notify=on_compile)
        result = _render(scene, precision=precision, quadratic=quadratic, offset=offset,
                         fixed_epsilon=fixed_epsilon, samples=samples, max_depth=max_depth, accel=accel,
                         bvh_threshold=bvh_threshold)
    result.timing["compile_s"] = compile_s
    result.info["threads"] = n_threads
    return result
