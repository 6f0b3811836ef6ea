"""A whole frame of the canonical benchmark scene (:func:`benchkit.frame_scene`: mirror, glass and diffuse
spheres on a plane, two lights, depth 4) rendered by the reference tracer, and POV-Ray's own trace time for
the same scene in the same run when POV-Ray is installed.

Size: 512 × 512 (full) or 128 × 128 (quick). ``mrays_per_s`` counts the rays the tracer reports
(``rays_total``) (``TraceResult.rays["total"]``) or, when it reports none, the primary rays; ``render_s`` is
the wall time of one
``render()`` call after a warm-up call (compilation excluded; the tracer's own ``timing["render_s"]`` is kept
as
``tracer_render_s``). The bound is the streaming copy of one float32 ray per pixel
(28 B/ray) — a normaliser of the machine's speed at that moment, not an attainable figure for a whole frame.
"""

from __future__ import annotations

from typing import Any

import benchkit as B
import numpy as np
import pytest
from conftest import measure

pytestmark = pytest.mark.bench


def _scene(size: int) -> Any:
    from harness.scene import scene_from_dict

    return scene_from_dict(B.frame_scene(size), label="<bench frame>")


def _povray_render_s(scene: Any, repeats: int) -> tuple[float | None, str]:
    """POV-Ray's best render_s (its own trace time, parsing excluded) over ``repeats`` renders with the same
    thread count as the reference tracer, or (None, why not)."""
    try:
        from harness.adapters import get_adapter
        from harness.adapters.base import RenderSettings

        adapter = get_adapter("povray")
    except Exception as exc:  # noqa: BLE001 — optional peer
        return None, f"povray adapter unavailable: {exc}"
    try:
        info = adapter.probe()
        if not info.available:
            return None, f"povray not available: {info.reason}"
        times = []
        for _ in range(repeats):
            out = adapter.render(scene, RenderSettings(threads=B.threads()))
            times.append(float(out.timing["render_s"]))
        return min(times), f"povray {info.version}"
    except Exception as exc:  # noqa: BLE001 — a failing peer must not fail the benchmark
        return None, f"povray failed: {type(exc).__name__}: {exc}"


def test_frame(benchmark: Any) -> None:
    """One whole frame, depth 4, 1 sample per pixel, float64 (the reference precision)."""
    render = pytest.importorskip("reference_tracer").render
    size = B.config()["frame"]
    scene = _scene(size)
    scene_dict = scene.to_dict()
    holder: dict[str, Any] = {}

    def work() -> None:
        holder["out"] = render(scene_dict, precision="float64", threads=B.threads())

    o, d = B.sphere_rays(size * size)  # one ray per pixel for the bound
    primary = size * size
    extra = measure(benchmark, kernel="frame", engine="reference", work=work, n_rays=primary,
                    bound_rays=(o, d),
                    rounds=B.config()["frame_rounds"], source="reference_tracer", objects=4, dtype="float64",
                    width=size, height=size, max_depth=4)
    rays_total = B.rays_total(holder.get("out"))
    best = float(benchmark.stats.stats.min)  # one timed call (RTBENCH_BENCH_SLOWDOWN renders per call)
    extra["render_s"] = best
    out = holder.get("out")
    if out is not None and isinstance(getattr(out, "timing", None), dict):
        extra["tracer_render_s"] = out.timing.get("render_s")
    if rays_total:  # count every ray the tracer traced, not only the primary ones
        extra["rays_total"] = rays_total
        scale = rays_total / primary
        extra["mrays_per_s"] *= scale
        extra["fraction_of_bound"] *= scale
        extra["fraction_of_bound_best"] *= scale
    pov_s, why = _povray_render_s(scene, repeats=B.config()["frame_rounds"])
    extra["povray"] = why
    if pov_s:
        extra["povray_render_s"] = pov_s
        extra["ratio_to_povray"] = pov_s / best  # > 1: the reference tracer is faster than POV-Ray
    image = B.image_of(holder.get("out"))
    if image is not None:
        assert np.isfinite(image).all()
