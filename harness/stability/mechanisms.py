"""Which mechanism explains a failed stability case, with the figure measured.

Two kinds of evidence, tried in order:

1. **Differential (reference tracer)** — its variants differ in one knob at a time. A failure of
   ``P/textbook/O`` where ``P/robust/O`` passes is the *quadratic* (``b² − c`` cancels: the discriminant
   ``r² − d⊥²`` is lost once (D/r)² ≳ 1/ε, ε = 2⁻²⁴ in float32, 2⁻⁵³ in float64); of ``P/Q/fixed`` where
   ``P/Q/scale-aware`` passes, the *fixed epsilon*; of a float32 variant where its float64 twin passes,
   *float32 precision* (ulp(|p|) against the scene's feature size).
2. **Signatures (any engine)** —

   * ``clip distance``: a far sphere (r = 1, distance D) draws *nothing* while the near sphere with the same
     r/D is drawn: the engine stops looking beyond some distance in (last drawn D, D];
   * ``absolute thc² threshold``: a tiny sphere (D = 1, radius r) draws nothing while the far sphere with the
     same r/D (radius 1) is drawn: the test depends on r in absolute units — thc² = r² − d⊥² ≤ r² falls below
     an absolute threshold between r² and (last drawn r)²;
   * ``quadratic cancellation``: far more pixels hit than the disc covers (ratio ≥ 1.5): b² − c garbage;
   * ``fixed epsilon``: leak/acne/misrouted refraction at a small scale s while scale 1 passes — an absolute
     offset larger than the scene's features (size ∝ s); at a large distance T from the origin — an offset
     that grows with |p| (ε·(1 + |p|)) or the float precision ulp(T);
   * ``edge test`` (cracks), ``depth precision`` (near-coplanar), ``refraction precision`` (critical angle),
     ``parallel-ray division`` (NaN looking along a plane);
   * ray-attenuation family: every pixel the background at a small segment — ``fixed epsilon``, *proven* when
     every primary ray's hit on the mirror is nearer than the hits the same engine drops in its own scale
     family (:func:`min_hit_distance`; POV-Ray drops hits nearer than ≈ 1e-4 units); pixels showing the mirror
     ray's miss value ``kr·w(∞)·background`` — ``reflected ray lost`` (the geometry the ray should hit is
     missing at that scale; the weight is not to blame).

Each failing result gets ``result["mechanism"] = {"name", "figure", "evidence"}``; ``doc["mechanisms"]``
groups them per (engine, variant, name): ``headline`` is the figure of the defining failure nearest the working
range, ``figure`` adds the nearest failure of every other defining family (scale and translation for a fixed
epsilon), joined with " | ".
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from harness.stability.generators import SHADOW_GAP, SHADOW_SPHERE_RADIUS

FIXED_EPSILON = "fixed epsilon"
CLIP = "clip distance"
QUADRATIC = "float32 quadratic"
QUADRATIC64 = "textbook quadratic (float64)"
THC2 = "absolute thc² threshold"
FLOAT32 = "float32 precision"
EDGE = "edge test (not watertight)"
DEPTH = "depth precision"
SNELL = "refraction precision"
PARALLEL = "parallel-ray division"
RAY_LOST = "reflected ray lost"
UNEXPLAINED = "unexplained"

#: Extent of the shadow scene at scale 1 (|coordinates| up to ≈ 5): used for ulp(|p|) figures.
SHADOW_EXTENT = 5.0


def _g(x: float | None) -> str:
    return "?" if x is None else f"{x:.3g}"


def _ulp(x: float, precision: str) -> float:
    return float(np.spacing(np.float32(x))) if precision == "float32" else float(np.spacing(np.float64(x)))


def _index(doc: dict[str, Any]) -> dict[tuple[str, str, str], dict[str, Any]]:
    return {(r["engine"], r["variant"], r["case"]): r for r in doc["results"]}


def _passes(idx: dict[tuple[str, str, str], dict[str, Any]], engine: str, variant: str, case: str) -> bool | None:
    r = idx.get((engine, variant, case))
    return None if r is None or r["status"] not in ("pass", "fail") else r["status"] == "pass"


def _differential(idx: dict[tuple[str, str, str], dict[str, Any]], r: dict[str, Any]) -> tuple[str, str] | None:
    """(mechanism, evidence) from the reference's one-knob-at-a-time variants, or None."""
    if r["variant"].count("/") != 2:  # only an engine with a variant grid (the reference) has these names
        return None
    p, q, o = r["variant"].split("/")
    case, engine = r["case"], r["engine"]
    flips = []
    if q == "textbook" and _passes(idx, engine, f"{p}/robust/{o}", case):
        flips.append(
            (
                QUADRATIC if p == "float32" else QUADRATIC64,
                f"{p}/robust/{o} passes this case; only the quadratic differs",
            )
        )
    if o == "fixed" and _passes(idx, engine, f"{p}/{q}/scale-aware", case):
        flips.append((FIXED_EPSILON, f"{p}/{q}/scale-aware passes this case; only the offset differs"))
    if flips:
        return flips[0] if len(flips) == 1 else (flips[0][0] + " + " + flips[1][0], "; ".join(f[1] for f in flips))
    if p == "float32" and _passes(idx, engine, f"float64/{q}/{o}", case):
        return FLOAT32, f"float64/{q}/{o} passes this case; only the precision differs"
    return None


