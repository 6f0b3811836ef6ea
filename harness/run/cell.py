"""The cell: one render job as plain data (:class:`CellJob`), its outcome (:class:`CellResult`), and the worker
function that turns one into the other (:func:`render_cell`).

A cell can run in another process or on another machine with no shared filesystem: the job carries the scene
TOML text, the renderer name and the settings dict; the result carries the image, timings, engine info,
deviations, rays, engine inputs and host. :func:`render_cell` never raises for engine problems:
``EngineUnavailable`` → ``skipped``, ``RenderError`` and anything else → ``error`` with the message.

Timing conventions (per cell, ``repeat`` = N renders in one worker): run 1 is *cold* (it pays JIT
compilation, first-touch file caches); ``compile_s`` comes only from run 1;
``render_s``/``wall_s``/``startup_s`` statistics (median, min, max, values) are over the *warm* runs 2..N.
With N = 1 there is no warm run: the statistics are of the cold run and ``timing.cold_only`` is true.
``timing.cold`` keeps run 1's own figures. ``wall_s`` is the adapter's whole-process/call time (our own
``perf_counter`` around ``render()`` when the adapter reports none). An adapter may offer
``render_many(scene, settings, n) -> list[RenderOutput]`` to make all N renders in one engine process (the cold
one first); the cell then uses it instead of N ``render()`` calls. Inside a worker's main thread a SIGALRM
backstop fires 0.5 s after ``timeout_s`` (the adapters enforce ``timeout_s`` themselves).
"""

from __future__ import annotations

import math
import socket
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from harness import results as res
from harness.scene import Scene, SceneError, parse_scene


@dataclass(frozen=True)
class CellJob:
    """Everything one render needs, as plain data. ``adapter`` = ``"module:Class"`` overrides the registry."""

    key: str
    scene_toml: str
    scene_label: str
    renderer: str
    settings: dict[str, Any]
    repeat: int = 3
    adapter: str | None = None
    #: the meshes the scene TOML names by digest: {digest: harness.scene.mesh_store.pack bytes} (installed in the
    #: worker's mesh store before the TOML is parsed; empty for a scene without meshes)
    meshes: dict[str, bytes] = field(default_factory=dict)
    #: the scene file's own text when it is not TOML (``Scene.origin``: ``{"nff": text}``), for engines reading
    #: that format (a command engine with ``input = "nff"``); set on the parsed scene
    origin: dict[str, str] = field(default_factory=dict)


def cell_meshes(scene: Scene) -> dict[str, bytes]:
    """What a cell of ``scene`` carries for its meshes (:mod:`harness.scene.mesh_store`)."""
    from harness.scene import mesh_store

    return mesh_store.payloads(o.geometry for _, o in scene.meshes())


@dataclass
class CellResult:
    """What a worker sends back. ``outcome``: ``ok`` | ``skipped`` | ``error``."""

    key: str
    renderer: str
    outcome: str
    message: str = ""
    install_command: str = ""
    image: Any = None
    timing: dict[str, Any] = field(default_factory=dict)
    engine: dict[str, Any] = field(default_factory=dict)
    deviations: list[dict[str, Any]] = field(default_factory=list)
    rays: dict[str, int] | None = None
    engine_inputs: dict[str, str] = field(default_factory=dict)
    log: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    host: str = ""
    timed_out: bool = False
    #: the Dask worker address (filled by harness.executors_dask.run_tagged; empty for local runs)
    worker: str = ""
    #: the class name of the exception behind a ``skipped``/``error`` outcome ("" when none was raised)
    error_type: str = ""


def stats(values: list[float]) -> dict[str, Any] | None:
    """``{"median", "min", "max", "values"}`` of a list of seconds, or None for an empty list."""
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not vals:
        return None
    return {"median": statistics.median(vals), "min": min(vals), "max": max(vals), "values": vals}


def summarize_timing(runs: list[dict[str, float]]) -> dict[str, Any]:
    """Timing block of a record from each run's timing dict (run 0 cold, runs 1.. warm; see module doc)."""
    cold, warm = runs[0], runs[1:]
    pool = warm or [cold]

    def col(name: str) -> dict[str, Any] | None:
        return stats([r[name] for r in pool if name in r])

    compile_s = stats([cold["compile_s"]]) if "compile_s" in cold else None
    return {"render_s": col("render_s"), "wall_s": col("wall_s"), "startup_s": col("startup_s"),
            "compile_s": compile_s, "warm_runs": len(warm), "cold_only": not warm, "cold": dict(cold)}


class _Alarm(Exception):
    pass


