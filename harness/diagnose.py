"""Per-term diagnosis: which lecture-model term carries the difference between an engine and the reference.

For a failing (or deviating) cell the suite renders *term variants* of the scene in the reference tracer and
in the engine, compares each pair with the same metrics and thresholds, and reports each term's verdict. Every
variant is an ordinary scene (``scene_from_dict`` on a modified ``Scene.to_dict()``), so every engine renders
it with no special mode; each variant is rendered once (``repeat = 1``: only its image matters). Variants
(only those the scene exercises are made):

==============  =================================================================================  =========
term            material coefficients kept (all others set to 0)                                   max_depth
==============  =================================================================================  =========
``ambient``     ``ka``                    (I_a ka O_d)                                             1
``diffuse``     ``kd``, kt := 0           (kd O_d N·L with opaque hard shadows)                    1
``specular``    ``ks``, kt := 0           (ks (N·H)^n with opaque hard shadows)                    1
``shadow``      ``kd`` and ``kt``         (diffuse under transparent shadows S = Π kt; at depth 1  1
                                           no refracted ray is traced, so kt only acts in S)
``reflection``  mirrors (kr > 0): ``kr`` only; other materials: ``ka, kd, ks``; kt := 0          scene's
``refraction``  glass (kt > 0): ``kt`` only (kr := 0); other materials: ``ka, kd, ks``             scene's
==============  =================================================================================  =========

Combinations (what the single-term variants cannot show: each zeroes the other coefficient):

=======================  ======================================================================  =========
term                     materials                                                               max_depth
=======================  ======================================================================  =========
``reflection+refraction`` made when a material has kr > 0 and kt > 0: those keep ``kr`` and ``kt`` scene's
                         together, mirrors ``kr``, other glass ``kt``, the rest ``ka, kd, ks``.
                         This is where total internal reflection with kr > 0 happens (the TIR
                         rule replaces kr·I_r + kt·I_t by one ray of weight 1: an engine weighting
                         it kr or adding kr·I_r shows only here; ``reflection`` has no kt, so no
                         TIR, and ``refraction`` has kr = 0)
``shadow+reflection``    made when the scene has transparent shadows and a mirror: transparent    scene's
                         materials keep ``kt`` (kr := 0), mirrors ``kr``, the rest ``kd``: a
                         transparent blocker in front of a mirror (seen through, and its kt
                         shadows seen in the mirror)
=======================  ======================================================================  =========

A variant whose render fails (in the reference or the engine) counts as a *failing* term ("render failed"),
never as "no single term fails".

``attenuation`` is an *off* variant, made when the scene attenuates its lights: the whole scene with every
light's ``attenuation = [1, 0, 0]`` (f_att = 1). When diffuse/specular variants fail but this variant passes,
the difference disappears with f_att = 1, so the failing diffuse/specular terms are attributed to
``attenuation`` (the term the deviations name).

``shadow`` is made only when the scene has transparent shadows (opaque shadowing is already inside ``diffuse``
and ``specular``; the scene format has no switch that turns shadow rays off). The *carrier* is the failing
term with the lowest PSNR (or, when none fails, the term with the lowest PSNR): the record says
"the difference is carried by <term> (PSNR x dB)".
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any

from harness.scene import Scene, scene_from_dict
from harness.thresholds import evaluate

TERMS = ("ambient", "diffuse", "specular", "shadow", "reflection", "refraction", "reflection+refraction",
         "shadow+reflection", "attenuation")
#: The terms that f_att multiplies (an attenuation difference shows in these variants).
_ATTENUATED = ("diffuse", "specular")

_LOCAL = ("ka", "kd", "ks")
_ALL = ("ka", "kd", "ks", "kr", "kt")


def _zero(m: dict[str, Any], keep: tuple[str, ...]) -> None:
    for k in _ALL:
        if k not in keep:
            m[k] = 0.0


def _used(scene: Scene) -> dict[str, Any]:
    return {m.name: m for m in scene.used_materials()}


def variant_dicts(scene: Scene) -> dict[str, dict[str, Any]]:
    """The term variants the scene exercises, as canonical scene dicts (see the module table)."""
    base = scene.to_dict()
    base.pop("thresholds", None)
    used = _used(scene)
    has_lights = bool(scene.lights) and any(any(i > 0 for i in li.intensity) for li in scene.lights)
    out: dict[str, dict[str, Any]] = {}

    def make(term: str, depth1: bool, per_material) -> None:
        d = copy.deepcopy(base)
        d["scene"]["name"] = f"{scene.name}--{term.replace('+', '-and-')}"[:120]
        d["scene"]["description"] = f"{term} term of {scene.name}"
        if depth1:
            d["scene"]["max_depth"] = 1
        for name, m in d["material"].items():
            per_material(name, m)
        out[term] = d

    if any(a > 0 for a in scene.ambient) and any(m.ka > 0 for m in used.values()):
        make("ambient", True, lambda _n, m: _zero(m, ("ka",)))
    if has_lights and any(m.kd > 0 for m in used.values()):
        make("diffuse", True, lambda _n, m: _zero(m, ("kd",)))
    if has_lights and any(m.ks > 0 for m in used.values()):
        make("specular", True, lambda _n, m: _zero(m, ("ks",)))
    if scene.uses_transparent_shadows and has_lights and any(m.kd > 0 for m in used.values()):
        make("shadow", True, lambda _n, m: _zero(m, ("kd", "kt")))
    if scene.uses_attenuation and has_lights:
        d = copy.deepcopy(base)
        d["scene"]["name"] = f"{scene.name}--attenuation"[:120]
        d["scene"]["description"] = f"{scene.name} with f_att = 1 (attenuation off)"
        for li in d["light"]:
            li["attenuation"] = [1.0, 0.0, 0.0]
        out["attenuation"] = d
    if scene.uses_reflection:
        make("reflection", False,
             lambda _n, m: _zero(m, ("kr",)) if m["kr"] > 0 else _zero(m, _LOCAL))
    if scene.uses_refraction:
        def refr(_n: str, m: dict[str, Any]) -> None:
            if m["kt"] > 0:
                _zero(m, ("kt",))
            else:
                _zero(m, _LOCAL)
        make("refraction", False, refr)
    if scene.max_depth > 1 and any(m.kr > 0 and m.kt > 0 for m in used.values()):
        def both(_n: str, m: dict[str, Any]) -> None:
            if m["kr"] > 0 or m["kt"] > 0:
                _zero(m, ("kr", "kt"))
            else:
                _zero(m, _LOCAL)
        make("reflection+refraction", False, both)
    if (scene.max_depth > 1 and scene.uses_transparent_shadows and has_lights
            and any(m.kr > 0 and m.kt == 0 for m in used.values())):
        def blocker(_n: str, m: dict[str, Any]) -> None:
            if m["kt"] > 0:
                _zero(m, ("kt",))
            elif m["kr"] > 0:
                _zero(m, ("kr",))
            else:
                _zero(m, ("kd",))
        make("shadow+reflection", False, blocker)
    return out


def variant_scenes(scene: Scene) -> dict[str, Scene]:
    """:func:`variant_dicts` validated into scenes (same camera, lights and geometry as ``scene``)."""
    return {term: scene_from_dict(d, f"{scene.name} ({term} variant)")
            for term, d in variant_dicts(scene).items()}


def _psnr(m: Mapping[str, Any]) -> float:
    p = m.get("psnr")
    if p is None:
        return math.inf if m.get("identical") else math.nan
    return float(p)


def summarize(term_metrics: Mapping[str, Mapping[str, Any] | None], thresholds: Mapping[str, float] | None,
              errors: Mapping[str, str] | None = None) -> tuple[list[dict[str, Any]], list[str], str]:
    """``(diagnosis entries, failing terms, one-line summary)`` from each term's JSON metrics (None when the
    term's render failed; its message in ``errors``). Without thresholds (an ungated renderer) no term fails
    and the summary names the term with the lowest PSNR."""
    entries: list[dict[str, Any]] = []
    failing: list[str] = []
    for term in TERMS:
        if term not in term_metrics:
            continue
        m = term_metrics[term]
        if m is None:  # a variant that could not be rendered fails: it proves nothing either way
            why = (errors or {}).get(term, "render failed")
            entries.append({"term": term, "status": "error", "reason": why,
                            "psnr": None, "rmse": None, "flip_mean": None, "max_abs": None,
                            "failing": ["render"], "carrier": False})
            failing.append(term)
            continue
        verdict = evaluate(m, thresholds) if thresholds else None
        status = verdict.level if verdict else "measured"
        if verdict and verdict.failing and term != "attenuation":
            failing.append(term)
        entries.append({"term": term, "status": status, "reason": "; ".join(verdict.notes) if verdict else "",
                        "psnr": m.get("psnr"), "identical": bool(m.get("identical")), "rmse": m.get("rmse"),
                        "flip_mean": m.get("flip_mean"), "max_abs": m.get("max_abs"),
                        "failing": list(verdict.failing) if verdict else [], "carrier": False})
    att = next((e for e in entries if e["term"] == "attenuation"), None)
    if att is not None:
        att["variant"] = "attenuation off (f_att = 1)"
        if att["status"] in ("pass", "warn") and any(t in _ATTENUATED for t in failing):
            failing = [t for t in failing if t not in _ATTENUATED] + ["attenuation"]
            att["carrier"] = True
            att["reason"] = (f"{', '.join(t for t in _ATTENUATED if t in term_metrics)} fail with f_att and "
                             "pass without it")
            p = _psnr(att)
            ptxt = "∞" if p == math.inf else f"{p:.1f}"
            return entries, failing, (f"the difference is carried by attenuation (it disappears with f_att = 1: "
                                      f"PSNR {ptxt} dB); failing terms: {', '.join(failing)}")
    measured = [e for e in entries if e["status"] != "error" and e["term"] != "attenuation"]
    pool = [e for e in measured if e["term"] in failing] or measured
    summary = "no term variants (the scene exercises none)"
    errored = [e["term"] for e in entries if e["status"] == "error"]
    if errored and not [e for e in pool if e["term"] in failing]:
        entries[[e["term"] for e in entries].index(errored[0])]["carrier"] = True
        return entries, failing, (f"term variant{'s' if len(errored) > 1 else ''} {', '.join(errored)} failed to "
                                  f"render (counted as failing); failing terms: {', '.join(failing)}")
    if pool:
        worst = min(pool, key=lambda e: _psnr(e) if not math.isnan(_psnr(e)) else math.inf)
        worst["carrier"] = True
        p = _psnr(worst)
        ptxt = "∞" if p == math.inf else f"{p:.1f}"
        if failing:
            summary = (f"the difference is carried by {worst['term']} (PSNR {ptxt} dB); failing terms: "
                       f"{', '.join(failing)}")
        else:
            summary = f"no single term fails; largest difference in {worst['term']} (PSNR {ptxt} dB)"
    return entries, failing, summary
