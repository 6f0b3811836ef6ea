"""Pass/warn/fail thresholds per renderer, scene-file overrides, and the status of one comparison cell.

Keys (``harness.scene.THRESHOLD_KEYS``) and their sense:

* ``psnr`` / ``psnr_warn``: fail when PSNR < ``psnr``, warn when PSNR < ``psnr_warn`` (dB, linear, peak 1);
* ``flip_mean`` / ``flip_mean_warn``: fail when mean LDR-FLIP > ``flip_mean``, warn when > ``flip_mean_warn``;
* ``fail_fraction`` / ``fail_fraction_warn``: fail/warn when the fraction of pixels whose max-channel |Δ|
  exceeds ``pixel_threshold`` is above the value (idiff's ``-fail``/``-warn`` with ``-failpercent``);
* ``delta_e2000_mean``: fail when mean CIE ΔE2000 exceeds it.

Defaults (:data:`DEFAULTS`): POV-Ray ≥ 75 dB (warn below 77: POV-Ray's half-float EXR alone
limits bright images to ≈ 77–81 dB), Mitsuba lecture mode ≥ 100 dB (warn below 110);
``mitsuba-physical`` has none: it is *measured, not gated* unless the scene sets
``[thresholds.mitsuba-physical]``.
A scene that overrides a fail level but not its warn level keeps the default warn *margin* (``psnr = 70`` for
POV-Ray ⇒ ``psnr_warn = 75``; ``flip_mean`` scales its warn level by the default ratio).

Status of a cell (:func:`classify`):

0. a non-finite pixel (NaN or ±inf, metrics ``nonfinite_pixels``) → ``fail``, gated or not, with the count
   and the first pixel in the reason; a gated metric that could not be computed (null/NaN, e.g. PSNR of an
   image with a NaN) → ``fail``. No declared deviation excuses either;
1. not gated → ``measured`` (neutral: the figures are reported, nothing is judged), reason
   "measured, not gated";
2. every threshold met → ``pass``; a warn level crossed → ``warn``;
3. a fail level crossed → ``expected-deviation`` when the adapter declared deviations for this scene AND
   (when the per-term diagnosis ran) every failing term is among the declared deviations' terms; the matched
   deviations are those whose terms include a failing term (all declared ones when no diagnosis ran);
   otherwise ``fail``.
   The diagnosis terms are ambient, diffuse, specular, shadow, reflection, refraction: a deviation declared
   only for ``geometry`` or ``sampling`` (:data:`GLOBAL_TERMS`) therefore never excuses a failing term (a
   declared finite-plane approximation must not hide a shading bug). When the diagnosis finds no failing term
   at all (the difference only appears in the full scene), the cell is ``expected-deviation`` only if such a
   global deviation was declared, else ``fail``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from harness.scene import THRESHOLD_KEYS

#: Built-in thresholds per renderer. Absent renderer (``mitsuba-physical``, ``reference``) = not gated.
DEFAULTS: dict[str, dict[str, float]] = {
    "povray": {"psnr": 75.0, "psnr_warn": 77.0, "flip_mean": 0.02, "flip_mean_warn": 0.01,
               "fail_fraction": 0.01, "fail_fraction_warn": 0.001, "pixel_threshold": 0.01,
               "delta_e2000_mean": 1.0},
    "mitsuba": {"psnr": 100.0, "psnr_warn": 110.0, "flip_mean": 0.01, "flip_mean_warn": 0.005,
                "fail_fraction": 0.001, "fail_fraction_warn": 0.0001, "pixel_threshold": 0.001,
                "delta_e2000_mean": 0.5},
}

#: Threshold for renderers that are not in :data:`DEFAULTS` but set no ``pixel_threshold``.
DEFAULT_PIXEL_THRESHOLD = 0.01

#: Deviation terms that affect every lecture term (a geometry or sampling difference shows in all of them).
GLOBAL_TERMS = frozenset({"geometry", "sampling"})

#: fail key → (warn key, "min" when larger is better else "max").
_PAIRS: dict[str, tuple[str | None, str]] = {
    "psnr": ("psnr_warn", "min"),
    "flip_mean": ("flip_mean_warn", "max"),
    "fail_fraction": ("fail_fraction_warn", "max"),
    "delta_e2000_mean": (None, "max"),
}

assert all(k in THRESHOLD_KEYS for k in _PAIRS) and all(
    w in THRESHOLD_KEYS for w, _ in _PAIRS.values() if w is not None)


def thresholds_for(renderer: str, scene_thresholds: Mapping[str, Mapping[str, float]] | None = None
                   ) -> dict[str, float] | None:
    """The thresholds applied to ``renderer`` on a scene (defaults merged with the scene's overrides), or None
    when the renderer is not gated on this scene."""
    base = dict(DEFAULTS.get(renderer, {}))
    over = dict((scene_thresholds or {}).get(renderer, {}))
    if not base and not over:
        return None
    for key, (warn_key, sense) in _PAIRS.items():
        if key in over and warn_key is not None and warn_key not in over and warn_key in base and key in base:
            if sense == "min":
                over[warn_key] = over[key] + (base[warn_key] - base[key])
            elif base[key] > 0:
                over[warn_key] = over[key] * (base[warn_key] / base[key])
    base.update(over)
    return base


#: The failing "metric" of a cell with non-finite pixels (see :func:`evaluate`).
NONFINITE = "nonfinite"


@dataclass
class Verdict:
    """Which thresholds a metrics dict crosses: ``failing``/``warning`` name metrics, ``notes`` say how.
    ``broken`` names the failures no declared deviation can excuse (non-finite pixels, uncomputable gated
    metrics); ``gated`` is False when no thresholds applied (then only ``broken`` can fail)."""

    failing: list[str] = field(default_factory=list)
    warning: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    broken: list[str] = field(default_factory=list)
    gated: bool = True

    @property
    def level(self) -> str:
        return "fail" if self.failing else "warn" if self.warning else "pass"


def _value(metrics: Mapping[str, Any], key: str) -> float | None:
    v = metrics.get(key)
    if key == "psnr" and v is None and metrics.get("identical"):
        return math.inf
    return None if v is None else float(v)


def evaluate(metrics: Mapping[str, Any], thresholds: Mapping[str, float] | None) -> Verdict:
    """Compare a JSON metrics dict (``harness.metrics.metrics_to_json``) with the thresholds (None = not
    gated: only the non-finite check applies). A gated metric that is missing, null or NaN fails."""
    v = Verdict(gated=thresholds is not None)
    n_bad = int(metrics.get("nonfinite_pixels") or 0)
    if n_bad:
        pix = metrics.get("nonfinite_pixel")
        at = f", first at pixel ({pix[0]}, {pix[1]})" if pix else ""
        v.failing.append(NONFINITE)
        v.broken.append(NONFINITE)
        v.notes.append(f"{n_bad} non-finite pixel{'s' if n_bad != 1 else ''} (NaN or ±inf){at}")
    uncomputed: list[str] = []
    for key, (warn_key, sense) in _PAIRS.items():
        if thresholds is None or (key not in thresholds and (warn_key is None or warn_key not in thresholds)):
            continue
        x = _value(metrics, key)
        if x is None or math.isnan(x):
            uncomputed.append(key)
            continue
        worse = (lambda a, b: a < b) if sense == "min" else (lambda a, b: a > b)
        rel = "<" if sense == "min" else ">"
        if key in thresholds and worse(x, thresholds[key]):
            v.failing.append(key)
            v.notes.append(f"{key} {x:.4g} {rel} {thresholds[key]:g}")
        elif warn_key and warn_key in thresholds and worse(x, thresholds[warn_key]):
            v.warning.append(key)
            v.notes.append(f"{key} {x:.4g} {rel} {thresholds[warn_key]:g} (warn)")
    if uncomputed:
        v.failing.extend(uncomputed)
        v.broken.extend(uncomputed)
        v.notes.append(f"not computed (a gated metric is never skipped): {', '.join(uncomputed)}")
    return v


@dataclass
class Classification:
    status: str
    reason: str
    matched_deviations: list[str]


def classify(verdict: Verdict | None, deviations: Iterable[Mapping[str, Any]],
             failing_terms: Iterable[str] | None = None) -> Classification:
    """The cell's status from its verdict (None = not gated), the adapter's declared deviations (dicts with
    ``feature`` and ``terms``) and, when the diagnosis ran, the lecture terms whose variants failed."""
    devs = list(deviations)
    if verdict is not None and verdict.broken:
        return Classification("fail", "; ".join(verdict.notes), [])
    if verdict is None or not verdict.gated:
        return Classification("measured", "measured, not gated", [])
    if not verdict.failing:
        status = verdict.level
        return Classification(status, "; ".join(verdict.notes) if verdict.notes else "within thresholds", [])
    why = "; ".join(verdict.notes)
    if not devs:
        return Classification("fail", why, [])
    if failing_terms is None:
        return Classification("expected-deviation", f"{why}; covered by declared deviations (not diagnosed)",
                              list(dict.fromkeys(d["feature"] for d in devs)))
    terms = set(failing_terms)
    declared = {t for d in devs for t in d.get("terms", ())}
    global_devs = list(dict.fromkeys(d["feature"] for d in devs if GLOBAL_TERMS & set(d.get("terms", ()))))
    if not terms:
        if global_devs:
            return Classification("expected-deviation", f"{why}; no single term fails; covered by "
                                  f"{', '.join(global_devs)}", global_devs)
        return Classification("fail", f"{why}; no single lecture term carries the difference", [])
    uncovered = sorted(terms - declared)
    if uncovered:
        return Classification(
            "fail", f"{why}; terms not covered by a declared deviation: {', '.join(uncovered)}", [])
    matched = list(dict.fromkeys(d["feature"] for d in devs if terms & set(d.get("terms", ()))))
    return Classification(
        "expected-deviation", f"{why}; failing terms {', '.join(sorted(terms))} are declared", matched)
