"""Image-comparison metrics between a reference image and a test image (both ``(H, W, 3)`` linear RGB).

The field's libraries do the work (scikit-image SSIM, NVIDIA FLIP from ``flip-evaluator``, colour-science
ΔE2000); this module only decides *which image each metric sees* and packages the numbers.

====================  =====================================================  ================================
metric                formula / library                                      image it sees
====================  =====================================================  ================================
``rmse``              sqrt(mean over pixels and channels of (t − r)²)        linear, unclipped
``psnr``              10·log10(1 / MSE) dB, peak 1 (+inf when identical)     linear, unclipped
``max_abs``           max |t − r| over pixels and channels, with its pixel   linear, unclipped
``max_abs_pixel``     ``[x, y]`` of it (x = column, y = row, 0 = top)        linear, unclipped
``fail_fraction``     fraction of pixels whose max-channel |t − r| exceeds   linear, unclipped
                      ``pixel_threshold`` (idiff ``-fail`` semantics); a
                      non-finite pixel always counts as failing
``nonfinite_pixels``  pixels with a NaN or ±inf channel in either image,     linear, unclipped
``nonfinite_pixel``   ``[x, y]`` of the first (row-major), else None
``scale_fit``         s = Σ r·t / Σ t² (the least-squares scale that best    linear, unclipped, finite
                      fits s·t to r), None if t ≡ 0 or non-finite
``psnr_scaled``       PSNR of s·t against r (the physical mode's "how far    linear, unclipped
                      apart once the overall brightness is matched")
``ssim``              ``skimage.metrics.structural_similarity``, 7×7         linear, clipped to [0, 1]
                      uniform window (smaller on tiny images),
                      ``data_range=1``, ``channel_axis=2``
``flip_mean``         LDR-FLIP mean, ``flip_evaluator.evaluate(.., "LDR")``  sRGB-encoded (IEC 61966-2-1),
                                                                             clipped to [0, 1]
``hdr_flip_mean``     HDR-FLIP mean, ``flip_evaluator.evaluate(.., "HDR")``  linear, unclipped; only when a
                      (ACES tone mapper, automatic exposure range)           value exceeds 1, else None
``delta_e2000_mean``  CIE ΔE2000 (``colour.delta_E(method="CIE 2000")``):    linear sRGB clipped to [0, 1] →
``delta_e2000_p99``   mean and 99th percentile over pixels                   XYZ (D65) → CIE Lab (D65)
====================  =====================================================  ================================

Non-finite pixels (NaN, ±inf) are failures, never skipped: they count in ``nonfinite_pixels`` and as failing
in ``fail_fraction``; ``max_abs`` is then +inf at the first of them; ``rmse``, ``psnr`` and ``psnr_scaled``
are not computable (NaN, JSON null) and the thresholds treat a gated metric that is null as failing. The
display-referred metrics (SSIM, FLIP, ΔE2000) see the display image, where +inf shows as 1 and NaN and −inf
as 0 (what the PNG shows); HDR-FLIP is None. In the |Δ| map a non-finite pixel is full scale (white).

Why SSIM on the clipped *linear* image: SSIM here measures the structure of what the engines computed (the
data); the display-referred view is FLIP's job. Clipping to [0, 1] makes ``data_range = 1`` true.
ΔE2000 is a display colour difference, so it sees the clipped image (white is Y = 1).

Error maps (:func:`error_maps`): the LDR-FLIP map coloured with matplotlib's ``magma`` (0 = black, 1 = pale
yellow), and the absolute difference ``clip(|t − r| · k, 0, 1)`` per channel written as plain 8-bit values (no
sRGB curve), with ``k = 10^floor(log10(1 / max_abs))`` clamped to [1, 10⁶] (so the largest error shows at
10–100 % of full scale); ``k`` is returned and recorded. JSON has no infinity: :func:`metrics_to_json` writes
``psnr = None`` and ``identical = True`` for identical images.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

#: Bump when a metric's definition changes: cached metrics with another version are recomputed.
#: 2: non-finite pixels fail (``fail_fraction``, ``nonfinite_pixels``), ``scale_fit`` and ``psnr_scaled``.
METRICS_VERSION = 2

#: Default per-pixel threshold of ``fail_fraction`` (linear units; about 2.5 sRGB code values at mid grey).
DEFAULT_PIXEL_THRESHOLD = 0.01


@dataclass(frozen=True)
class Metrics:
    """All metrics of one (reference, test) pair. ``psnr`` is ``math.inf`` for identical images."""

    rmse: float
    psnr: float
    ssim: float
    flip_mean: float
    hdr_flip_mean: float | None
    delta_e2000_mean: float
    delta_e2000_p99: float
    max_abs: float
    max_abs_pixel: tuple[int, int]
    fail_fraction: float
    pixel_threshold: float
    nonfinite_pixels: int = 0
    nonfinite_pixel: tuple[int, int] | None = None
    scale_fit: float | None = None
    psnr_scaled: float | None = None

    def to_json(self) -> dict[str, Any]:
        return metrics_to_json(self)


def _check_pair(ref: np.ndarray, test: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(ref, dtype=np.float64)
    t = np.asarray(test, dtype=np.float64)
    if r.shape != t.shape or r.ndim != 3 or r.shape[2] != 3:
        raise ValueError(f"images must both be (H, W, 3); got {r.shape} and {t.shape}")
    return r, t


def nonfinite_mask(*images: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: pixels where any channel of any of the images is NaN or ±inf."""
    bad = np.zeros(np.asarray(images[0]).shape[:2], dtype=bool)
    for img in images:
        bad |= ~np.isfinite(np.asarray(img)).all(axis=2)
    return bad


