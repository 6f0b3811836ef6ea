"""MitsubaPhysicalAdapter: renders, reports its noise (two seeds), and lists its deviations (real Mitsuba)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from harness.adapters.base import RenderSettings
from harness.adapters.mitsuba_physical import MitsubaPhysicalAdapter, noise_from_halves
from harness.scene import load_scene

pytestmark = [pytest.mark.mitsuba, pytest.mark.slow,
              pytest.mark.skipif(importlib.util.find_spec("mitsuba") is None, reason="mitsuba not installed")]

SCENES = Path(__file__).resolve().parents[3] / "scenes"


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