def _m(r: dict[str, Any], key: str, default: Any = None) -> Any:
    return (r.get("metrics") or {}).get(key, default)


def min_hit_distance(idx: dict[tuple[str, str, str], dict[str, Any]], eng: str, var: str) -> dict[str, Any] | None:
    """What one engine variant's own scale family shows of an absolute minimum hit distance: ``dropped_up_to``,
    the farthest lit plane hit it dropped in a case where every dropped hit is nearer than every drawn one (or
    nothing was drawn), ``drawn_from``, the nearest hit it drew in such a case (None when none was drawn), and
    the ``case`` of the farthest drop. None when no scale case shows that pattern."""
    out: dict[str, Any] | None = None
    drawn: list[float] = []
    for (e, v, _c), x in idx.items():
        if e != eng or v != var or x["family"] != "scale" or x["status"] != "fail":
            continue
        dark, fine = _m(x, "dark_t_range"), _m(x, "drawn_t_range")
        if not dark or (fine and not dark[1] < fine[0]):
            continue
        if fine:
            drawn.append(float(fine[0]))
        if out is None or float(dark[1]) > out["dropped_up_to"]:
            out = {"dropped_up_to": float(dark[1]), "case": x["case"]}
    if out is not None:
        out["drawn_from"] = min(drawn) if drawn else None
    return out


def _ray_attenuation_signature(r: dict[str, Any], idx: dict[tuple[str, str, str], dict[str, Any]]
                               ) -> tuple[str, str] | None:
    """Mechanisms of the ray-attenuation family (module docstring), or None."""
    pixels, t0 = _m(r, "pixels"), _m(r, "primary_t_range")
    if pixels and _m(r, "primary_lost_pixels", 0) == pixels and t0:
        mh = min_hit_distance(idx, r["engine"], r["variant"])
        if mh and t0[1] <= mh["dropped_up_to"]:
            drawn = f", from t = {mh['drawn_from']:.4g} drawn" if mh["drawn_from"] else ""
            return FIXED_EPSILON, (
                f"every pixel is the background: every primary ray's hit on the mirror (t = {t0[0]:.3g}…"
                f"{t0[1]:.3g}) is nearer than hits this engine drops in its scale family ({mh['case']}: hits up to "
                f"t = {mh['dropped_up_to']:.4g} dropped{drawn}): an absolute minimum hit distance"
            )
        if float(r["param"]) < 1:
            return FIXED_EPSILON, (
                f"every pixel is the background at a small scale: the mirror (t = {t0[0]:.3g}…{t0[1]:.3g}) is "
                "nearer than an absolute minimum hit distance (not cross-checked: no scale-family drop of this "
                "engine variant to compare with)"
            )
    if _m(r, "reflected_lost_pixels", 0):
        return RAY_LOST, (
            f"{_m(r, 'reflected_lost_pixels')} of {pixels} px show the mirror ray's miss value kr·w(∞)·background: "
            "the reflected ray hit no backdrop (geometry lost at this scale, not the weight w(d))"
        )
    return None


