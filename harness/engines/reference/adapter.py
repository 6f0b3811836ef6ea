"""Adapter for rtbench's own reference tracer (``reference_tracer``, numba): the lecture model exactly.

Settings: ``precision`` ("float64" | "float32"), ``samples`` (n×n grid), ``max_depth``, ``threads`` (0 = all);
``options``: ``quadratic`` ("robust" | "textbook"), ``offset`` ("scale-aware" | "fixed"), ``fixed_epsilon``,
``accel`` ("auto" | "bvh" | "none"), ``resolution_scale`` (render at s·W × s·H, then pixel replication back to
W × H; s = 1/k for an integer k), ``emulate`` (a list of scene edits that switch an engine's declared
approximation on, :mod:`harness.emulation`; the image is then the *emulated* reference, not the lecture one).

Timing: ``render_s`` is the kernel alone; ``compile_s`` the JIT compile or on-disk cache load done in this call
(0 once loaded in this process); ``wall_s`` the whole call (compile, packing, kernel, conversion).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from harness import notices
from harness.emulation import OPTION as EMULATE
from harness.emulation import EmulationError, apply_emulation
from harness.engines.base import (
    Conversion,
    EngineInfo,
    EngineUnavailable,
    QualityKnob,
    RenderError,
    RenderOutput,
    RenderSettings,
)
from harness.scene import Scene

NAME = "reference"
INSTALL_COMMAND = "pip install -e .  (numba ≥ 0.60)"


def compile_notice(message: str) -> None:
    """Where the reference's "compiling kernels" lines go: a notice (:mod:`harness.notices`), so that a first
    run on a new machine says why it waits — on stderr (``rtbench: compiling the reference render kernel
    (float64) …``), or, inside a scheduler's worker, as the ``compile`` phase of the verb's progress."""
    notices.emit("compile", message)


def _upscale(image: np.ndarray, k: int) -> np.ndarray:
    return np.repeat(np.repeat(image, k, axis=0), k, axis=1)


class ReferenceAdapter:
    """The reference Whitted tracer (in-process, deterministic)."""

    name = NAME
    lecture_model = True
    deterministic = True

    def probe(self) -> EngineInfo:
        try:
            import numba

            import reference_tracer  # noqa: F401
        except ImportError as exc:
            return EngineInfo(name=NAME, available=False, reason=f"cannot import the reference tracer: {exc}",
                              install_command=INSTALL_COMMAND)
        return EngineInfo(name=NAME, available=True, version=numba.__version__, variant="numba",
                          details={"numba": numba.__version__, "numpy": np.__version__,
                                   "threads": numba.config.NUMBA_NUM_THREADS})

    def convert(self, scene: Scene, settings: RenderSettings) -> Conversion:
        return Conversion({}, [])

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        t0 = time.perf_counter()
        try:
            import reference_tracer
        except ImportError as exc:
            raise EngineUnavailable(f"cannot import the reference tracer: {exc}", INSTALL_COMMAND) from None
        info = self.probe()
        opts: dict[str, Any] = dict(settings.options or {})
        d = scene.to_dict()
        if opts.get(EMULATE):
            try:
                d = apply_emulation(d, opts[EMULATE])
            except EmulationError as exc:
                raise RenderError(f"reference tracer (emulation): {exc}") from None
        k = 1
        scale = float(opts.get("resolution_scale", 1.0))
        if scale != 1.0:
            k = round(1.0 / scale)
            cam = d["camera"]
            if k < 1 or abs(k * scale - 1.0) > 1e-9 or cam["width"] % k or cam["height"] % k:
                raise RenderError(f"resolution_scale {scale:g} must be 1/k for an integer k dividing "
                                  f"{cam['width']}×{cam['height']}")
            cam["width"] //= k
            cam["height"] //= k
        try:
            res = reference_tracer.render(
                d, precision=settings.precision, quadratic=str(opts.get("quadratic", "robust")),
                offset=str(opts.get("offset", "scale-aware")), fixed_epsilon=float(opts.get("fixed_epsilon", 1e-4)),
                samples=settings.samples, max_depth=settings.max_depth, threads=settings.threads or None,
                accel=str(opts.get("accel", "auto")), on_compile=compile_notice)
        except (ValueError, KeyError, TypeError) as exc:
            raise RenderError(f"reference tracer: {exc}") from None
        image = np.ascontiguousarray(res.image, dtype=np.float32)
        if k > 1:
            image = _upscale(image, k)
        wall = time.perf_counter() - t0
        timing = {"render_s": res.timing["render_s"], "wall_s": wall, "compile_s": res.timing["compile_s"]}
        extra = {"pack_s": res.timing["pack_s"], **res.info, "precision": settings.precision,
                 "resolution_scale": scale}
        return RenderOutput(image=image, timing=timing, engine=info, deviations=[], rays=dict(res.rays),
                            extra=extra)

    def warm_up(self, precision: str = "float64", *, bvh: bool = True, batch: bool = False,
                notify: Any = None) -> float:
        """Compile (or load from numba's on-disk cache) the kernels a render in ``precision`` needs (with
        ``bvh`` the BVH builders, with ``batch`` the batch kernels too); ``notify(line)`` hears about a compile
        that outlasts a cache load (default: :func:`compile_notice`). Returns the seconds spent."""
        try:
            import reference_tracer
        except ImportError as exc:
            raise EngineUnavailable(f"cannot import the reference tracer: {exc}", INSTALL_COMMAND) from None
        return reference_tracer.compile_kernels(precision, bvh=bvh, batch=batch,
                                                notify=compile_notice if notify is None else notify)

    def quality_knobs(self) -> list[QualityKnob]:
        return [
            QualityKnob("samples", (1, 2, 4, 8), "n×n sub-pixel grid: n² primary rays per pixel", default=None),
            QualityKnob("max_depth", (1, 2, 3, 4, 6, 8), "ray generations (scene max_depth by default)",
                        default=None),
            QualityKnob("precision", ("float32", "float64"), "arithmetic precision of the whole tracer",
                        default="float64"),
            QualityKnob("resolution_scale", (1.0, 0.5), "render at s·W × s·H and upscale by pixel replication",
                        default=1.0),
        ]
