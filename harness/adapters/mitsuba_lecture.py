"""Mitsuba 3 in lecture mode (``mitsuba``): Mitsuba's ray generation and intersection, the lecture model's shading.

The shading is the Python Whitted integrator ``rtbench_whitted`` (:mod:`harness.adapters.mitsuba_whitted`);
the scene is written by :mod:`harness.converters.mitsuba_dict` as ``scene.xml`` (+ ``polygons_<material>.ply``) and
rendered in a child process (:mod:`harness.adapters.mitsuba_runner`) with the variant chosen by
:mod:`harness.mitsuba_variant` (``llvm_ad_rgb`` with a working libLLVM, else ``scalar_rgb``).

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
secondary/shadow ray origin     hit point + 1e-4·(1 + max|p|) along the new ray (not ``spawn_ray``)
==============================  =================================================================================

Known deviations: float32 arithmetic (relative error ~1e-6: > 100 dB PSNR against the reference tracer); planes
are finite rectangles of 1e4 × the scene extent.
"""

from __future__ import annotations

from harness.adapters.base import (
    Conversion,
    EngineInfo,
    QualityKnob,
    RenderOutput,
    RenderSettings,
)
from harness.adapters.mitsuba_runner import engine_info, run_job
from harness.converters.mitsuba_dict import ENGINE_LECTURE, lecture_scene
from harness.images import box_downsample
from harness.scene import Scene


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
        ms = lecture_scene(scene, settings)
        inputs = ms.engine_inputs()
        result = run_job(inputs, "lecture", [{"seed": settings.seed, "spp": 1}], settings.threads,
                         settings.timeout_s)
        image = box_downsample(result.images[0], ms.samples).astype("float32")
        r = result.report["renders"][0]
        timing = {"render_s": r["render_s"], "compile_s": r["compile_s"], "wall_s": result.wall_s,
                  "startup_s": result.report["startup_s"]}
        choice = result.variant
        info = engine_info(self.name, choice)
        extra = {"variant": result.report["variant"], "llvm_path": choice.llvm_path if choice else None,
                 "variant_reason": choice.reason if choice else "", "kernels": r["kernels"],
                 "kernel_cache_hits": r["cache_hits"], "film": [ms.width * ms.samples, ms.height * ms.samples]}
        return RenderOutput(image=image, timing=timing, engine=info, deviations=ms.deviations,
                            engine_inputs=inputs, log=result.log, extra=extra)

    def quality_knobs(self) -> list[QualityKnob]:
        return [
            QualityKnob("samples", (1, 2, 4), "n×n pixel-centre grid per pixel (film n·W × n·H, box-filtered): "
                        "n² rays per pixel, smoother edges", default=None),
            QualityKnob("max_depth", (1, 2, 3, 4, 6, 8), "ray generations (scene max_depth by default)",
                        default=None),
        ]