def _figure(r: dict[str, Any], name: str, idx: dict[tuple[str, str, str], dict[str, Any]]) -> str:
    """The measured figure that goes with the mechanism (what the report prints)."""
    fam, prm, prec = r["family"], float(r["param"]), r.get("precision") or "float64"
    if fam in ("scale", "translation"):
        leak, shadow = _m(r, "leak_pixels", 0), max(_m(r, "shadow_pixels", 1), 1)
        acne, lit = _m(r, "acne_pixels", 0), max(_m(r, "lit_pixels", 1), 1)
        what = []
        if leak:
            what.append(f"{100 * leak / shadow:.0f} % of the cast shadow leaks ({leak}/{shadow} px)")
        if acne:
            what.append(f"acne on {100 * acne / lit:.1f} % of lit pixels ({acne}/{lit} px)")
        if _m(r, "nan_pixels", 0):
            what.append(f"{_m(r, 'nan_pixels')} NaN pixels")
        if not what:
            what.append(f"max relative error {_g(_m(r, 'max_rel_err'))}")
        if fam == "scale":
            lo, hi = SHADOW_GAP * prm, (SHADOW_GAP + 2 * SHADOW_SPHERE_RADIUS) * prm
            tail = (
                f" at scale {prm:g} (shadowed point to blocker {lo:.2g}–{hi:.2g} units"
                + (f"; ulp(|p|≈{SHADOW_EXTENT * prm:.2g}) = {_ulp(SHADOW_EXTENT * prm, prec):.2g}" if prm > 1 else "")
                + ")"
            )
            if _m(r, "dark_t_range") and _m(r, "drawn_t_range"):
                (d_lo, d_hi), (ok_lo, ok_hi) = _m(r, "dark_t_range"), _m(r, "drawn_t_range")
                if name == CLIP:
                    tail += (
                        f": nothing drawn beyond t ≈ {ok_hi:.3g} (missing from t = {d_lo:.3g}): "
                        f"clip distance in ({ok_hi:.3g}, {d_lo:.3g}]"
                    )
                elif name == FIXED_EPSILON and d_hi < ok_lo:
                    tail += (
                        f": hits nearer than t ≈ {ok_lo:.4g} dropped (missing up to t = {d_hi:.4g}): "
                        f"a minimum hit distance in ({d_hi:.4g}, {ok_lo:.4g}]"
                    )
            elif _m(r, "dark_lit_pixels", 0) == _m(r, "lit_plane_pixels", -1) and name == FIXED_EPSILON:
                tail += ": nothing is drawn at all — every hit is nearer than the engine's minimum hit distance"
            if name == THC2:
                rad = SHADOW_SPHERE_RADIUS * prm
                tail += f"; the sphere (radius {rad:.2g}, r² = {rad * rad:.1e}) is not drawn at all"
            if name == FIXED_EPSILON and prm < 1:
                tail += f": an absolute epsilon ≳ {lo:.2g}"
        else:
            tail = (
                f" at {prm:g} from the origin (ulp({prm:g}) = {_ulp(prm, prec):.2g} in {prec}; blocker "
                f"{SHADOW_GAP:g} units away)"
            )
            if name == FIXED_EPSILON and leak >= acne:
                tail += f": an offset growing with |p| exceeds the blocker distance once ε·|p| ≳ {SHADOW_GAP:g}"
            elif name == FIXED_EPSILON:
                tail += f": a fixed offset no larger than the rounding error of hit points at |p| ≈ {prm:g}"
        return "; ".join(what) + tail
    if fam.startswith("coverage"):
        cov, ana = _m(r, "covered_pixels"), _m(r, "analytic_pixels")
        base = f"{cov} px drawn vs {ana} analytic (r/D = {prm:g})"
        if name == CLIP:
            drawn = [
                float(x["param"])
                for (e, v, c), x in idx.items()
                if e == r["engine"]
                and v == r["variant"]
                and x["family"] == "coverage-far"
                and (x.get("metrics") or {}).get("covered_pixels", 0) > 0
            ]
            last = max((1.0 / d for d in drawn if 1.0 / d < 1.0 / prm), default=None)
            return (
                f"nothing drawn at D = {1 / prm:g}"
                + (f", drawn at D = {last:g}" if last else "")
                + f": clip distance in ({_g(last)}, {1 / prm:g}]"
            )
        if name == THC2:
            drawn = [
                float(x["param"])
                for (e, v, c), x in idx.items()
                if e == r["engine"]
                and v == r["variant"]
                and x["family"] == "coverage-tiny"
                and (x.get("metrics") or {}).get("covered_pixels", 0) > 0
            ]
            smallest = min((d for d in drawn if d > prm), default=None)
            return (
                f"a sphere of radius {prm:g} (r² = {prm * prm:.0e}) vanishes at D = 1 while radius 1 at the "
                f"same r/D is drawn"
                + (f"; radius {smallest:g} (r² = {smallest**2:.0e}) is drawn" if smallest else "")
                + ": an absolute threshold on thc² ≤ r² in "
                f"[{prm * prm:.0e}, {(smallest or prm) ** 2:.0e})"
            )
        return base + f", D/r = {1 / prm:g}" + (f" (ratio {_g(_m(r, 'coverage_ratio'))})")
    if fam == "refraction-exit":
        return (
            f"{_m(r, 'misclassified_pixels')} of {_m(r, 'classified_pixels')} pixels misrouted through a glass sphere "
            f"of radius {prm:g} (chord ≤ {2 * prm:.2g} units)"
        )
    if fam == "silhouette":
        return f"{_m(r, 'misclassified_pixels')} grazing pixels on the wrong side of r(1 ± {prm:g})"
    if fam == "cylinder-grazing":
        return f"{_m(r, 'misclassified_pixels')} grazing pixels on the wrong side of an open cylinder's r(1 ± {prm:g})"
    if fam == "cylinder-axis":
        return (f"{_m(r, 'misclassified_pixels')} of {_m(r, 'classified_pixels')} pixels wrong looking along an "
                f"open cylinder's axis (inside wall vs through its open ends) at {prm:g}")
    if fam == "tir":
        off = _m(r, "boundary_offset_rad")
        return (
            f"{_m(r, 'misclassified_pixels')} px on the wrong side of the critical angle; measured switch at "
            f"θc {'' if off is None else f'{off:+.2g}'} rad (tolerance ±1e-7 rad)"
        )
    if fam == "crack":
        return f"{_m(r, 'misclassified_pixels')} crack pixels inside a closed surface"
    if fam == "coplanar":
        if _m(r, "hole_pixels"):
            return f"{_m(r, 'hole_pixels')} holes between coplanar squares"
        return f"the back square wins {_m(r, 'misclassified_pixels')} overlap pixels at δ = {prm:g}"
    if fam == "plane-view":
        return (
            f"{_m(r, 'nan_pixels', 0)} NaN, {_m(r, 'misclassified_pixels', _m(r, 'garbage_pixels', 0))} wrong "
            "pixels looking along the plane"
        )
    if fam == "ray-attenuation":
        t0 = _m(r, "primary_t_range")
        mh = min_hit_distance(idx, r["engine"], r["variant"]) if name == FIXED_EPSILON else None
        tail = ""
        if name == FIXED_EPSILON and t0:
            tail = f"; mirror at t = {t0[0]:.3g}…{t0[1]:.3g} from the eye"
            if mh:
                drawn = "?" if mh["drawn_from"] is None else f"{mh['drawn_from']:.4g}"
                tail += f", minimum hit distance in ({mh['dropped_up_to']:.4g}, {drawn}] ({mh['case']})"
        return f"{r.get('summary') or ''}{tail}"
    return r.get("summary") or ""


