"""The error of a cell against a truth: the sweep's metrics (:func:`sweep_metrics`, compare's definitions), their
per-pair cost as the planner charges it (:func:`time_metrics`) and the reconstruction of a ``resolution_scale``
cell at full size (:func:`upscale`). Which truths a cell is measured against, and the metrics cache, belong to the
run (:meth:`harness.sweep.run.Sweep.measure_cell`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np


def upscale(image: np.ndarray, factor: int) -> np.ndarray:
    """Pixel replication by an integer factor (the reconstruction of a ``resolution_scale`` cell)."""
    if factor == 1:
        return image
    return np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)


SWEEP_METRICS_VERSION = 1


def time_metrics(ref: np.ndarray, tests: list[np.ndarray],
                 fn: Callable[[np.ndarray, np.ndarray], Any] | None = None) -> list[float]:
    """Seconds per :func:`sweep_metrics` call (``fn``) of ``ref`` against each of ``tests``, after one untimed
    warm-up call: the first call in a process pays the imports and FLIP's set-up once (6.6 s against 0.15 s
    for the next, 80×60, 2 loaded cores), and charging that to every one of the grid's ~1000 pairs made the
    planner cut 9 cells in 10 — forward vs backward was left with one spp per integrator, or none."""
    fn = fn or sweep_metrics
    fn(ref, tests[0])
    out = []
    for t in tests:
        t0 = time.perf_counter()
        fn(ref, t)
        out.append(time.perf_counter() - t0)
    return out


def sweep_metrics(ref: np.ndarray, test: np.ndarray) -> dict[str, Any]:
    """The sweep's errors, from :mod:`harness.metrics` (same definitions as compare): LDR-FLIP mean, RMSE,
    PSNR, mean ΔE2000. HDR-FLIP and SSIM are left out: the sweep does not use them and HDR-FLIP costs twice
    LDR-FLIP."""
    import math as _m

    from harness.metrics import delta_e2000, flip_ldr, psnr, rmse

    p = psnr(ref, test)
    flip_mean, _ = flip_ldr(ref, test)
    return {"flip_mean": flip_mean, "rmse": rmse(ref, test), "psnr": p if _m.isfinite(p) else None,
            "identical": p == _m.inf, "delta_e2000_mean": float(np.mean(delta_e2000(ref, test))), "ssim": None}


def _pick(m: dict[str, Any]) -> dict[str, Any]:
    keys = ("flip_mean", "rmse", "delta_e2000_mean", "psnr", "ssim", "identical")
    return {k: m.get(k) for k in keys}