def _with_alarm(seconds: float, fn: Callable[[], Any]) -> Any:
    """Run ``fn`` with a SIGALRM backstop after ``seconds`` (only possible in a process's main thread)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        return fn()

    def on_alarm(_sig: int, _frame: Any) -> None:
        raise _Alarm()

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, max(seconds, 1e-3))
    try:
        return fn()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def load_adapter(renderer: str, override: str | None) -> Any:
    """A new adapter for ``renderer``: the registry's, or ``override`` = ``"module:Class"`` (tests)."""
    if override:
        import importlib

        module, cls = override.split(":")
        return getattr(importlib.import_module(module), cls)()
    from harness.engines import get_adapter

    return get_adapter(renderer)


def render_cells(jobs: list[CellJob]) -> list[CellResult]:
    """Render a group of cells in order in this process (one worker compiles once for all of them)."""
    return [render_cell(job) for job in jobs]


def render_cell(job: CellJob) -> CellResult:
    """Render ``job`` ``repeat`` times in this process; never raises for engine problems (see module doc).
    An engine's notices while it renders name this cell (:mod:`harness.notices`)."""
    from harness import notices

    with notices.cell(job.key, job.renderer):
        return _render_cell(job)


def _render_cell(job: CellJob) -> CellResult:
    from harness.engines.base import EngineUnavailable, RenderError, RenderSettings

    host = socket.gethostname()
    out = CellResult(key=job.key, renderer=job.renderer, outcome="error", host=host)
    try:
        if job.meshes:
            from harness.scene import mesh_store

            mesh_store.install(job.meshes)
        scene = parse_scene(job.scene_toml, job.scene_label)
        if job.origin:
            from dataclasses import replace

            scene = replace(scene, origin=dict(job.origin))
        settings = RenderSettings(**job.settings)
        adapter = load_adapter(job.renderer, job.adapter)
        runs: list[dict[str, float]] = []
        outputs: list[Any] = []
        many = getattr(adapter, "render_many", None)
        n = max(1, job.repeat)
        if callable(many) and n > 1:  # optional: all repeats in one engine process (cold run first)
            t0 = time.perf_counter()
            try:
                outputs = list(_with_alarm(n * settings.timeout_s + 0.5, lambda: many(scene, settings, n)))
            except _Alarm:
                raise RenderError(f"timed out after {n} × {settings.timeout_s:g} s", timed_out=True) from None
            share = (time.perf_counter() - t0) / max(1, len(outputs))
            walls = [share] * len(outputs)
        else:
            walls = []
            for _ in range(n):
                t0 = time.perf_counter()
                try:
                    outputs.append(_with_alarm(settings.timeout_s + 0.5, lambda: adapter.render(scene, settings)))
                except _Alarm:
                    raise RenderError(f"timed out after {settings.timeout_s:g} s", timed_out=True) from None
                walls.append(time.perf_counter() - t0)
        for ro, wall in zip(outputs, walls, strict=True):
            timing = {k: float(v) for k, v in (ro.timing or {}).items() if v is not None}
            timing.setdefault("wall_s", wall)
            timing.setdefault("render_s", wall)
            runs.append(timing)
        first = outputs[0]
        import numpy as np

        img = np.ascontiguousarray(first.image, dtype=np.float32)
        if img.shape != (scene.camera.height, scene.camera.width, 3):
            raise RenderError(f"engine returned an image of shape {img.shape}, expected "
                              f"{(scene.camera.height, scene.camera.width, 3)}")
        out.outcome = "ok"
        out.image = img
        out.timing = summarize_timing(runs)
        out.engine = first.engine.to_dict()
        out.deviations = [d.to_dict() for d in first.deviations]
        out.rays = dict(first.rays) if first.rays else None
        out.engine_inputs = dict(first.engine_inputs)
        out.log = first.log[-20000:]
        out.extra = res.jsonable(first.extra)
    except EngineUnavailable as exc:
        out.outcome, out.message, out.install_command = "skipped", exc.reason, exc.install_command
        out.error_type = type(exc).__name__
    except RenderError as exc:
        out.message, out.log, out.timed_out = exc.message, exc.log[-20000:], exc.timed_out
        out.error_type = type(exc).__name__
    except SceneError as exc:
        out.message, out.error_type = str(exc), type(exc).__name__
    except Exception as exc:  # noqa: BLE001 - an adapter bug must become this cell's error, not the suite's
        out.message, out.error_type = f"{type(exc).__name__}: {exc}", type(exc).__name__
    return out


__all__ = ["CellJob", "CellResult", "load_adapter", "render_cell", "render_cells", "stats", "summarize_timing"]