def _covered(idx: dict[tuple[str, str, str], dict[str, Any]], eng: str, var: str, fam: str) -> dict[float, int]:
    """ratio → covered pixels of one coverage family of one engine variant (rendered cases only)."""
    return {
        float(x["param"]): int((x.get("metrics") or {}).get("covered_pixels", -1))
        for (e, v, _c), x in idx.items()
        if e == eng and v == var and x["family"] == fam and x.get("metrics")
    }


def coverage_thresholds(
    idx: dict[tuple[str, str, str], dict[str, Any]], eng: str, var: str
) -> tuple[float | None, float | None]:
    """(r_lost, d_clip): the largest radius that vanishes at D = 1 while radius 1 at the same r/D is drawn (an
    absolute size threshold), and the smallest distance at which radius 1 vanishes while the same r/D at D = 1
    is drawn or already lost to that size threshold (a clip distance)."""
    tiny, far = _covered(idx, eng, var, "coverage-tiny"), _covered(idx, eng, var, "coverage-far")
    r_lost = max((k for k, n in tiny.items() if n == 0 and far.get(k, 0) > 0), default=None)
    d_clip = min(
        (1.0 / k for k, n in far.items() if n == 0 and (tiny.get(k, 0) > 0 or (r_lost is not None and k <= r_lost))),
        default=None,
    )
    return r_lost, d_clip


