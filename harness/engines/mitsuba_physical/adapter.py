"""Mitsuba 3 in physical mode (``mitsuba-physical``): the scene on physically based plugins, path traced.

This mode cannot match the lecture model; it measures how far the model is from physics. Every mapping is
a :class:`~harness.engines.base.Deviation` (feature, why, expected effect), listed by ``convert()``.

Mapping (lecture term → Mitsuba 3)
==================================

==============================  =================================================================================
lecture                         Mitsuba 3
==============================  =================================================================================
Whitted, max_depth              ``path`` integrator, ``max_depth = max_depth + 1``; knob ``integrator =
                                ptracer``: Mitsuba's particle tracer (forward: light paths from the emitters,
                                every vertex connected to the camera and splatted; spp × pixels paths; the same
                                ``max_depth`` convention, 2 = direct light; delta BSDFs cannot be connected)
point light I_p                 ``point`` emitter, ``intensity = I_p·π·d_ref²``, d_ref = |light − look_at|
                                (physical 1/d², no f_att; see ``point-light-falloff``)
kd O_d (Lambert)                ``diffuse`` (kd O_d / π)
ks (N·H)^n                      ``roughplastic``, Beckmann alpha = sqrt(2/(n+2))
kr (mirror, kr ≥ kd)            ``conductor`` ``material="none"``, specular_reflectance kr
kr < kd                         ``plastic`` (Fresnel-weighted smooth coating)
kt, ior (glass)                 ``dielectric`` int_ior = ior (Fresnel, caustics instead of kt shadows)
ambient, background             dropped (no physical counterpart)
pixel                           ``independent`` sampler, ``spp`` samples (default 64), ``box`` filter
camera, geometry                as lecture mode
==============================  =================================================================================

Noise estimator (``RenderOutput.extra["noise"]``): the spp are split into two halves rendered with independent
seeds (``seed`` and ``seed + 1``), A and B; the image is their mean M = (A + B)/2. With per-pixel variance σ²_h
of one half, E[(A − B)²] = 2σ²_h, so ``sigma_half = rmse(A − B)/√2`` estimates a half's noise and
``sigma = rmse(A − B)/2`` the noise (standard deviation per pixel and channel, RMS over the image) of the
returned image. For spp = 1 the two renders have 1 spp each, the image is A and ``sigma = sigma_half``.
Noise ∝ 1/√spp: it falls by ~2× for 4× the spp.

Timing: as lecture mode (:mod:`harness.engines.mitsuba.adapter`, :mod:`harness.engines.mitsuba.runner`):
this process's persistent Mitsuba worker; ``startup_s`` its one-time start-up on every render, ``wall_s``
includes it only for the render that started the worker; both halves are one job (one scene load), so
``render_s`` and ``compile_s`` are sums over the two halves, ``compile_s`` only on a batch's first render.
"""

from __future__ import annotations

import math

import numpy as np

from harness.engines.base import (
    Conversion,
    EngineInfo,
    QualityKnob,
    RenderOutput,
    RenderSettings,
)
from harness.engines.mitsuba.converter import (
    DEFAULT_INTEGRATOR,
    DEFAULT_SPP,
    ENGINE_PHYSICAL,
    INTEGRATORS,
    physical_scene,
)
from harness.engines.mitsuba.runner import engine_info, run_job, worker_extra
from harness.scene import Scene


def noise_from_halves(a: np.ndarray, b: np.ndarray, spp_a: int, spp_b: int) -> dict[str, float | int | str]:
    """The two-seed noise estimate (see the module docstring)."""
    diff = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    rmse = float(np.sqrt(np.mean(diff * diff)))
    single = spp_a + spp_b <= 2 and spp_a == 1
    sigma_half = rmse / math.sqrt(2.0)
    return {"estimator": "two independent seeds: sigma = rmse(A-B)/2 for the mean of halves A, B "
                         "(rmse(A-B)/sqrt(2) for a single 1-spp image)",
            "rmse_between_halves": rmse, "sigma_half": sigma_half,
            "sigma": sigma_half if single else rmse / 2.0,
            "spp": spp_a if single else spp_a + spp_b, "spp_halves": [spp_a, spp_b]}


class MitsubaPhysicalAdapter:
    """Mitsuba 3 path tracing a physically based version of the scene (not the lecture model)."""

    name = ENGINE_PHYSICAL
    lecture_model = False
    deterministic = False  # the film's atomic accumulation order varies between runs

    def probe(self) -> EngineInfo:
        return engine_info(self.name)

    def convert(self, scene: Scene, settings: RenderSettings) -> Conversion:
        ms = physical_scene(scene, settings)
        return Conversion(ms.engine_inputs(), ms.deviations)

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        return self.render_many(scene, settings, 1)[0]

    def render_many(self, scene: Scene, settings: RenderSettings, n: int) -> list[RenderOutput]:
        """``n`` renders (each = two seed halves, one scene load) in this process's persistent Mitsuba worker.

        Only the first carries ``compile_s``; every one carries the worker's ``startup_s`` (see
        :mod:`harness.engines.mitsuba.runner`). Every repeat uses the same seeds, as ``render()`` would.
        """
        ms = physical_scene(scene, settings)
        inputs = ms.engine_inputs()
        spp = ms.spp
        halves = [1, 1] if spp <= 1 else [spp // 2, spp - spp // 2]
        renders = [{"seed": settings.seed, "spp": halves[0]}, {"seed": settings.seed + 1, "spp": halves[1]}]
        outs = []
        for k in range(max(1, n)):
            result = run_job(inputs, "physical", renders, settings.threads, settings.timeout_s)
            a, b = result.images
            if spp <= 1:
                image = a
            else:
                image = (a.astype(np.float64) * halves[0] + b.astype(np.float64) * halves[1]) / spp
            noise = noise_from_halves(a, b, halves[0], halves[1])
            rep = result.report
            rs = rep["renders"]
            timing = {"render_s": sum(r["render_s"] for r in rs) if spp > 1 else rs[0]["render_s"],
                      "wall_s": result.wall_s, "startup_s": rep["startup_s"], "load_s": rep["load_s"]}
            if k == 0:
                timing["compile_s"] = sum(r["compile_s"] for r in rs)
            choice = result.variant
            extra = {"noise": noise, "spp": spp, "variant": rep["variant"],
                     "llvm_path": choice.llvm_path if choice else None, "seeds": [r["seed"] for r in renders],
                     "kernels": sum(r["kernels"] for r in rs), "kernel_cache_hits": sum(r["cache_hits"] for r in rs),
                     "worker": worker_extra(rep)}
            outs.append(RenderOutput(image=np.asarray(image, dtype=np.float32), timing=timing,
                                     engine=engine_info(self.name, choice), deviations=ms.deviations,
                                     engine_inputs=inputs, log=result.log, extra=extra))
        return outs

    def quality_knobs(self) -> list[QualityKnob]:
        return [
            QualityKnob("spp", (1, 4, 16, 64, 256, 1024), "samples per pixel: noise falls as 1/sqrt(spp), time "
                        "grows linearly", default=DEFAULT_SPP),
            QualityKnob("max_depth", (1, 2, 3, 4, 6, 8), "lecture ray generations (path max_depth = this + 1)",
                        default=None),
            QualityKnob("integrator", INTEGRATORS, "path: backward from the camera; ptracer: forward from the "
                        "lights (the lecture's forward ray tracing), blind to mirrors and smooth glass",
                        default=DEFAULT_INTEGRATOR),
        ]
