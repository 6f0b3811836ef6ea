"""The attenuation laws the emulated references use (reference_tracer.pack.ATTENUATION_LAWS): runtime data in
the light row, evaluated by the one compiled kernel; checked at a pixel computed by hand."""

from __future__ import annotations

import numpy as np
import pytest
from rt_scenes import material, scene, sphere

import reference_tracer as rt


def _centre_with(light: dict) -> float:
    """Diffuse-only unit sphere seen head-on; the light 2 units in front of the hit point p = (0, 0, 1), so
    N·L = 1, d = 2, and the centre pixel is kd·f_att (no ambient)."""
    sc = scene([sphere((0.0, 0.0, 0.0), 1.0, "m")], {"m": material((1.0, 1.0, 1.0), ka=0.0, kd=0.5)},
               [{"position": (0.0, 0.0, 3.0), "intensity": (1.0, 1.0, 1.0)}], width=11, height=11,
               ambient=(0.0, 0.0, 0.0))
    sc["light"][0].update(light)
    return float(rt.render(sc).image[5, 5, 0])


@pytest.mark.parametrize("light, f_att", [
    ({"attenuation": [0.25, 0.25, 0.0]}, 1.0),  # lecture: min(1, 1/(0.25 + 0.5)) = 1 (clamped)
    ({"attenuation": [0.25, 0.25, 0.0], "attenuation_law": "lecture"}, 1.0),
    ({"attenuation": [0.25, 0.25, 0.0], "attenuation_law": "unclamped"}, 1.0 / 0.75),
    ({"attenuation": [0.4, 0.0, 0.12], "attenuation_law": "unclamped"}, 1.0 / (0.4 + 0.12 * 4.0)),
    # POV-Ray's fade: scale · 2/(1 + (d/fd)^fp) with scale 0.3, fd 1.5, fp 1.7
    ({"attenuation": [0.3, 1.5, 1.7], "attenuation_law": "povray-fade"}, 0.3 * 2.0 / (1.0 + (2.0 / 1.5) ** 1.7)),
])
def test_attenuation_law_at_a_hand_computed_pixel(light, f_att):
    np.testing.assert_allclose(_centre_with(light), 0.5 * f_att, rtol=1e-12)


def test_unknown_law_is_a_clear_error():
    with pytest.raises(ValueError, match=r"light\[0\]\.attenuation_law: expected one of lecture"):
        _centre_with({"attenuation_law": "inverse-cube"})