def _signature(r: dict[str, Any], idx: dict[tuple[str, str, str], dict[str, Any]]) -> tuple[str, str]:
    fam, prm, eng, var = r["family"], float(r["param"]), r["engine"], r["variant"]
    prec = r.get("precision") or "float64"
    if fam == "ray-attenuation":
        found = _ray_attenuation_signature(r, idx)
        if found:
            return found
    r_lost, d_clip = coverage_thresholds(idx, eng, var)
    if fam == "coverage-far" and _m(r, "covered_pixels", -1) == 0 and d_clip is not None and 1.0 / prm >= d_clip:
        return CLIP, f"radius 1 vanishes from D = {d_clip:g} on, while the same r/D nearer is drawn or lost to size"
    if fam == "coverage-tiny" and _m(r, "covered_pixels", -1) == 0 and r_lost is not None and prm <= r_lost:
        return THC2, f"radius ≤ {r_lost:g} vanishes at D = 1 while radius 1 at the same r/D is drawn"
    if fam.startswith("coverage") and (_m(r, "coverage_ratio") or 0) >= 1.5:
        return (
            QUADRATIC if prec == "float32" else "quadratic cancellation",
            "far more pixels hit than the analytic disc: the discriminant b² − c is rounding noise",
        )
    if fam.startswith("coverage") or fam == "silhouette":
        return (
            (FLOAT32 if prec == "float32" else "sphere-test precision"),
            "the covered disc deviates from the analytic one by more than 1 %",
        )
    if fam.startswith("cylinder"):
        return (
            (FLOAT32 if prec == "float32" else "cylinder-test precision"),
            "hit/miss of an open cylinder differs from the exact (mpmath / eye-relative) answer",
        )
    if fam in ("scale", "translation") and _m(r, "dark_lit_pixels", 0) > 0 and _m(r, "drawn_t_range"):
        (d_lo, d_hi), (ok_lo, ok_hi) = _m(r, "dark_t_range"), _m(r, "drawn_t_range")
        if d_lo > ok_hi:
            return CLIP, f"every lit plane pixel beyond t = {ok_hi:.3g} is black, every nearer one is drawn"
        if d_hi < ok_lo:
            return (
                FIXED_EPSILON,
                f"every lit plane pixel nearer than t = {ok_lo:.3g} is black: "
                "hits closer than an absolute minimum distance are dropped",
            )
    if (
        fam in ("scale", "translation")
        and _m(r, "dark_lit_pixels", 0) == _m(r, "lit_plane_pixels", -1)
        and (_m(r, "sphere_lost_fraction") or 0) > 0.5
    ):
        return FIXED_EPSILON, "nothing is drawn at all: the whole scene is nearer than an absolute minimum hit distance"
    if fam in ("scale", "refraction-exit") and r_lost is not None:
        radius = (SHADOW_SPHERE_RADIUS if fam == "scale" else 1.0) * prm
        if radius <= r_lost and (fam != "scale" or (_m(r, "sphere_lost_fraction") or 0) > 0.5):
            return THC2, (
                f"the sphere (radius {radius:.2g}) is below the size at which spheres vanish "
                f"(radius ≤ {r_lost:g} at D = 1)"
            )
    if fam == "scale" and (_m(r, "sphere_lost_fraction") or 0) > 0.5:
        radius = SHADOW_SPHERE_RADIUS * prm
        vanish = [
            float(x["param"])
            for (e, v, _c), x in idx.items()
            if e == eng
            and v == var
            and x["family"] == "coverage-tiny"
            and (x.get("metrics") or {}).get("covered_pixels", -1) == 0
        ]
        if vanish and radius <= max(vanish):
            return THC2, (
                f"the sphere itself (radius {radius:.2g}) is not drawn, and tiny spheres of radius ≤ "
                f"{max(vanish):g} vanish at D = 1: the lost sphere casts no shadow"
            )
    if fam in ("scale", "refraction-exit") and prm < 1:
        return (
            FIXED_EPSILON,
            "fails at small scale while scale 1 passes: an absolute offset larger than the scene",
        )
    if fam in ("scale", "refraction-exit") and prm > 1:
        if prec == "float32":
            return FLOAT32, "fails at large scale: float32 rounding of hit points against the offset"
        return (
            FIXED_EPSILON,
            "fails at large scale: an absolute offset smaller than the rounding error ulp(|p|)",
        )
    if fam == "crack":
        return EDGE, "rays through shared edges/vertices miss both polygons"
    if fam == "translation":
        if (_m(r, "leak_fraction") or 0) >= 0.9 and (_m(r, "acne_fraction") or 0) < 0.01:
            return FIXED_EPSILON, "the whole shadow leaks far from the origin only: an offset that grows with |p|"
        if prec == "float32" or _ulp(prm, prec) > 1e-4:
            return FLOAT32, f"ulp({prm:g}) = {_ulp(prm, prec):.2g} in {prec} against features of 0.5 units"
        return FIXED_EPSILON, "fails far from the origin only: an offset that grows with |p|"
    if fam == "coplanar":
        return DEPTH, "the nearer of two almost coplanar polygons is not resolved"
    if fam == "tir":
        return SNELL, "the TIR decision near the critical angle is off by more than 1e-7 rad"
    if fam == "plane-view" and _m(r, "nan_pixels", 0):
        return PARALLEL, "a ray parallel to the plane divides by d·n = 0"
    if prec == "float32":
        return FLOAT32, "a float32 engine: the deviation is at the scale of float32 rounding"
    return UNEXPLAINED, r.get("summary") or ""


