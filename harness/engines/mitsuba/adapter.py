"""Mitsuba 3 in lecture mode (``mitsuba``): Mitsuba's ray generation and intersection, the lecture model's shading.

The shading is the Python Whitted integrator ``rtbench_whitted`` (:mod:`harness.engines.mitsuba.whitted`);
the scene is written by :mod:`harness.engines.mitsuba.converter` as ``scene.xml`` (+ ``polygons_<material>.ply``) and
rendered in this process's persistent Mitsuba worker process (:mod:`harness.engines.mitsuba.runner`: Mitsuba
is imported and its variant set once per process, not per render) with the variant chosen by
:mod:`harness.engines.mitsuba.variant` (``llvm_ad_rgb`` with a working libLLVM, else ``scalar_rgb``).

Timing per render (seconds): ``startup_s`` = the worker's one-time start-up (interpreter + ``import mitsuba``
+ ``set_variant`` + plugin registration), reported on every render as the process's cost; ``wall_s`` = the
job as the parent sees it (inputs written, scene load, render, image back): ``startup_s + load + render`` for
the render that started the worker (``extra["worker"]["fresh"]``), ``load + render`` for every later one (a
warm engine); ``compile_s`` = JIT compilation, only on the first render of a :meth:`render_many` batch (later
ones reuse its kernels); ``render_s`` = ``mi.render`` minus ``compile_s``; ``load_s`` = ``mi.load_file``.

Mapping (lecture term → Mitsuba 3)
==================================

==============================  =================================================================================
lecture                         Mitsuba 3
==============================  =================================================================================
camera eye, look_at, up, fov    ``perspective``, ``fov_axis="y"``, ``to_world`` = ``lookat`` (pixel-centre rays
                                equal the TEAM.md formula to ~1e-7; the image is not mirrored)
pixel centres, samples = n      ``stratified`` sampler, 1 sample, ``jitter=false``, ``box`` rfilter on an
                                n·W × n·H film; n×n blocks box-filtered back (images.box_downsample)
sphere / plane / polygon        ``sphere`` / huge ``rectangle`` / ear-clipped ``ply`` mesh with face normals
material O_d, ka … ior          ``rtbench_lecture_material`` BSDF (parameter carrier, read per hit)
I_a, background, lights         ``rtbench_whitted`` properties (no Mitsuba emitters)
every lecture term, max_depth   ``rtbench_whitted`` (depth-first ray tree in one loop, any max_depth)
secondary/shadow ray origin     hit point moved clear of its surface by a float32 error bound, along the new
                                ray by at most 2× that bound, the rest along the normal (not ``spawn_ray``)
==============================  =================================================================================

Rays by kind (``RenderOutput.rays``) come from the integrator's AOVs, counted by the reference tracer's rules
(``extra["ray_rules"] = "reference"``): the suite fails a cell whose counts differ from the reference's.

Known deviations: float32 arithmetic (relative error ~1e-6: > 130 dB PSNR against the reference tracer on
every canonical scene at 320×240, so it is declared with no lecture terms); planes are finite rectangles of
1e4 × the scene extent.
"""

from __future__ import annotations

from harness.engines.base import (
    Conversion,
    EngineInfo,
    QualityKnob,
    RenderOutput,
    RenderSettings,
)
from harness.engines.mitsuba.converter import ENGINE_LECTURE, lecture_scene
from harness.engines.mitsuba.runner import engine_info, run_job, worker_extra
from harness.images import box_downsample
from harness.scene import Scene

#: Ray kinds of the lecture integrator's AOVs ``rays_<kind>`` (the reference tracer's kinds).
RAY_KINDS = ("primary", "shadow", "reflected", "refracted")


def ray_counts(aovs: dict[str, float]) -> dict[str, int] | None:
    """Rays by kind from the integrator's summed ray AOVs (``rays_<kind>``,
    :data:`harness.engines.mitsuba.whitted.RAY_AOVS`; counted by the reference tracer's
    rules, so the suite gates them against the reference's counts), or None when the film had none."""
    if not all(f"rays_{kind}" in aovs for kind in RAY_KINDS):
        return None
    rays = {kind: int(round(aovs[f"rays_{kind}"])) for kind in RAY_KINDS}
    rays["total"] = sum(rays.values())
    return rays


class MitsubaLectureAdapter:
    """Mitsuba 3 rendering the exact lecture model through the ``rtbench_whitted`` integrator."""

    name = ENGINE_LECTURE
    lecture_model = True
    deterministic = True

    def probe(self) -> EngineInfo:
        return engine_info(self.name)

    def convert(self, scene: Scene, settings: RenderSettings) -> Conversion:
        ms = lecture_scene(scene, settings)
        return Conversion(ms.engine_inputs(), ms.deviations)

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        return self.render_many(scene, settings, 1)[0]

    def render_many(self, scene: Scene, settings: RenderSettings, n: int) -> list[RenderOutput]:
        """``n`` renders of ``scene`` in this process's persistent Mitsuba worker (one scene load each).

        Only the first carries ``compile_s`` (the later ones reuse its kernels: they are warm); every one
        carries the worker's ``startup_s`` (see :mod:`harness.engines.mitsuba.runner` for the timing rules).
        """
        ms = lecture_scene(scene, settings)
        inputs = ms.engine_inputs()
        outs = []
        for k in range(max(1, n)):
            result = run_job(inputs, "lecture", [{"seed": settings.seed, "spp": 1}], settings.threads,
                             settings.timeout_s)
            image = box_downsample(result.images[0], ms.samples).astype("float32")
            rep = result.report
            r = rep["renders"][0]
            timing = {"render_s": r["render_s"], "wall_s": result.wall_s, "startup_s": rep["startup_s"],
                      "load_s": rep["load_s"]}
            if k == 0:
                timing["compile_s"] = r["compile_s"]
            choice = result.variant
            extra = {"variant": rep["variant"], "llvm_path": choice.llvm_path if choice else None,
                     "variant_reason": choice.reason if choice else "", "kernels": r["kernels"],
                     "kernel_cache_hits": r["cache_hits"], "film": [ms.width * ms.samples, ms.height * ms.samples],
                     "worker": worker_extra(rep), "ray_rules": "reference"}
            outs.append(RenderOutput(image=image, timing=timing, engine=engine_info(self.name, choice),
                                     deviations=ms.deviations, rays=ray_counts(r.get("aovs") or {}),
                                     engine_inputs=inputs, log=result.log, extra=extra))
        return outs

    def quality_knobs(self) -> list[QualityKnob]:
        return [
            QualityKnob("samples", (1, 2, 4), "n×n pixel-centre grid per pixel (film n·W × n·H, box-filtered): "
                        "n² rays per pixel, smoother edges", default=None),
            QualityKnob("max_depth", (1, 2, 3, 4, 6, 8), "ray generations (scene max_depth by default)",
                        default=None),
        ]
