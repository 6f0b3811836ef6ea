"""MitsubaPhysicalAdapter: renders, reports its noise (two seeds), and lists its deviations (real Mitsuba)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from harness.engines.base import RenderSettings
from harness.engines.mitsuba_physical.adapter import MitsubaPhysicalAdapter, noise_from_halves
from harness.scene import load_scene

pytestmark = [pytest.mark.mitsuba, pytest.mark.slow,
              pytest.mark.skipif(importlib.util.find_spec("mitsuba") is None, reason="mitsuba not installed")]

SCENES = Path(__file__).resolve().parents[4] / "scenes"


def test_noise_estimator_on_synthetic_halves() -> None:
    rng = np.random.default_rng(1)
    truth = np.full((64, 64, 3), 0.5)
    a = truth + rng.normal(0, 0.1, truth.shape)
    b = truth + rng.normal(0, 0.1, truth.shape)
    n = noise_from_halves(a, b, 8, 8)
    assert abs(n["sigma_half"] - 0.1) < 0.005
    assert abs(n["sigma"] - 0.1 / np.sqrt(2)) < 0.005  # the noise of the mean of both halves
    assert n["spp"] == 16


def test_physical_renders_and_noise_falls_with_spp() -> None:
    adapter = MitsubaPhysicalAdapter()
    if not adapter.probe().available:
        pytest.skip("mitsuba unusable")
    scene = load_scene(SCENES / "hard-shadows.toml").with_camera(width=32, height=24)
    low = adapter.render(scene, RenderSettings(spp=4))
    high = adapter.render(scene, RenderSettings(spp=64))
    for out in (low, high):
        assert out.image.shape == (24, 32, 3) and out.image.dtype == np.float32
        assert np.isfinite(out.image).all() and out.image.max() > 0
        assert out.timing["wall_s"] > 0 and "compile_s" in out.timing
        assert "estimator" in out.extra["noise"]
    assert high.extra["noise"]["spp"] == 64 and low.extra["noise"]["spp"] == 4
    ratio = low.extra["noise"]["sigma"] / high.extra["noise"]["sigma"]
    assert 2.5 < ratio < 6.5  # 16× the samples → ~4× less noise
    assert 'type="path"' in high.engine_inputs["scene.xml"]


def test_every_mapping_is_a_deviation() -> None:
    conv = MitsubaPhysicalAdapter().convert(load_scene(SCENES / "glass-sphere.toml"), RenderSettings())
    features = {d.feature for d in conv.deviations}
    assert {"path-tracing", "point-light-falloff", "material-glass-dielectric"} <= features
    assert all(d.engine == "mitsuba-physical" and d.why and d.expected_effect for d in conv.deviations)


def test_quality_knobs() -> None:
    knobs = {k.name: k for k in MitsubaPhysicalAdapter().quality_knobs()}
    assert knobs["spp"].values == (1, 4, 16, 64, 256, 1024) and knobs["spp"].default == 64
    assert "max_depth" in knobs


def test_quality_knob_integrator_path_and_ptracer() -> None:
    knobs = {k.name: k for k in MitsubaPhysicalAdapter().quality_knobs()}
    assert knobs["integrator"].values == ("path", "ptracer") and knobs["integrator"].default == "path"


def test_ptracer_converges_to_path_on_a_diffuse_scene_and_misses_a_mirror() -> None:
    """Forward and backward estimate the same image where no BSDF is a delta (hard-shadows: diffuse and
    Blinn-Phong only); through a mirror (facing-mirrors) the particle tracer sees nothing."""
    adapter = MitsubaPhysicalAdapter()
    if not adapter.probe().available:
        pytest.skip("mitsuba unusable")
    scene = load_scene(SCENES / "hard-shadows.toml").with_camera(width=32, height=24)
    path = adapter.render(scene, RenderSettings(spp=256))
    fwd = adapter.render(scene, RenderSettings(spp=256, options={"integrator": "ptracer"}))
    assert 'type="ptracer"' in fwd.engine_inputs["scene.xml"] and "particle-tracing" in {
        d.feature for d in fwd.deviations}
    assert np.isfinite(fwd.image).all()
    # mean radiance agrees within the two estimators' noise (a 5 % band: 32×24×256 paths each)
    assert abs(float(fwd.image.mean()) / float(path.image.mean()) - 1.0) < 0.05


MIRROR_ONLY = """
[scene]
name = "mirror-only"
max_depth = 2
[camera]
eye = [0.0, 1.0, 4.0]
look_at = [0.0, 1.0, 0.0]
fov = 30.0
width = 16
height = 12
[[light]]
position = [0.0, 3.0, 6.0]
intensity = [1.0, 1.0, 1.0]
[material.mirror]
color = [1.0, 1.0, 1.0]
kd = 0.0
ks = 0.0
kr = 0.9
[material.white]
color = [0.8, 0.8, 0.8]
kd = 0.8
[[object]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "mirror"
[[object]]
type = "sphere"
center = [0.0, 1.0, 6.0]
radius = 1.0
material = "white"
"""


def test_ptracer_sees_nothing_through_a_mirror(tmp_path: Path) -> None:
    """The camera sees only a mirror (a delta BSDF) reflecting a lit diffuse sphere behind it: the path
    tracer shows the sphere, the particle tracer cannot connect the mirror to the pinhole camera (black)."""
    adapter = MitsubaPhysicalAdapter()
    if not adapter.probe().available:
        pytest.skip("mitsuba unusable")
    (tmp_path / "mirror-only.toml").write_text(MIRROR_ONLY, encoding="utf-8")
    scene = load_scene(tmp_path / "mirror-only.toml")
    path = adapter.render(scene, RenderSettings(spp=16))
    fwd = adapter.render(scene, RenderSettings(spp=16, options={"integrator": "ptracer"}))
    assert path.image.max() > 0.01
    assert float(np.abs(fwd.image).max()) == 0.0
