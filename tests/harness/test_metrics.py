"""Metrics on known pairs: identical images, a constant offset, a single bad pixel, HDR values, colours."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness import metrics as M


def _img(h: int = 24, w: int = 32, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (0.1 + 0.8 * rng.random((h, w, 3))).astype(np.float32)


def test_identical_images_hit_every_limit():
    a = _img()
    m, fmap = M.compute_metrics(a, a.copy())
    assert m.rmse == 0.0 and m.psnr == math.inf and m.max_abs == 0.0 and m.fail_fraction == 0.0
    assert m.ssim == pytest.approx(1.0)
    assert m.flip_mean == pytest.approx(0.0, abs=1e-7)
    assert m.delta_e2000_mean == pytest.approx(0.0, abs=1e-9)
    assert m.delta_e2000_p99 == pytest.approx(0, abs=1e-9)
    assert m.hdr_flip_mean is None  # nothing above 1
    assert fmap.shape == a.shape[:2]
    j = m.to_json()
    assert j["psnr"] is None and j["identical"] is True


def test_constant_offset_gives_known_rmse_and_psnr():
    a = np.full((16, 20, 3), 0.5, dtype=np.float64)
    b = a + 0.01
    assert M.rmse(a, b) == pytest.approx(0.01, rel=1e-9)
    assert M.psnr(a, b) == pytest.approx(40.0, rel=1e-9)
    v, pix = M.max_abs(a, b)
    assert v == pytest.approx(0.01)
    assert M.fail_fraction(a, b, pixel_threshold=0.005) == 1.0
    assert M.fail_fraction(a, b, pixel_threshold=0.02) == 0.0


def test_single_bad_pixel_location_and_fraction():
    a = np.zeros((10, 20, 3))
    b = a.copy()
    b[7, 13, 1] = 0.5  # row 7 (y), column 13 (x)
    v, pix = M.max_abs(a, b)
    assert v == 0.5 and pix == (13, 7)
    assert M.fail_fraction(a, b, 0.01) == pytest.approx(1 / 200)
    assert M.rmse(a, b) == pytest.approx(math.sqrt(0.25 / 600))


def test_delta_e2000_white_against_black_is_100():
    white = np.ones((4, 4, 3))
    black = np.zeros((4, 4, 3))
    assert M.delta_e2000(white, black).mean() == pytest.approx(100.0, abs=1e-6)


def test_ssim_sees_structure_and_clips():
    a = _img()
    assert M.ssim(a, a * 1.0) == pytest.approx(1.0)
    noisy = np.clip(a + np.random.default_rng(1).normal(0, 0.2, a.shape), 0, 1)
    assert M.ssim(a, noisy) < 0.9
    # above 1 is clipped: two images that differ only above 1 have SSIM 1
    assert M.ssim(a + 1.0, a + 2.0) == pytest.approx(1.0)


def test_ssim_on_tiny_images():
    a = _img(4, 5)
    assert M.ssim(a, a) == pytest.approx(1.0)
    assert M.ssim(_img(2, 2), _img(2, 2)) == 1.0


def test_flip_ldr_grows_with_error_and_hdr_only_above_one():
    a = _img()
    small = M.flip_ldr(a, np.clip(a + 0.01, 0, 1))[0]
    large = M.flip_ldr(a, np.clip(a + 0.2, 0, 1))[0]
    assert 0 < small < large <= 1
    assert M.flip_hdr(a, a + 0.01) is None
    hdr = M.flip_hdr(a * 4, a * 4 + 0.3)
    assert hdr is not None and hdr > 0


def test_error_maps_and_diff_scale():
    a = np.zeros((6, 8, 3))
    b = a.copy()
    b[2, 3] = 0.003
    m, fmap = M.compute_metrics(a, b)
    flip8, diff8, delta, k = M.error_maps(a, b, fmap)
    assert k == 100.0  # 10^floor(log10(1/0.003)) = 10^2
    assert flip8.shape == (6, 8, 3) and flip8.dtype == np.uint8
    assert diff8[2, 3, 0] == round(0.3 * 255) and diff8[0, 0, 0] == 0
    assert delta.dtype == np.float32 and delta[2, 3, 0] == pytest.approx(0.003)
    assert M.diff_scale(0.0) == 1.0 and M.diff_scale(0.5) == 1.0 and M.diff_scale(1e-9) == 1e6
    # magma: 0 → near black, 1 → pale yellow
    cm = M.magma(np.array([[0.0, 1.0]]))
    assert cm[0, 0].sum() < 30 and cm[0, 1, 0] > 200 and cm[0, 1, 1] > 200


def test_json_round_trip():
    a = _img()
    m, _ = M.compute_metrics(a, np.clip(a + 0.01, 0, 1))
    back = M.metrics_from_json(m.to_json())
    assert back.psnr == pytest.approx(m.psnr) and back.max_abs_pixel == m.max_abs_pixel
    ident, _ = M.compute_metrics(a, a)
    assert M.metrics_from_json(ident.to_json()).psnr == math.inf


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError):
        M.rmse(np.zeros((2, 2, 3)), np.zeros((2, 3, 3)))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_one_non_finite_pixel_is_failing_not_skipped(bad):
    """Issue 13: an image exact except for NaN pixels passed (NaN metrics skipped, NaN counted as passing)."""
    a = _img()
    b = a.copy()
    b[5, 9, 2] = bad  # row 5 (y), column 9 (x)
    b[20, 1, 0] = bad
    m, fmap = M.compute_metrics(a, b)
    assert m.nonfinite_pixels == 2 and m.nonfinite_pixel == (9, 5)
    assert m.fail_fraction == pytest.approx(2 / (24 * 32))
    assert m.max_abs == math.inf and m.max_abs_pixel == (9, 5)
    assert math.isnan(m.psnr) and m.scale_fit is None and m.psnr_scaled is None and m.hdr_flip_mean is None
    assert math.isfinite(m.flip_mean) and math.isfinite(m.ssim) and math.isfinite(m.delta_e2000_mean)
    j = m.to_json()
    assert j["psnr"] is None and j["identical"] is False and j["nonfinite_pixel"] == [9, 5]
    assert j["nonfinite_pixels"] == 2 and j["max_abs"] is None
    back = M.metrics_from_json(j)
    assert back.nonfinite_pixels == 2 and back.nonfinite_pixel == (9, 5)
    # the |Δ| map shows it at full scale, while the gain still comes from the finite pixels
    c = a.copy()
    c[0, 0, 0] += 0.003
    c[5, 9, 2] = bad
    _, diff8, _, k = M.error_maps(a, c, fmap)
    assert k == 100.0 and tuple(diff8[5, 9]) == (255, 255, 255) and abs(int(diff8[0, 0, 0]) - 76) <= 1
    assert diff8[1, 1].max() == 0


def test_non_finite_in_the_reference_counts_too():
    a = _img()
    r = a.copy()
    r[3, 4] = math.nan
    assert M.nonfinite(r, a) == (1, (4, 3)) and M.fail_fraction(r, a) == pytest.approx(1 / (24 * 32))


def test_scale_fit_recovers_a_brightness_factor():
    a = _img()
    m, _ = M.compute_metrics(a, 0.5 * a)  # the test image is half as bright: s = 2 fits it exactly
    assert m.scale_fit == pytest.approx(2.0, rel=1e-6)
    assert m.psnr < 12 and m.psnr_scaled > 100
    assert M.scale_fit(a, np.zeros_like(a)) is None
