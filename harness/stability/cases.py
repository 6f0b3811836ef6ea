"""The stability cases: a scene, its analytic expectation, what is measured and the tolerance.

Families and pass criteria (images rendered with ``samples = 1``; "classified" pixels are those away from every
boundary, see :mod:`harness.stability.analytic`):

==================  ==============================================================================================
family              passes when (on classified pixels)
==================  ==============================================================================================
``scale``           s ∈ {1e-6 … 1e6}: no NaN; **leak** = 0 (shadow pixels brighter than 10 % of the unshadowed
                    Lambert value); **acne** = 0 (lit pixels — plane, or sphere where N·L ≥ 0.1 — darker than
                    90 % of the Lambert value); ``max_rel_err`` = max |I − I_analytic| / max I_analytic ≤ 2 %.
                    ``change`` = max |I_s − I_1| / max I_1 against the engine's own scale-1 image is reported.
``translation``     the same scene moved T ∈ {1e2 … 1e6} from the origin; same criteria.
``coverage-tiny``   sphere r = ρ at D = 1, ρ = r/D ∈ {1e-2 … 1e-8}; ``coverage_error`` =
                    |N_measured − N_analytic| / (π R²) ≤ 1 % (R = 10.28 px disc; N_analytic = 332 pixel centres).
``coverage-far``    sphere r = 1 at D = 1/ρ ∈ {1e2 … 1e8}; same criterion.
``silhouette``      rays within r(1 ± 1e-3), r(1 ± 1e-6) of the silhouette: misclassified = 0 (pixels with
                    |p⊥ − r| < 1e-3 · span excluded).
``refraction-exit`` glass sphere at scale s ∈ {1e-6, 1e-3, 1, 1e3, 1e6}: rays entering and leaving from
                    inside; misclassified backdrop/background pixels = 0.
``tir``             incidence θc ± 1e-6 rad: TIR vs refraction misclassified = 0 for |θ − θc| ≥ 1e-7 rad.
``plane-view``      camera looking exactly along a plane (middle row d·n = 0): misclassified = 0, no NaN; eye in
                    the plane: no NaN, every pixel the plane colour or the background, each row uniform.
``coplanar``        squares δ ∈ {1e-3, 1e-6, 1e-9} apart: back-square pixels in the overlap = 0; δ = 0: holes
                    (pixels in the overlap that are neither square) = 0, the mix is reported.
``crack``           closed octahedron (triangles), cube (quads), octahedron moved 1e3: crack pixels = 0.
``cylinder-axis``   open cylinder seen along its axis from outside (its inside wall an annulus, the far open end
                    background), r = s ∈ {1e-6, 1e-3, 1, 1e3, 1e6} and moved 1e6: misclassified = 0.
``cylinder-grazing``  rays within r(1 ± 1e-3), r(1 ± 1e-6) of an open cylinder's silhouette: misclassified = 0.
``degenerate``      zero-area polygons, r = 0, NaN/inf: ``SceneError`` naming the field (no render).
==================  ==============================================================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np

from harness.scene import Scene
from harness.stability import analytic as A
from harness.stability import generators as G

OTHER = -3  #: a measured pixel that is none of the expected colours
NAN = -4  #: a measured pixel with a NaN or inf channel

SCALES = tuple(10.0**k for k in range(-6, 7))
TRANSLATIONS = tuple(10.0**k for k in range(2, 7))
COVERAGE_RATIOS = tuple(10.0**-k for k in range(2, 9))
SILHOUETTE_SPANS = (1e-3, 1e-6)
REFRACTION_SCALES = (1e-6, 1e-3, 1.0, 1e3, 1e6)
SMOOTH_SCALES = (1e-6, 1e-3, 1.0, 1e3, 1e6)
#: Mirror-ray segment lengths of the ray-attenuation family (w(d) from 1 − 1e-7 to ~1e-11).
RAY_ATTENUATION_SEGMENTS = (1e-6, 1e-3, 1.0, 1e3, 1e6)
#: The stability feature of the ray-attenuation family; engines whose spec declares it a deviation
#: (``StabilitySpec.declared_deviations``: their converter leaves it out) have the family's cases measured but
#: reported ``skipped`` with the declared deviation and the figure, not as a numerical failure.
RAY_ATTENUATION_FEATURE = "ray-attenuation"


def declared_deviations(feature: str) -> dict[str, str]:
    """engine → the declared-deviation text of ``feature`` (every engine whose spec declares it)."""
    from harness import engines

    return {n: sp.stability.declared_deviations[feature] for n, sp in engines.specs().items()
            if feature in sp.stability.declared_deviations}


COPLANAR_DELTAS = (1e-3, 1e-6, 1e-9, 0.0)
#: Radii of the cylinder-axis family, and the translation of its moved case (at r = 1).
CYLINDER_SCALES = (1e-6, 1e-3, 1.0, 1e3, 1e6)
CYLINDER_TRANSLATION = 1e6

QUICK_SCALES = (1e-6, 1e-4, 1.0, 1e4, 1e6)
QUICK_TRANSLATIONS = (1e4, 1e6)
QUICK_RATIOS = (1e-4, 1e-8)

#: Shading tolerances of the shadow scenes.
LEAK_FRACTION_OF_LIT = 0.10
ACNE_FRACTION_OF_LIT = 0.90
ACNE_MIN_N_DOT_L = 0.10
MAX_REL_ERR = 0.02
COVERAGE_TOL = 0.01
#: A measured pixel is a palette colour when max |I − C| ≤ PALETTE_TOL · max C.
PALETTE_TOL = 0.10
TIR_BAND_RAD = 1e-7
SILHOUETTE_BAND_OF_SPAN = 1e-3


@dataclass(frozen=True)
class Measurement:
    """What one render of one case measured: ``passed``, the headline ``error`` (the metric named by the case's
    ``error_metric``), every metric, and a one-line ``summary``."""

    passed: bool
    error: float
    metrics: dict[str, Any]
    summary: str


@dataclass(frozen=True)
class Case:
    """One stability case. ``param`` is the swept value (scale, distance, r/D, δ …) named ``param_name``.

    ``baseline``: the case whose image (same engine and variant) the ``change`` metric compares against."""

    id: str
    family: str
    param: float
    param_name: str
    description: str
    tolerance: dict[str, float]
    error_metric: str
    build: Callable[[], Scene]
    expect: Callable[[Scene], A.Expectation]
    measure: Callable[[np.ndarray, A.Expectation, np.ndarray | None], Measurement]
    quick: bool = False
    baseline: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "family": self.family,
            "param": self.param,
            "param_name": self.param_name,
            "description": self.description,
            "tolerance": dict(self.tolerance),
            "error_metric": self.error_metric,
            "quick": self.quick,
            "baseline": self.baseline,
            **({"extra": self.extra} if self.extra else {}),
        }


# ---------------------------------------------------------------------------------------------------------
# Measured-pixel classification


def nan_mask(image: np.ndarray) -> np.ndarray:
    return ~np.all(np.isfinite(image), axis=-1)


def classify(image: np.ndarray, palette: dict[int, tuple[float, float, float]]) -> np.ndarray:
    """Each pixel → the palette class within PALETTE_TOL (nearest first), OTHER, or NAN."""
    img = np.asarray(image, dtype=np.float64)
    best = np.full(img.shape[:2], np.inf)
    out = np.full(img.shape[:2], OTHER, dtype=np.int64)
    for k, col in palette.items():
        c = np.asarray(col, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            dist = np.max(np.abs(img - c), axis=-1) / max(float(c.max()), 1e-6)
        take = (dist <= PALETTE_TOL) & (dist < best)
        out[take] = k
        best = np.where(take, dist, best)
    out[nan_mask(img)] = NAN
    return out


def _fmt(x: float) -> str:
    return f"{x:.3g}"


# ---------------------------------------------------------------------------------------------------------
# Measurements


def measure_shadow(image: np.ndarray, e: A.Expectation, baseline: np.ndarray | None) -> Measurement:
    """Leak, acne, NaN and the analytic error of a shadow-scene render (see the module table)."""
    img = np.asarray(image, dtype=np.float64)
    assert e.expected is not None
    cls = e.classes
    nan = nan_mask(img)
    s_m = np.where(nan, np.nan, img.sum(axis=-1))
    s_e = e.expected.sum(axis=-1)
    s_u = e.extra["unshadowed"].sum(axis=-1)
    shadow, lit = cls == 3, cls == 2
    sphere_lit = (cls == 1) & (e.extra["n_dot_l"] >= ACNE_MIN_N_DOT_L)
    with np.errstate(invalid="ignore"):
        leak = shadow & ~(s_m <= LEAK_FRACTION_OF_LIT * s_u)
        acne = (lit | sphere_lit) & ~(s_m >= ACNE_FRACTION_OF_LIT * s_e)
    peak = float(e.expected.max())
    ok = cls >= 0
    diff = np.abs(img - e.expected).max(axis=-1)
    max_rel = float(np.nanmax(np.where(ok & ~nan, diff, 0.0)) / peak) if peak > 0 else 0.0
    if (ok & nan).any():
        max_rel = float("inf")
    sphere = cls == 1
    with np.errstate(invalid="ignore"):
        sphere_wrong = sphere & ~(diff <= 0.1 * peak)
    with np.errstate(invalid="ignore"):
        dark = lit & ~(s_m >= 0.1 * s_e)
    t = e.extra["t"]
    fine = lit & ~dark
    metrics: dict[str, Any] = {
        "dark_lit_pixels": int(dark.sum()),
        "lit_plane_pixels": int(lit.sum()),
        "dark_t_range": [float(t[dark].min()), float(t[dark].max())] if dark.any() else None,
        "drawn_t_range": [float(t[fine].min()), float(t[fine].max())] if fine.any() else None,
        "sphere_pixels": int(sphere.sum()),
        "sphere_lost_fraction": float(sphere_wrong.sum() / max(sphere.sum(), 1)),
        "nan_pixels": int(nan.sum()),
        "leak_pixels": int(leak.sum()),
        "shadow_pixels": int(shadow.sum()),
        "leak_fraction": float(leak.sum() / max(shadow.sum(), 1)),
        "acne_pixels": int(acne.sum()),
        "lit_pixels": int((lit | sphere_lit).sum()),
        "acne_fraction": float(acne.sum() / max((lit | sphere_lit).sum(), 1)),
        "max_rel_err": max_rel,
        "classified_pixels": int(ok.sum()),
    }
    if baseline is not None and baseline.shape == img.shape:
        with np.errstate(invalid="ignore"):
            ch = np.abs(img - baseline).max(axis=-1)
        metrics["change"] = float(np.nanmax(np.where(ok, ch, 0.0)) / peak) if peak > 0 else 0.0
    passed = (
        metrics["nan_pixels"] == 0
        and metrics["leak_pixels"] == 0
        and metrics["acne_pixels"] == 0
        and max_rel <= MAX_REL_ERR
    )
    summary = (
        f"leak {metrics['leak_pixels']}/{metrics['shadow_pixels']} ({100 * metrics['leak_fraction']:.0f} %), "
        f"acne {metrics['acne_pixels']}/{metrics['lit_pixels']}, NaN {metrics['nan_pixels']}, "
        f"max rel err {_fmt(max_rel)}"
    )
    return Measurement(passed, max_rel, metrics, summary)


def measure_coverage(image: np.ndarray, e: A.Expectation, baseline: np.ndarray | None) -> Measurement:
    """Covered pixels (the sphere's flat colour) against the analytic pixel-centre count, relative to π R²."""
    m = classify(image, e.palette)
    count = int((m == 1).sum())
    analytic, area = e.extra["analytic_count"], e.extra["disc_area_px"]
    err = abs(count - analytic) / area
    metrics = {
        "covered_pixels": count,
        "analytic_pixels": analytic,
        "disc_area_px": area,
        "coverage_ratio": count / analytic if analytic else float("inf"),
        "coverage_error": err,
        "other_pixels": int((m == OTHER).sum()),
        "nan_pixels": int((m == NAN).sum()),
        "mismatched_pixels": int(((m == 1) != (e.classes == 1)).sum()),
    }
    passed = err <= COVERAGE_TOL and metrics["nan_pixels"] == 0
    summary = f"{count} px covered, analytic {analytic} (disc {area:.1f} px): error {100 * err:.2f} %"
    return Measurement(passed, err, metrics, summary)


def measure_classes(image: np.ndarray, e: A.Expectation, baseline: np.ndarray | None) -> Measurement:
    """Misclassified classified pixels (and NaN anywhere) for flat-colour scenes."""
    m = classify(image, e.palette)
    ok = e.classes >= 0
    wrong = ok & (m != e.classes)
    either = e.classes == A.EITHER
    holes = either & ~np.isin(m, list(e.palette))
    metrics: dict[str, Any] = {
        "misclassified_pixels": int(wrong.sum()),
        "classified_pixels": int(ok.sum()),
        "nan_pixels": int((m == NAN).sum()),
        "other_pixels": int((m == OTHER).sum()),
    }
    for k, label in e.labels.items():
        metrics[f"measured_{label}"] = int((m == k).sum())
    if either.any():
        metrics["either_pixels"] = int(either.sum())
        metrics["hole_pixels"] = int(holes.sum())
    n_bad = int(wrong.sum() + holes.sum())
    passed = n_bad == 0 and metrics["nan_pixels"] == 0
    summary = f"{int(wrong.sum())} of {int(ok.sum())} classified pixels wrong, NaN {metrics['nan_pixels']}"
    if either.any():
        summary += f", holes {int(holes.sum())} of {int(either.sum())}"
    return Measurement(passed, float(n_bad), metrics, summary)


def measure_tir(image: np.ndarray, e: A.Expectation, baseline: np.ndarray | None) -> Measurement:
    """TIR vs refraction per pixel; ``boundary_offset_rad``: where the measured image switches, minus θc."""
    base = measure_classes(image, e, baseline)
    m = classify(image, e.palette)
    dt = e.extra["theta_minus_critical"]
    row = m[m.shape[0] // 2]
    drow = dt[dt.shape[0] // 2]
    tir_cols = np.nonzero(row == 1)[0]
    ref_cols = np.nonzero(row == 0)[0]
    offset = float("nan")
    if len(tir_cols) and len(ref_cols):
        offset = float((drow[tir_cols].min() + drow[ref_cols].max()) / 2.0)
    metrics = {**base.metrics, "boundary_offset_rad": offset}
    summary = base.summary + (f"; measured critical angle θc {offset:+.2g} rad" if np.isfinite(offset) else "")
    return Measurement(base.passed, base.error, metrics, summary)


def measure_ray_attenuation(image: np.ndarray, e: A.Expectation, baseline: np.ndarray | None) -> Measurement:
    """Relative error of every pixel against ``kr·w(d)·O_back`` (never 0 at a finite segment, so relative is
    meaningful down to w ~ 1e-11); passes at :data:`MAX_REL_ERR`, with no NaN. ``deviation_explains``: the image
    is instead the setting-off image ``kr·O_back`` within the same tolerance (what an engine that declares the
    deviation renders; anything else is a numerical failure even there). A pixel off by more than the tolerance
    that shows the background counts in ``primary_lost_pixels`` (its primary ray found no mirror), one that shows
    the mirror ray's miss value in ``reflected_lost_pixels``; ``primary_t_range`` is the primary rays' distance
    to the mirror (the evidence :mod:`~harness.stability.mechanisms` weighs against a minimum hit distance)."""
    img = np.asarray(image, dtype=np.float64)
    assert e.expected is not None
    nan = nan_mask(img)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(img / e.expected - 1.0).max(axis=-1)
    max_rel = float("inf") if nan.any() else float(rel.max())
    off_tol = ~(rel <= MAX_REL_ERR)  # NaN pixels included
    kind = classify(img, e.palette) if e.palette else np.full(rel.shape, OTHER)
    off = e.expected / e.extra["w"][..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        rel_off = float(np.abs(img / off - 1.0).max()) if not nan.any() else float("inf")
    seg, w = e.extra["segment"], e.extra["w"]
    t0 = e.extra.get("primary_t")
    lost_primary = int((off_tol & (kind == 0)).sum())
    lost_reflected = int((off_tol & (kind == 2)).sum())
    metrics = {"max_rel_err": max_rel, "nan_pixels": int(nan.sum()), "segment_range": [float(seg.min()),
               float(seg.max())], "w_range": [float(w.min()), float(w.max())], "max_rel_err_if_off": rel_off,
               "deviation_explains": bool(rel_off <= MAX_REL_ERR), "pixels": int(rel.size),
               "primary_lost_pixels": lost_primary, "reflected_lost_pixels": lost_reflected,
               "primary_t_range": None if t0 is None else [float(t0.min()), float(t0.max())]}
    passed = max_rel <= MAX_REL_ERR and not nan.any()
    summary = (f"segments {seg.min():.3g}…{seg.max():.3g}, w {w.min():.3g}…{w.max():.3g}: max rel err "
               f"{_fmt(max_rel)}, NaN {int(nan.sum())}"
               + (f", {lost_primary} px background (primary ray lost)" if lost_primary else "")
               + (f", {lost_reflected} px the mirror ray's miss value (reflected ray lost)"
                  if lost_reflected else ""))
    return Measurement(passed, max_rel, metrics, summary)


#: Smooth patch: |pixel − kd·N_s·L| allowed. The interpolated normal's float32 rounding is ~1e-6; POV-Ray's
#: half-float EXR rounds a value of ~1 by up to 2⁻¹¹ ≈ 4.9e-4: 1e-3 keeps that and fails a raw (unnormalised)
#: interpolation, a flat quad or a swapped diagonal (each ≥ 1e-2 somewhere on this patch).
SMOOTH_ABS_ERR = 1e-3


def measure_smooth(image: np.ndarray, e: A.Expectation, baseline: np.ndarray | None) -> Measurement:
    """Max |pixel − kd·N_s·L| over the patch (every pixel), no NaN; the count of background pixels (a primary
    ray lost) is reported."""
    img = np.asarray(image, dtype=np.float64)
    assert e.expected is not None
    nan = nan_mask(img)
    judged = e.classes != A.EXCLUDED
    err = np.where(judged, np.abs(img - e.expected).max(axis=-1), 0.0)
    worst = float("inf") if nan.any() else float(err.max())
    lost = int(((classify(img, e.palette) == 0) & (e.classes == 1)).sum())
    metrics = {"max_abs_err": worst, "nan_pixels": int(nan.sum()), "background_pixels": lost,
               "pixels": int(err.size), "tolerance": SMOOTH_ABS_ERR}
    passed = worst <= SMOOTH_ABS_ERR
    summary = (f"max |Δ| {_fmt(worst)} against kd·N_s·L, NaN {int(nan.sum())}"
               + (f", {lost} px background (primary ray lost)" if lost else ""))
    return Measurement(passed, worst, metrics, summary)


def measure_plane_view(image: np.ndarray, e: A.Expectation, baseline: np.ndarray | None) -> Measurement:
    """Along a plane: classes per row; with the eye in the plane, every pixel a palette colour and rows uniform."""
    if not e.extra.get("in_plane"):
        return measure_classes(image, e, baseline)
    m = classify(image, e.palette)
    garbage = ~np.isin(m, list(e.palette))
    mixed_rows = int(sum(len(set(row.tolist())) > 1 for row in m))
    metrics = {
        "nan_pixels": int((m == NAN).sum()),
        "garbage_pixels": int(garbage.sum()),
        "mixed_rows": mixed_rows,
        "measured_plane": int((m == 1).sum()),
        "measured_background": int((m == 0).sum()),
    }
    bad = int(garbage.sum()) + mixed_rows
    summary = (
        f"eye in the plane: {metrics['measured_plane']} plane / {metrics['measured_background']} background "
        f"pixels, {metrics['garbage_pixels']} garbage, {mixed_rows} mixed rows, NaN {metrics['nan_pixels']}"
    )
    return Measurement(bad == 0, float(bad), metrics, summary)


# ---------------------------------------------------------------------------------------------------------
# The list


def _shadow_case(family: str, value: float, quick: bool) -> Case:
    if family == "scale":
        build = partial(G.shadow_scene, scale=value)
        cid, pname, what = f"scale-{value:.0e}", "scale", f"sphere over plane scaled by {value:g}"
    else:
        build = partial(G.shadow_scene, translation=value)
        cid, pname, what = (
            f"translation-{value:.0e}",
            "distance",
            f"sphere over plane moved {value:g} from origin",
        )
    return Case(
        id=cid,
        family=family,
        param=value,
        param_name=pname,
        description=what,
        tolerance={"nan_pixels": 0, "leak_pixels": 0, "acne_pixels": 0, "max_rel_err": MAX_REL_ERR},
        error_metric="max_rel_err",
        build=build,
        expect=A.shadow_expectation,
        measure=measure_shadow,
        quick=quick,
        baseline=None if (family == "scale" and value == 1.0) else "scale-1e+00",
        extra={"gap": G.SHADOW_GAP * (value if family == "scale" else 1.0)},
    )


def _coverage_case(kind: str, ratio: float, quick: bool) -> Case:
    r, D = (ratio, 1.0) if kind == "tiny" else (1.0, 1.0 / ratio)
    return Case(
        id=f"coverage-{kind}-{ratio:.0e}",
        family=f"coverage-{kind}",
        param=ratio,
        param_name="r/D",
        description=f"sphere r = {r:g} at D = {D:g}: covered pixels vs the analytic disc",
        tolerance={"coverage_error": COVERAGE_TOL, "nan_pixels": 0},
        error_metric="coverage_error",
        build=(lambda r=r, D=D: G.coverage_scene(r, D)[0]),
        expect=A.coverage_expectation,
        measure=measure_coverage,
        quick=quick,
        extra={"r": r, "D": D},
    )


def all_cases() -> list[Case]:
    """Every rendered case, in report order (quick ones flagged)."""
    cases: list[Case] = []
    for s in SCALES:
        cases.append(_shadow_case("scale", s, s in QUICK_SCALES))
    for t in TRANSLATIONS:
        cases.append(_shadow_case("translation", t, t in QUICK_TRANSLATIONS))
    for kind in ("tiny", "far"):
        for ratio in COVERAGE_RATIOS:
            cases.append(_coverage_case(kind, ratio, ratio in QUICK_RATIOS))
    for span in SILHOUETTE_SPANS:
        band = SILHOUETTE_BAND_OF_SPAN * span
        cases.append(
            Case(
                id=f"silhouette-{span:.0e}",
                family="silhouette",
                param=span,
                param_name="span",
                description=f"grazing rays at perpendicular distance r(1 ± {span:g})",
                tolerance={"misclassified_pixels": 0, "band_rel": band},
                error_metric="misclassified_pixels",
                build=(lambda s=span: G.silhouette_scene(s)),
                expect=(lambda sc, b=band: A.silhouette_expectation(sc, b)),
                measure=measure_classes,
                quick=span == 1e-6,
            )
        )
    for s in REFRACTION_SCALES:
        cases.append(
            Case(
                id=f"refraction-exit-{s:.0e}",
                family="refraction-exit",
                param=s,
                param_name="scale",
                description=f"rays leaving a glass sphere from inside, scale {s:g}",
                tolerance={"misclassified_pixels": 0},
                error_metric="misclassified_pixels",
                build=(lambda s=s: G.refraction_scene(s)),
                expect=A.refraction_expectation,
                measure=measure_classes,
                quick=s in (1e-6, 1.0, 1e6),
            )
        )
    for seg in RAY_ATTENUATION_SEGMENTS:
        cases.append(
            Case(
                id=f"ray-attenuation-{seg:.0e}",
                family="ray-attenuation",
                param=seg,
                param_name="segment",
                description=f"mirror ray attenuated by w(d) over segments {seg:g}/|d_z| (ray_attenuation)",
                tolerance={"max_rel_err": MAX_REL_ERR},
                error_metric="max_rel_err",
                build=(lambda s=seg: G.ray_attenuation_scene(s)),
                expect=A.ray_attenuation_expectation,
                measure=measure_ray_attenuation,
                quick=seg in (1e-6, 1.0, 1e6),
                extra={"declared_deviations": declared_deviations(RAY_ATTENUATION_FEATURE)},
            )
        )
    for s in SMOOTH_SCALES:
        cases.append(
            Case(
                id=f"smooth-patch-{s:.0e}",
                family="smooth-patch",
                param=s,
                param_name="scale",
                description=f"a smooth-shaded quad (vertex normals of unequal lengths) at scale {s:g}",
                tolerance={"max_abs_err": SMOOTH_ABS_ERR},
                error_metric="max_abs_err",
                build=(lambda s=s: G.smooth_patch_scene(s)),
                expect=A.smooth_patch_expectation,
                measure=measure_smooth,
                quick=s in (1e-6, 1.0, 1e6),
            )
        )
    for s in (1e-3, 1.0, 1e3):
        cases.append(
            Case(
                id=f"smooth-grazing-{s:.0e}",
                family="smooth-grazing",
                param=s,
                param_name="scale",
                description=f"a smooth quad seen grazing, its shading normal turning away from the viewer, "
                            f"scale {s:g}",
                tolerance={"max_abs_err": SMOOTH_ABS_ERR},
                error_metric="max_abs_err",
                build=(lambda s=s: G.smooth_patch_scene(s, grazing=True)),
                expect=A.smooth_patch_expectation,
                measure=measure_smooth,
                quick=s == 1.0,
            )
        )
    cases.append(
        Case(
            id="tir-critical",
            family="tir",
            param=TIR_BAND_RAD,
            param_name="band (rad)",
            description="total internal reflection within ±1e-6 rad of the critical angle",
            tolerance={"misclassified_pixels": 0, "band_rad": TIR_BAND_RAD},
            error_metric="misclassified_pixels",
            build=G.tir_scene,
            expect=(lambda sc: A.tir_expectation(sc, TIR_BAND_RAD)),
            measure=measure_tir,
            quick=True,
        )
    )
    for h in (1.0, 0.0):
        cases.append(
            Case(
                id="plane-along" if h else "plane-eye-in-plane",
                family="plane-view",
                param=h,
                param_name="eye height",
                description="camera looking exactly along a plane" + (" (eye in the plane)" if h == 0 else ""),
                tolerance={"misclassified_pixels": 0, "nan_pixels": 0},
                error_metric="misclassified_pixels",
                build=(lambda h=h: G.plane_view_scene(h)),
                expect=A.plane_view_expectation,
                measure=measure_plane_view,
                quick=True,
            )
        )
    for delta in COPLANAR_DELTAS:
        cases.append(
            Case(
                id="coplanar" if delta == 0 else f"near-coplanar-{delta:.0e}",
                family="coplanar",
                param=delta,
                param_name="δ",
                description="coplanar overlapping squares" if delta == 0 else f"overlapping squares {delta:g} apart",
                tolerance={"misclassified_pixels": 0, "hole_pixels": 0},
                error_metric="misclassified_pixels",
                build=(lambda d=delta: G.coplanar_scene(d)),
                expect=A.coplanar_expectation,
                measure=measure_classes,
                quick=delta in (0.0, 1e-6),
            )
        )
    for kind, move in (("octahedron", 0.0), ("cube", 0.0), ("octahedron", 1e3)):
        cases.append(
            Case(
                id=f"crack-{kind}" + (f"-moved-{move:.0e}" if move else ""),
                family="crack",
                param=move,
                param_name="distance",
                description=f"closed {kind} of polygons sharing edges and a vertex"
                + (f", moved {move:g}" if move else ""),
                tolerance={"misclassified_pixels": 0},
                error_metric="misclassified_pixels",
                build=(lambda k=kind, m=move: G.crack_scene(k, m)),
                expect=A.closed_surface_expectation,
                measure=measure_classes,
                quick=(kind, move) == ("octahedron", 0.0),
            )
        )
    for scale, move in [(sc, 0.0) for sc in CYLINDER_SCALES] + [(1.0, CYLINDER_TRANSLATION)]:
        cases.append(
            Case(
                id=f"cylinder-axis-{scale:.0e}" + (f"-moved-{move:.0e}" if move else ""),
                family="cylinder-axis",
                param=move if move else scale,
                param_name="distance" if move else "scale",
                description=f"open cylinder r = {scale:g} seen along its axis" + (f", moved {move:g}" if move else ""),
                tolerance={"misclassified_pixels": 0},
                error_metric="misclassified_pixels",
                build=(lambda sc=scale, m=move: G.cylinder_axis_scene(sc, m)),
                expect=A.cylinder_axis_expectation,
                measure=measure_classes,
                quick=(scale, move) in ((1.0, 0.0), (1e6, 0.0)),
            )
        )
    for span in SILHOUETTE_SPANS:
        band = SILHOUETTE_BAND_OF_SPAN * span
        cases.append(
            Case(
                id=f"cylinder-grazing-{span:.0e}",
                family="cylinder-grazing",
                param=span,
                param_name="span",
                description=f"grazing rays at distance r(1 ± {span:g}) from an open cylinder's axis",
                tolerance={"misclassified_pixels": 0, "band_rel": band},
                error_metric="misclassified_pixels",
                build=(lambda s=span: G.cylinder_grazing_scene(s)),
                expect=partial(A.cylinder_grazing_expectation, band_rel=band),
                measure=measure_classes,
                quick=span == 1e-3,
            )
        )
    return cases


def select(quick: bool) -> list[Case]:
    """The full list, or the quick subset (for tests and ``--quick``)."""
    return [c for c in all_cases() if c.quick or not quick]


def check_degenerate() -> list[dict[str, Any]]:
    """Validation must reject every degenerate input with a SceneError naming the field (no engine sees it)."""
    from harness.scene import SceneError, parse_scene

    out = []
    for d in G.degenerate_inputs():
        fields: list[str] = []
        try:
            parse_scene(d.text, f"<{d.name}>")
            message = "accepted by validation"
        except SceneError as exc:
            fields = [e.field for e in exc.errors]
            message = str(exc)
        except Exception as exc:  # noqa: BLE001 - any other exception is a validation bug, reported as such
            message = f"{type(exc).__name__}: {exc}"
        out.append({"case": f"degenerate-{d.name}", "family": "degenerate", "what": d.what,
                    "status": "pass" if d.field in fields else "fail", "expected_field": d.field,
                    "fields": fields, "message": message})
    return out
