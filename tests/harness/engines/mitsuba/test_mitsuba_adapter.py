"""MitsubaLectureAdapter against the reference tracer (real Mitsuba 3 in a worker process, small images)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from harness.engines.base import RenderError, RenderSettings
from harness.engines.mitsuba.adapter import MitsubaLectureAdapter
from harness.engines.mitsuba.converter import lecture_scene
from harness.engines.mitsuba.runner import get_worker, run_job
from harness.metrics import psnr
from harness.scene import Scene, load_scene, scene_from_dict

pytestmark = [pytest.mark.mitsuba, pytest.mark.slow,
              pytest.mark.skipif(importlib.util.find_spec("mitsuba") is None, reason="mitsuba not installed")]

SCENES = Path(__file__).resolve().parents[4] / "scenes"
#: feature scene → the lecture feature it exercises
FEATURES = {
    "hard-shadows": "diffuse + specular + shadow",
    "transparent-shadow": "transparent shadows (kt products)",
    "polygons": "polygons (concave, ear-clipped)",
    "facing-mirrors": "reflection, max_depth 8",
    "glass-sphere": "refraction",
    "total-internal-reflection": "TIR convention",
    "tir-reflective-prism": "TIR with kr > 0 (one mirror ray of weight 1)",
    "whitted-1980": "reflection + refraction branching, background",
    "attenuation": "f_att",
    "facing-mirrors-attenuated": "ray_attenuation: w(d) on every reflected ray, w(∞) = 0 on escaping ones",
}
W, H = 48, 36


def reference_image(scene: Scene, samples: int | None = None) -> np.ndarray:
    rt = pytest.importorskip("reference_tracer")
    return np.asarray(rt.render(scene.to_dict(), samples=samples, threads=1).image, dtype=np.float64)


@pytest.fixture(scope="module")
def adapter() -> MitsubaLectureAdapter:
    a = MitsubaLectureAdapter()
    info = a.probe()
    if not info.available:
        pytest.skip(f"mitsuba unusable: {info.reason}")
    return a


@pytest.mark.parametrize("name", list(FEATURES))
def test_lecture_mode_matches_reference(adapter: MitsubaLectureAdapter, name: str) -> None:
    scene = load_scene(SCENES / f"{name}.toml").with_camera(width=W, height=H)
    out = adapter.render(scene, RenderSettings())
    assert out.image.shape == (H, W, 3) and out.image.dtype == np.float32
    value = psnr(reference_image(scene), out.image)
    assert value >= 100.0, f"{name} ({FEATURES[name]}): {value:.1f} dB"
    assert set(out.timing) >= {"render_s", "wall_s", "startup_s", "compile_s"}
    assert out.timing["wall_s"] >= out.timing["render_s"] >= 0.0
    assert "scene.xml" in out.engine_inputs
    # rays by kind, counted by the reference's rules: equal to the reference's, exactly (the suite gates them)
    rt = pytest.importorskip("reference_tracer")
    assert out.extra["ray_rules"] == "reference"
    assert out.rays == rt.render(scene.to_dict(), threads=1).rays, name


ASYM = {
    "scene": {"name": "asym", "max_depth": 1, "ambient": [0.1, 0.1, 0.1], "background": [0.0, 0.0, 0.3]},
    "camera": {"eye": [0.0, 0.0, 5.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
               "width": 40, "height": 24, "samples": 1},
    "light": [{"position": [2.0, 3.0, 6.0], "intensity": [1.0, 1.0, 1.0]}],
    "material": {"red": {"color": [1.0, 0.0, 0.0], "ka": 0.2, "kd": 0.8, "ks": 0.0},
                 "green": {"color": [0.0, 1.0, 0.0], "ka": 0.2, "kd": 0.8, "ks": 0.0}},
    "object": [{"type": "sphere", "center": [-1.5, 0.6, 0.0], "radius": 0.5, "material": "red"},
               {"type": "polygon", "vertices": [[0.8, -1.2, 0.0], [1.8, -1.2, 0.0], [1.8, -0.2, 0.0]],
                "material": "green"}],
}


def test_orientation_not_mirrored(adapter: MitsubaLectureAdapter) -> None:
    """Red sphere upper left, green triangle lower right, on a non-square image; row 0 is the top."""
    scene = scene_from_dict(ASYM)
    img = adapter.render(scene, RenderSettings()).image
    h, w = img.shape[:2]
    red = img[..., 0] > 0.15
    green = img[..., 1] > 0.15
    ry, rx = np.argwhere(red).mean(axis=0)
    gy, gx = np.argwhere(green).mean(axis=0)
    assert rx < w / 2 and ry < h / 2, "the red sphere must be in the upper left"
    assert gx > w / 2 and gy > h / 2, "the green triangle must be in the lower right"
    assert psnr(reference_image(scene), img) >= 100.0


def test_samples_supersample_and_box_filter(adapter: MitsubaLectureAdapter) -> None:
    scene = scene_from_dict(ASYM).with_camera(width=24, height=16)
    out = adapter.render(scene, RenderSettings(samples=2))
    assert out.image.shape == (16, 24, 3)
    assert out.extra["film"] == [48, 32]
    assert psnr(reference_image(scene, samples=2), out.image) >= 100.0


def test_convert_emits_only_what_the_scene_uses() -> None:
    scene = load_scene(SCENES / "hard-shadows.toml")
    xml = lecture_scene(scene, RenderSettings()).xml()
    assert 'type="rtbench_whitted"' in xml and '<integer name="max_depth" value="1"/>' in xml
    assert "<emitter" not in xml and "attenuation" not in xml and "background" not in xml
    assert 'name="kt"' not in xml  # opaque materials carry no refraction parameters
    assert '<rfilter type="box"/>' in xml and '<boolean name="jitter" value="false"/>' in xml
    deep = lecture_scene(scene, RenderSettings(max_depth=6)).xml()
    assert '<integer name="max_depth" value="6"/>' in deep
    att = lecture_scene(load_scene(SCENES / "attenuation.toml"), RenderSettings()).xml()
    assert "light_1_attenuation" in att


def test_deviations_listed(adapter: MitsubaLectureAdapter) -> None:
    conv = adapter.convert(load_scene(SCENES / "hard-shadows.toml"), RenderSettings())
    features = {d.feature for d in conv.deviations}
    assert {"float32", "finite-plane"} <= features
    # float32 excuses nothing: every canonical scene agrees to > 130 dB (a deviation naming terms would hide bugs)
    assert next(d for d in conv.deviations if d.feature == "float32").terms == ()
    assert all(d.engine == "mitsuba" and d.why and d.expected_effect for d in conv.deviations)


def test_worker_crash_is_a_render_error() -> None:
    with pytest.raises(RenderError) as info:
        run_job({"scene.xml": "<scene version='3.0.0'><shape type='nonexistent_plugin'/></scene>"},
                "lecture", [{"seed": 0, "spp": 1}], timeout_s=120)
    assert "nonexistent_plugin" in info.value.log


def test_quality_knobs() -> None:
    knobs = {k.name: k for k in MitsubaLectureAdapter().quality_knobs()}
    assert knobs["samples"].values == (1, 2, 4)
    assert "max_depth" in knobs


# A wall standing on the edge of a floor, the light behind the wall: floor points within ~1e-4 of the wall's
# foot are in its shadow. The former origin offset (1e-4·(1 + max|p|) *along* the shadow ray) started those
# shadow rays beyond the wall, so light leaked through it (attenuation 72 dB and facing-mirrors 56 dB at
# 320×240). Pixels (136, 77) and (183, 77) of the canonical attenuation scene hit the floor 5e-5 from a wall; this
# test renders the whole scene (Mitsuba ~0.3 s) and checks those pixels.
def test_no_light_leak_at_a_walls_foot(adapter: MitsubaLectureAdapter) -> None:
    scene = load_scene(SCENES / "attenuation.toml")
    assert (scene.camera.width, scene.camera.height) == (320, 240)
    out = adapter.render(scene, RenderSettings())  # full size: the leak needs these exact pixel centres
    ref = reference_image(scene)
    assert abs(float(out.image[77, 136, 0]) - float(ref[77, 136, 0])) < 1e-5, "light leaks through the wall"
    assert abs(float(out.image[77, 183, 0]) - float(ref[77, 183, 0])) < 1e-5
    assert psnr(ref, out.image) >= 120.0


def test_render_many_one_worker_cold_then_warm(adapter: MitsubaLectureAdapter) -> None:
    scene = load_scene(SCENES / "hard-shadows.toml").with_camera(width=24, height=18)
    outs = adapter.render_many(scene, RenderSettings(), 3)
    assert len(outs) == 3
    assert "compile_s" in outs[0].timing and all("compile_s" not in o.timing for o in outs[1:])
    pids = {o.extra["worker"]["pid"] for o in outs}
    assert len(pids) == 1, "all repeats in one worker process"
    startup = {o.timing["startup_s"] for o in outs}
    assert len(startup) == 1 and startup.pop() > 0  # the process's one-time cost, on every record
    for o in outs[1:]:
        assert not o.extra["worker"]["fresh"]
        assert o.timing["wall_s"] < o.timing["startup_s"]  # a warm render does not pay the start-up again
        assert np.array_equal(o.image, outs[0].image)
    # the next scene reuses the same worker (Mitsuba imported once per process)
    other = adapter.render(load_scene(SCENES / "polygons.toml").with_camera(width=24, height=18), RenderSettings())
    assert other.extra["worker"]["pid"] in pids and not other.extra["worker"]["fresh"]


def test_dead_worker_is_restarted(adapter: MitsubaLectureAdapter) -> None:
    import os
    import signal

    scene = scene_from_dict(ASYM).with_camera(width=16, height=12)
    first = adapter.render(scene, RenderSettings())
    os.kill(first.extra["worker"]["pid"], signal.SIGKILL)
    from harness.engines.mitsuba.variant import choose_variant

    worker = get_worker(choose_variant())
    assert worker.proc is not None
    worker.proc.wait(timeout=30)  # dead before the next job: it must start a new worker, not fail
    again = adapter.render(scene, RenderSettings())
    assert again.extra["worker"]["fresh"] and again.extra["worker"]["pid"] != first.extra["worker"]["pid"]
    assert again.timing["wall_s"] >= again.timing["startup_s"]  # this render paid the start-up
    assert np.array_equal(again.image, first.image)


def test_worker_abort_and_timeout_are_render_errors(adapter: MitsubaLectureAdapter) -> None:
    from harness.engines.mitsuba.variant import choose_variant

    worker = get_worker(choose_variant())
    worker.ensure(120)
    pid = worker.pid
    with pytest.raises(RenderError) as info:
        worker.request({"op": "abort"}, 60)
    assert "abort requested" in info.value.log and not info.value.timed_out
    worker.ensure(120)
    with pytest.raises(RenderError) as info:
        worker.request({"op": "sleep", "seconds": 60}, 0.5)
    assert info.value.timed_out and not worker.alive()
    assert worker.ensure(120) and worker.pid not in (pid, None)


def test_finite_plane_emulation_matches_mitsuba(adapter: MitsubaLectureAdapter) -> None:
    """The finite-plane deviation's emulation (the plane as Mitsuba's rectangle, a 4-vertex polygon in the
    reference tracer) is an image Mitsuba matches as closely as the lecture one: the proof is sound."""
    from harness.emulation import emulation_edits
    from harness.engines.reference.adapter import ReferenceAdapter

    scene = load_scene(SCENES / "hard-shadows.toml").with_camera(width=W, height=H)
    out = adapter.render(scene, RenderSettings())
    edits = emulation_edits([d.to_dict() for d in out.deviations])
    assert [e["object"] for e in edits] == [k for k, o in enumerate(scene.to_dict()["object"])
                                           if o["type"] == "plane"]
    emu = ReferenceAdapter().render(scene, RenderSettings(threads=1, options={"emulate": edits}))
    assert psnr(emu.image, out.image) >= 100.0
    assert emu.rays == out.rays


def test_ray_attenuation_at_segment_1e6_sees_the_backdrop(adapter: MitsubaLectureAdapter) -> None:
    """The stability case ray-attenuation-1e+06: every mirror ray travels 1e6 to the backdrop, w ≈ 4e-11. With
    the plane stand-in's half-size at 1e10 Mitsuba's rectangle normal was 0 and every pixel black (the mirror
    ray's miss value); capped at RECTANGLE_HALF_MAX the image matches the analytic one within 2 %."""
    from harness.stability import analytic as A
    from harness.stability.cases import MAX_REL_ERR
    from harness.stability.generators import ray_attenuation_scene

    scene = ray_attenuation_scene(1e6)
    out = adapter.render(scene, RenderSettings(threads=1))
    expected = A.ray_attenuation_expectation(scene).expected
    rel = np.abs(np.asarray(out.image, dtype=np.float64) / expected - 1.0).max()
    assert rel <= MAX_REL_ERR, f"max rel err {rel:.3g}"