def nonfinite(*images: np.ndarray) -> tuple[int, tuple[int, int] | None]:
    """``(count, (x, y) of the first in row-major order or None)`` of the non-finite pixels of the images."""
    bad = nonfinite_mask(*images)
    count = int(np.count_nonzero(bad))
    if count == 0:
        return 0, None
    y, x = np.unravel_index(int(np.argmax(bad)), bad.shape)
    return count, (int(x), int(y))


def _display(img: np.ndarray) -> np.ndarray:
    """The display image of the clipped metrics: +inf → 1, NaN and −inf → 0, then clipped to [0, 1]."""
    return np.clip(np.nan_to_num(img, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


def rmse(ref: np.ndarray, test: np.ndarray) -> float:
    """Root-mean-square error over every pixel and channel (linear, unclipped)."""
    r, t = _check_pair(ref, test)
    return float(np.sqrt(np.mean((t - r) ** 2)))


def psnr(ref: np.ndarray, test: np.ndarray, peak: float = 1.0) -> float:
    """Peak signal-to-noise ratio ``10·log10(peak² / MSE)`` in dB; ``+inf`` when the images are identical,
    NaN (not computable) when a pixel is non-finite."""
    r, t = _check_pair(ref, test)
    mse = float(np.mean((t - r) ** 2))
    if not math.isfinite(mse):
        return math.nan
    return math.inf if mse == 0.0 else 10.0 * math.log10(peak * peak / mse)


def max_abs(ref: np.ndarray, test: np.ndarray) -> tuple[float, tuple[int, int]]:
    """The largest per-channel absolute difference and its pixel ``(x, y)`` (first in row-major order);
    ``+inf`` at the first non-finite pixel when there is one."""
    r, t = _check_pair(ref, test)
    count, first = nonfinite(r, t)
    if first is not None:
        return math.inf, first
    per_pixel = np.max(np.abs(t - r), axis=2)
    y, x = np.unravel_index(int(np.argmax(per_pixel)), per_pixel.shape)
    return float(per_pixel[y, x]), (int(x), int(y))


def fail_fraction(ref: np.ndarray, test: np.ndarray,
                  pixel_threshold: float = DEFAULT_PIXEL_THRESHOLD) -> float:
    """Fraction of pixels with any channel's ``|t − r| > pixel_threshold`` (idiff's failing count / N); a pixel
    passes only when every channel is finite and within the threshold, so NaN and ±inf count as failing."""
    r, t = _check_pair(ref, test)
    return float(np.mean(~np.all(np.abs(t - r) <= pixel_threshold, axis=2)))


def scale_fit(ref: np.ndarray, test: np.ndarray) -> float | None:
    """The least-squares scale ``s = Σ r·t / Σ t²`` minimising ``Σ (s·t − r)²``; None when ``t ≡ 0`` or a pixel
    is non-finite."""
    r, t = _check_pair(ref, test)
    tt = float(np.sum(t * t))
    if not (math.isfinite(tt) and tt > 0.0) or nonfinite(r, t)[0]:
        return None
    return float(np.sum(r * t)) / tt


def ssim(ref: np.ndarray, test: np.ndarray) -> float:
    """scikit-image SSIM on the linear images clipped to [0, 1] (``data_range=1``, ``channel_axis=2``)."""
    from skimage.metrics import structural_similarity

    r, t = _check_pair(ref, test)
    side = min(r.shape[0], r.shape[1])
    win = min(7, side if side % 2 == 1 else side - 1)
    if win < 3:  # SSIM is undefined below 3 pixels: report the identical/non-identical limit
        return 1.0 if np.array_equal(r, t) else float("nan")
    return float(structural_similarity(_display(r), _display(t), data_range=1.0, channel_axis=2,
                                      win_size=win))


def _srgb(linear: np.ndarray) -> np.ndarray:
    from harness.images import srgb_encode

    return np.ascontiguousarray(srgb_encode(_display(linear)), dtype=np.float32)


def flip_ldr(ref: np.ndarray, test: np.ndarray) -> tuple[float, np.ndarray]:
    """LDR-FLIP on the sRGB-encoded images: ``(mean, map)``; the map is ``(H, W)`` in [0, 1]."""
    import flip_evaluator

    r, t = _check_pair(ref, test)
    fmap, mean, _ = flip_evaluator.evaluate(_srgb(r), _srgb(t), "LDR", inputsRGB=True, applyMagma=False)
    return float(mean), np.asarray(fmap, dtype=np.float32).reshape(r.shape[:2])


def flip_hdr(ref: np.ndarray, test: np.ndarray) -> float | None:
    """HDR-FLIP mean on the linear images, or None when no value exceeds 1 (then LDR-FLIP says it all) or a
    pixel is non-finite (HDR-FLIP's exposure range has no meaning then)."""
    import flip_evaluator

    r, t = _check_pair(ref, test)
    if nonfinite(r, t)[0]:
        return None
    if max(float(r.max()), float(t.max())) <= 1.0:
        return None
    r32 = np.ascontiguousarray(np.maximum(r, 0.0), dtype=np.float32)
    t32 = np.ascontiguousarray(np.maximum(t, 0.0), dtype=np.float32)
    _, mean, _ = flip_evaluator.evaluate(r32, t32, "HDR", applyMagma=False)
    return float(mean)


def delta_e2000(ref: np.ndarray, test: np.ndarray) -> np.ndarray:
    """Per-pixel CIE ΔE2000: linear sRGB (clipped to [0, 1]) → XYZ → Lab, both under D65."""
    import colour

    r, t = _check_pair(ref, test)
    cs = colour.RGB_COLOURSPACES["sRGB"]

    def lab(img: np.ndarray) -> np.ndarray:
        xyz = colour.RGB_to_XYZ(_display(img), cs, apply_cctf_decoding=False)
        return colour.XYZ_to_Lab(xyz, cs.whitepoint)

    return np.asarray(colour.delta_E(lab(r), lab(t), method="CIE 2000"), dtype=np.float64)


def compute_metrics(ref: np.ndarray, test: np.ndarray,
                    pixel_threshold: float = DEFAULT_PIXEL_THRESHOLD) -> tuple[Metrics, np.ndarray]:
    """Every metric of the module table, plus the LDR-FLIP map (``(H, W)``, for :func:`error_maps`)."""
    r, t = _check_pair(ref, test)
    m_abs, m_pix = max_abs(r, t)
    de = delta_e2000(r, t)
    flip_mean, flip_map = flip_ldr(r, t)
    n_bad, first_bad = nonfinite(r, t)
    s = scale_fit(r, t)
    metrics = Metrics(rmse=rmse(r, t), psnr=psnr(r, t), ssim=ssim(r, t), flip_mean=flip_mean,
                      hdr_flip_mean=flip_hdr(r, t), delta_e2000_mean=float(np.mean(de)),
                      delta_e2000_p99=float(np.percentile(de, 99)), max_abs=m_abs, max_abs_pixel=m_pix,
                      fail_fraction=fail_fraction(r, t, pixel_threshold), pixel_threshold=pixel_threshold,
                      nonfinite_pixels=n_bad, nonfinite_pixel=first_bad, scale_fit=s,
                      psnr_scaled=None if s is None else psnr(r, s * t))
    return metrics, flip_map


def diff_scale(max_abs_error: float) -> float:
    """The |Δ| map's gain ``k = 10^floor(log10(1 / max_abs))`` clamped to [1, 10⁶] (1 if identical)."""
    if max_abs_error <= 0.0 or not math.isfinite(max_abs_error):
        return 1.0
    return float(min(1e6, max(1.0, 10.0 ** math.floor(math.log10(1.0 / max_abs_error)))))


def magma(values: np.ndarray) -> np.ndarray:
    """Colour a ``(H, W)`` map in [0, 1] with matplotlib's magma: ``(H, W, 3)`` uint8."""
    from matplotlib import colormaps

    rgba = colormaps["magma"](np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0))
    return np.round(rgba[..., :3] * 255.0).astype(np.uint8)


def error_maps(ref: np.ndarray, test: np.ndarray, flip_map: np.ndarray,
               k: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``(flip_rgb8, diff_rgb8, abs_diff_linear, k)``: the magma FLIP map, ``clip(|Δ|·k, 0, 1)`` as 8-bit,
    the unscaled ``|Δ|`` (float32, for an EXR) and the gain ``k`` used. ``k`` comes from the largest finite
    ``|Δ|``; a non-finite pixel (either image) is full scale (255) in every channel of the 8-bit map."""
    r, t = _check_pair(ref, test)
    delta = np.abs(t - r).astype(np.float32)
    bad = nonfinite_mask(r, t)
    finite = delta[~bad]
    if k is None:
        k = diff_scale(float(finite.max()) if finite.size else 0.0)
    scaled = np.clip(np.nan_to_num(delta * k, nan=1.0, posinf=1.0), 0.0, 1.0)
    scaled[bad] = 1.0
    diff8 = np.round(scaled * 255.0).astype(np.uint8)
    return magma(flip_map), diff8, delta, k


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def metrics_to_json(m: Metrics) -> dict[str, Any]:
    """JSON-safe dict: non-finite numbers become None; ``identical`` marks an infinite PSNR."""
    d = asdict(m)
    d["max_abs_pixel"] = list(m.max_abs_pixel)
    d["nonfinite_pixel"] = None if m.nonfinite_pixel is None else list(m.nonfinite_pixel)
    d["identical"] = m.psnr == math.inf
    for key in ("rmse", "psnr", "ssim", "flip_mean", "hdr_flip_mean", "delta_e2000_mean", "delta_e2000_p99",
                "max_abs", "fail_fraction", "scale_fit", "psnr_scaled"):
        d[key] = _finite_or_none(d[key])
    return d


def metrics_from_json(d: dict[str, Any]) -> Metrics:
    """Inverse of :func:`metrics_to_json` (None PSNR with ``identical`` → +inf)."""
    psnr_v = d.get("psnr")
    if psnr_v is None:
        psnr_v = math.inf if d.get("identical") else math.nan
    nan = math.nan
    return Metrics(rmse=d.get("rmse") if d.get("rmse") is not None else nan, psnr=psnr_v,
                   ssim=d["ssim"] if d.get("ssim") is not None else nan,
                   flip_mean=d["flip_mean"] if d.get("flip_mean") is not None else nan,
                   hdr_flip_mean=d.get("hdr_flip_mean"),
                   delta_e2000_mean=d["delta_e2000_mean"] if d.get("delta_e2000_mean") is not None else nan,
                   delta_e2000_p99=d["delta_e2000_p99"] if d.get("delta_e2000_p99") is not None else nan,
                   max_abs=d["max_abs"] if d.get("max_abs") is not None else nan,
                   max_abs_pixel=tuple(d.get("max_abs_pixel", (0, 0))),  # type: ignore[arg-type]
                   fail_fraction=d["fail_fraction"] if d.get("fail_fraction") is not None else nan,
                   pixel_threshold=d.get("pixel_threshold", DEFAULT_PIXEL_THRESHOLD),
                   nonfinite_pixels=int(d.get("nonfinite_pixels") or 0),
                   nonfinite_pixel=tuple(d["nonfinite_pixel"]) if d.get("nonfinite_pixel") else None,  # type: ignore[arg-type]
                   scale_fit=d.get("scale_fit"), psnr_scaled=d.get("psnr_scaled"))
