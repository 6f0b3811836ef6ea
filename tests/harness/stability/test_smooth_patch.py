"""The smooth-patch stability family (issue 26): a smooth quad at scales 1e-6 … 1e6, every pixel kd·N_s·L of the
interpolated normal, the same image at every scale; the reference meets it in both precisions, and the measure
fails a flat or a raw-normal rendering."""

from __future__ import annotations

import numpy as np
import pytest

import reference_tracer as rt
from harness.stability import analytic as A
from harness.stability import cases as C
from harness.stability import generators as G


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_the_reference_meets_the_analytic_smooth_patch(scale: float, precision: str) -> None:
    sc = G.smooth_patch_scene(scale)
    e = A.smooth_patch_expectation(sc)
    m = C.measure_smooth(rt.render(sc.to_dict(), precision=precision, threads=1).image, e, None)
    assert m.passed and m.metrics["background_pixels"] == 0, m.summary
    assert m.error <= (1e-12 if precision == "float64" else 1e-6)  # far inside SMOOTH_ABS_ERR (POV's half float)


def test_a_flat_rendering_fails_the_family() -> None:
    sc = G.smooth_patch_scene(1.0)
    d = sc.to_dict()
    del d["object"][0]["normals"]
    m = C.measure_smooth(rt.render(d, threads=1).image, A.smooth_patch_expectation(sc), None)
    assert not m.passed and m.error > 10 * C.SMOOTH_ABS_ERR


def test_the_family_is_in_the_case_list() -> None:
    ids = {c.id for c in C.all_cases() if c.family == "smooth-patch"}
    assert len(ids) == len(C.SMOOTH_SCALES) and {c.id for c in C.select(quick=True)} & ids
    assert np.isfinite(A.smooth_patch_expectation(G.smooth_patch_scene(1e3)).expected).all()


def test_the_grazing_case_turns_the_shading_normal_away_and_the_reference_flips_it_by_its_own_sign() -> None:
    from reference_tracer.pixel_trace import trace_pixel

    sc = G.smooth_patch_scene(1.0, grazing=True)
    e = A.smooth_patch_expectation(sc)
    m = C.measure_smooth(rt.render(sc.to_dict(), threads=1).image, e, None)
    assert m.passed and m.error <= 1e-12, m.summary
    d = sc.to_dict()
    hits = [trace_pixel(d, x, y).samples[0].root.hit for y in range(0, 36, 3) for x in range(0, 48, 4)
            if e.classes[y, x] == 1]
    flipped = [h for h in hits if np.dot(h.n_shading, h.n_geo) < 0]  # N_s faced away while N_g faced the eye
    assert len(hits) >= 20 and len(flipped) >= len(hits) // 2
    assert all(h.entering for h in flipped)  # the geometric normal still decides entering
    lit = e.expected[..., 0][e.classes == 1]
    assert (lit > 0.1).sum() > 100  # the flipped part is lit: its value checks the flipped normal itself
