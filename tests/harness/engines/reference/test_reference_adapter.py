"""The reference adapter: protocol, settings and options, timings, rays, float32 output."""

from __future__ import annotations

import numpy as np
import pytest

from harness.engines import get_adapter
from harness.engines.base import RenderError, RenderSettings
from harness.engines.reference.adapter import ReferenceAdapter
from harness.scene import scene_from_dict

SCENE = {
    "scene": {"name": "adapter-test", "max_depth": 3, "ambient": [0.1, 0.1, 0.1], "background": [0.1, 0.2, 0.3]},
    "camera": {"eye": [0.0, 1.5, 5.0], "look_at": [0.0, 0.8, 0.0], "fov": 40.0, "width": 16, "height": 12},
    "light": [{"position": [3.0, 6.0, 4.0]}],
    "material": {"mirror": {"color": [0.8, 0.8, 0.8], "ks": 0.5, "kr": 0.6},
                 "floor": {"color": [0.6, 0.6, 0.6], "kd": 0.8}},
    "object": [{"type": "sphere", "center": [0.0, 1.0, 0.0], "radius": 1.0, "material": "mirror"},
               {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "floor"}],
}


@pytest.fixture(scope="module")
def scene():
    return scene_from_dict(SCENE, "adapter-test")


def test_protocol_and_probe() -> None:
    a = get_adapter("reference")
    assert isinstance(a, ReferenceAdapter)
    assert a.name == "reference" and a.lecture_model and a.deterministic
    info = a.probe()
    import numba

    assert info.available and info.version == numba.__version__
    knobs = {k.name: k for k in a.quality_knobs()}
    assert knobs["samples"].values == (1, 2, 4, 8)
    assert set(knobs["precision"].values) == {"float32", "float64"}
    assert {"max_depth", "resolution_scale"} <= set(knobs)


def test_convert_is_empty(scene) -> None:
    conv = ReferenceAdapter().convert(scene, RenderSettings())
    assert conv.engine_inputs == {} and conv.deviations == []


def test_render(scene) -> None:
    out = ReferenceAdapter().render(scene, RenderSettings())
    assert out.image.shape == (12, 16, 3) and out.image.dtype == np.float32
    assert {"render_s", "wall_s", "compile_s"} <= set(out.timing)
    assert out.timing["wall_s"] >= out.timing["render_s"] > 0
    assert out.rays["primary"] == 16 * 12 and out.rays["reflected"] > 0 and out.rays["refracted"] == 0
    assert out.deviations == []
    again = ReferenceAdapter().render(scene, RenderSettings())
    np.testing.assert_array_equal(out.image, again.image)


def test_settings_and_options(scene) -> None:
    a = ReferenceAdapter()
    s2 = a.render(scene, RenderSettings(samples=2, max_depth=1, threads=1))
    assert s2.rays["primary"] == 4 * 16 * 12 and s2.rays["reflected"] == 0
    f32 = a.render(scene, RenderSettings(precision="float32", options={"quadratic": "textbook",
                                                                       "offset": "fixed"}))
    ref = a.render(scene, RenderSettings())
    assert np.abs(f32.image - ref.image).mean() < 1e-3
    half = a.render(scene, RenderSettings(options={"resolution_scale": 0.5}))
    assert half.image.shape == (12, 16, 3) and half.rays["primary"] == 8 * 6
    np.testing.assert_array_equal(half.image[::2, ::2], half.image[1::2, 1::2])
    with pytest.raises(RenderError):
        a.render(scene, RenderSettings(options={"resolution_scale": 0.3}))
    with pytest.raises(RenderError):
        a.render(scene, RenderSettings(precision="float16"))


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_a_scene_at_the_radiance_bound_renders_finite_and_below_half_float(precision: str) -> None:
    """harness.scene bounds the lecture radiance by MAX_RADIANCE so that no engine overflows (POV-Ray's
    half-float EXR stops at 65 504): a scene pushed close to the bound renders finite, within the bound."""
    import copy

    from harness.scene import MAX_RADIANCE, radiance_bound

    d = copy.deepcopy(SCENE)
    d["scene"]["background"] = [0.9 * MAX_RADIANCE] * 3
    d["light"][0]["intensity"] = [3000.0] * 3
    s = scene_from_dict(d, "near-bound")
    bound = radiance_bound(s)[0]
    assert 0.5 * MAX_RADIANCE < bound <= MAX_RADIANCE
    img = ReferenceAdapter().render(s, RenderSettings(precision=precision)).image
    assert np.isfinite(img).all() and float(img.max()) <= bound * (1 + 1e-5) and float(img.max()) < 65504
