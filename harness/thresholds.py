"""Pass/warn/fail thresholds per renderer, scene-file overrides, and the status of one comparison cell.

Keys (``harness.scene.THRESHOLD_KEYS``) and their sense:

* ``psnr`` / ``psnr_warn``: fail when PSNR < ``psnr``, warn when PSNR < ``psnr_warn`` (dB, linear, peak 1);
* ``flip_mean`` / ``flip_mean_warn``: fail when mean LDR-FLIP > ``flip_mean``, warn when > ``flip_mean_warn``;
* ``fail_fraction`` / ``fail_fraction_warn``: fail/warn when the fraction of pixels whose max-channel |Δ|
  exceeds ``pixel_threshold`` is above the value (idiff's ``-fail``/``-warn`` with ``-failpercent``);
* ``delta_e2000_mean``: fail when mean CIE ΔE2000 exceeds it.

Defaults (each engine's ``EngineSpec.thresholds``, in ``harness/engines/<name>/__init__.py``, read through
:func:`harness.engines.thresholds`): POV-Ray ≥ 75 dB (warn below 77: POV-Ray's half-float EXR alone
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
3. a fail level crossed (or, for an engine whose rays follow the reference's rules, a ray count that
   differs: :func:`check_rays`) → ``expected-deviation`` only when the failure is *proven* to be the declared
   approximation: the reference tracer rendered the lecture model with every emulation the cell's deviations
   declare switched on together (:mod:`harness.emulation`), and the engine meets the same thresholds (and
   ray counts) against that emulated image (:class:`EmulationCheck`). The reason then names the emulated
   image and both distances (to the lecture image and to the emulated one). Otherwise ``fail``: no
   deviation declared; none that can be emulated (each one that names terms but cannot be emulated is listed
   as a probable cause); the emulated render failed; or the engine misses the thresholds against the
   emulated image too. A note with ``terms = ()`` (Mitsuba's ``float32``) never excuses anything. The per-term
   diagnosis (``failing_terms``) no longer decides the status: it says which term carries the difference.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from harness.scene import THRESHOLD_KEYS

#: Threshold for renderers whose default thresholds set no ``pixel_threshold``.
DEFAULT_PIXEL_THRESHOLD = 0.01

#: Deviation terms that affect every lecture term (a geometry or sampling difference shows in all of them).
#: Kept for readers; no longer part of the status rule (only an emulated image can excuse a failure).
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
    from harness import engines

    base = engines.thresholds(renderer)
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


#: The failing "metric" of a cell whose ray counts differ from the reference's (see :func:`check_rays`).
RAYS = "rays"
#: The ray kinds compared by :func:`check_rays` (``total`` follows from them).
RAY_KINDS = ("primary", "shadow", "reflected", "refracted")


def check_rays(verdict: Verdict, rays: Mapping[str, Any] | None, reference_rays: Mapping[str, Any] | None
               ) -> Verdict:
    """Add a ``rays`` failure to ``verdict`` when an engine that counts rays by the reference tracer's rules
    (Mitsuba lecture mode: one shadow ray per light test where N·L > 0 and kd or ks > 0, a reflected ray where
    kr > 0, a refracted one where kt > 0, the TIR mirror ray counted as reflected) counts differently for the
    same scene and settings. Exact equality: both trace the same ray tree (no tolerance is needed on the
    canonical scenes, and a ray spawned where kr = 0 gives the right image and the wrong work). Missing counts
    on either side are a failure too (a gated count is never skipped). Returns ``verdict``."""
    if rays is None or reference_rays is None:
        verdict.failing.append(RAYS)
        verdict.notes.append("ray counts missing (" + ("engine" if rays is None else "reference") + ")")
        return verdict
    diff = [f"{k} {int(rays.get(k) or 0)} ≠ {int(reference_rays.get(k) or 0)}" for k in RAY_KINDS
            if int(rays.get(k) or 0) != int(reference_rays.get(k) or 0)]
    if diff:
        verdict.failing.append(RAYS)
        verdict.notes.append("rays by kind differ from the reference's: " + ", ".join(diff))
    return verdict


@dataclass
class EmulationCheck:
    """The engine judged against the *emulated* reference image (:mod:`harness.emulation`): ``features`` =
    the deviations emulated together, ``verdict`` = the same thresholds (and ray check) against that image
    (None when its render failed: ``error``), ``psnr`` its PSNR, ``image`` its path in the results dir."""

    features: list[str]
    verdict: Verdict | None
    psnr: float | None = None
    image: str | None = None
    error: str = ""


def _db(p: float | None) -> str:
    if p is None:
        return "n/a"
    return "∞ dB" if math.isinf(p) else f"{p:.1f} dB"


@dataclass
class Classification:
    status: str
    reason: str
    matched_deviations: list[str]


def classify(verdict: Verdict | None, deviations: Iterable[Mapping[str, Any]],
             failing_terms: Iterable[str] | None = None, emulation: EmulationCheck | None = None,
             lecture_psnr: float | None = None) -> Classification:
    """The cell's status from its verdict against the lecture image (None = not gated), the adapter's
    declared deviations (dicts with ``feature``, ``terms``, ``emulation``), the lecture terms whose diagnosis
    variants failed (information for the reason only) and the check against the emulated image (None when it
    did not run). ``lecture_psnr`` is quoted in the reason of an expected deviation. See the module doc."""
    from harness.emulation import emulated_features, unemulated_causes

    devs = list(deviations)
    if verdict is not None and verdict.broken:
        return Classification("fail", "; ".join(verdict.notes), [])
    if verdict is None or not verdict.gated:
        return Classification("measured", "measured, not gated", [])
    if not verdict.failing:
        status = verdict.level
        return Classification(status, "; ".join(verdict.notes) if verdict.notes else "within thresholds", [])
    why = "; ".join(verdict.notes)
    terms = sorted(set(failing_terms)) if failing_terms is not None else None
    if terms:
        why += f" (failing terms: {', '.join(terms)})"
    causes = unemulated_causes(devs)
    cause_txt = (f"; probable cause: {', '.join(causes)} (declared, cannot be emulated, so it excuses nothing)"
                 if causes else "")
    if not devs:
        return Classification("fail", why, [])
    emulable = emulated_features(devs)
    if not emulable:
        if causes:
            return Classification("fail", why + cause_txt, [])
        return Classification("fail", f"{why}; the declared deviations ({', '.join(d['feature'] for d in devs)}) "
                              "excuse nothing", [])
    if emulation is None:
        return Classification("fail", f"{why}; not proven: the emulated reference ({', '.join(emulable)}) was "
                              f"not rendered{cause_txt}", [])
    if emulation.verdict is None:
        return Classification("fail", f"{why}; the emulated reference ({', '.join(emulation.features)}) "
                              f"failed to render: {emulation.error}{cause_txt}", [])
    ev = emulation.verdict
    if ev.failing or ev.broken:
        return Classification("fail", f"{why} against the lecture image; against the emulated image "
                              f"({', '.join(emulation.features)}) too: {'; '.join(ev.notes)}{cause_txt}", [])
    where = f", {emulation.image}" if emulation.image else ""
    return Classification(
        "expected-deviation",
        f"{why} against the lecture image (PSNR {_db(lecture_psnr)}); matches the emulated image "
        f"({', '.join(emulation.features)}{where}) at PSNR {_db(emulation.psnr)}", list(emulation.features))