def explain(r: dict[str, Any], idx: dict[tuple[str, str, str], dict[str, Any]]) -> dict[str, str]:
    """The mechanism of one failed result."""
    diff = _differential(idx, r)
    name, evidence = diff if diff else _signature(r, idx)
    key = name.split(" + ")[0]
    return {"name": name, "figure": _figure(r, key, idx), "evidence": evidence}


def _nearness(r: dict[str, Any]) -> float:
    """How close a failing case is to the working range (smaller = the threshold case)."""
    p = float(r["param"])
    if r["family"] in ("scale", "refraction-exit"):
        return abs(math.log10(p)) if p > 0 else 99.0
    if r["family"] == "translation":
        return math.log10(p) if p > 0 else 0.0
    if r["family"].startswith("coverage"):
        return -math.log10(p)
    return 50.0


def _defining(name: str, family: str) -> int:
    """0 when ``family`` is the one that defines mechanism ``name`` (its headline comes from there), else 1."""
    if name in (THC2, CLIP):
        return 0 if family.startswith("coverage") else 1
    if name == FIXED_EPSILON:
        return 0 if family in ("scale", "translation", "ray-attenuation") else 1
    return 0


def attach_mechanisms(doc: dict[str, Any]) -> None:
    """Set ``mechanism`` on every failed result and write the grouped ``doc["mechanisms"]``."""
    idx = _index(doc)
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in doc["results"]:
        if r["status"] != "fail":
            continue
        r["mechanism"] = explain(r, idx)
        groups.setdefault((r["engine"], r["variant"], r["mechanism"]["name"]), []).append(r)
    out = []
    for (engine, variant, name), rs in groups.items():
        head = min(rs, key=lambda r, n=name: (_defining(n, r["family"]), _nearness(r)))
        per_family: dict[str, dict[str, Any]] = {}
        for r in sorted(rs, key=_nearness):
            per_family.setdefault(r["family"], r)
        figures = [head["mechanism"]["figure"]] + [
            f"{fam}: {r['mechanism']['figure']}"
            for fam, r in per_family.items()
            if r is not head and _defining(name, fam) == 0
        ]
        out.append(
            {
                "engine": engine,
                "variant": variant,
                "mechanism": name,
                "cases": [r["case"] for r in rs],
                "figure": " | ".join(figures),
                "headline": head["mechanism"]["figure"],
                "evidence": head["mechanism"]["evidence"],
            }
        )
    doc["mechanisms"] = out
