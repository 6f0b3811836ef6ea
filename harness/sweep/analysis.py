"""The analysis of a sweep document (pure: a document in, fronts and tables added, in place — :func:`analyse`):
per scene and truth plane the Pareto fronts of every error metric against time, "time to reach FLIP ≤ x" tables,
the lecture model against path tracing (:func:`lecture_vs_path`) and forward vs backward
(:func:`forward_vs_backward`).

Forward vs backward (the lecture's "forward ray tracing … Expensive!")
=====================================================================
On the physical plane, per scene, :func:`forward_vs_backward` compares Mitsuba's particle tracer (``ptracer``,
forward from the lights) with its path tracer (``path``, backward from the camera), both on their spp axis at
the scene's depth: the error target is the smallest RMSE both curves reach (RMSE, not FLIP: Monte Carlo error
falls as 1/√spp in RMSE until bias stops it, FLIP saturates), the time each needs to reach it is interpolated
log–log between the two cells that bracket it, and the ratio is t_forward / t_backward, with its spread from
the cells' min–max render times over their runs. When a curve's cheapest cell is already at or below the target
(the curves do not overlap within the swept spp, e.g. path tracing at 1 spp beats particle tracing at its best),
that curve's time is only an upper bound and the ratio is reported as one (``bound``: at least / at most).
A scene with a delta BSDF in physical mode (mirror, smooth
glass, smooth coating: :func:`harness.engines.mitsuba.converter.delta_materials`) has no ratio: a particle
cannot be connected from a delta BSDF to a pinhole camera, so the forward image converges to a different
(biased) image; its plateau (the forward error by spp, beside the backward one) is shown instead.
"""

from __future__ import annotations

import math
from typing import Any

from harness.pareto import pareto_front, time_to_reach
from harness.sweep.specs import PLANES, forward_backward, physical_truth_renderer

FLIP_TARGETS = (0.1, 0.05, 0.01)
ERROR_METRICS = ("flip_mean", "rmse", "delta_e2000_mean")


def _points(scene: dict[str, Any], plane: str, include_truth: bool = True) -> list[dict[str, Any]]:
    pts = [c for c in scene["cells"] if c["status"] == "ok" and (c["errors"] or {}).get(plane)]
    if include_truth and plane == "physical":
        t = scene["truths"].get("lecture")
        if t and t["status"] == "ok" and (t.get("errors") or {}).get("physical"):
            pts.append(t)
    return pts


def _t(c: dict[str, Any]) -> float | None:
    return (c.get("time") or {}).get("median")


def analyse(doc: dict[str, Any]) -> None:
    """Add per-scene ``fronts``, ``time_to_reach`` and ``lecture_vs_path`` and the cross-scene
    ``front_counts`` to a sweep document (in place)."""
    counts: dict[str, dict[tuple[str, str], list[str]]] = {p: {} for p in PLANES}
    for name, s in doc["scenes"].items():
        s["fronts"] = {}
        s["time_to_reach"] = {}
        for plane in PLANES:
            pts = _points(s, plane)
            fronts = {}
            for metric in ERROR_METRICS:
                idx = pareto_front([_t(c) for c in pts], [c["errors"][plane].get(metric) for c in pts])
                fronts[metric] = [pts[i]["id"] for i in idx]
                if metric == "flip_mean":
                    for i, c in enumerate(pts):
                        c.setdefault("on_front", {})[plane] = i in idx
                    for i in idx:
                        counts[plane].setdefault((pts[i]["renderer"], pts[i]["label"]), []).append(name)
            s["fronts"][plane] = fronts
            table: dict[str, dict[str, Any]] = {}
            for r in dict.fromkeys(c["renderer"] for c in pts):
                mine = [c for c in pts if c["renderer"] == r and c.get("role") == "cell"]
                row = {}
                for x in FLIP_TARGETS:
                    i = time_to_reach([_t(c) for c in mine], [c["errors"][plane].get("flip_mean") for c in mine], x)
                    row[f"{x:g}"] = None if i is None else {"time": _t(mine[i]), "label": mine[i]["label"],
                                                            "flip_mean": mine[i]["errors"][plane]["flip_mean"]}
                table[r] = row
            s["time_to_reach"][plane] = table
        s["lecture_vs_path"] = lecture_vs_path(s)
        s["forward_vs_backward"] = forward_vs_backward(s)
    doc["front_counts"] = {
        plane: sorted(({"renderer": r, "label": lbl, "count": len(sc), "scenes": sc}
                       for (r, lbl), sc in counts[plane].items()),
                      key=lambda d: (-d["count"], d["renderer"], d["label"]))
        for plane in PLANES}


def lecture_vs_path(scene: dict[str, Any]) -> dict[str, Any] | None:
    """On the physical plane: the lecture model's best FLIP (any lecture engine, any setting, or the lecture
    truth) and the cheapest path-tracing cell that beats it — "how many seconds of path tracing buy more
    accuracy than the lecture model"."""
    pts = _points(scene, "physical")
    lecture = [c for c in pts if c["renderer"] != physical_truth_renderer()]
    # backward path tracing only: a series cell (ptracer) converges elsewhere where a BSDF is a delta
    path = [c for c in pts if c["renderer"] == physical_truth_renderer() and c.get("role") == "cell"
            and not c.get("series")]
    if not lecture or not path:
        return None
    best = min(lecture, key=lambda c: (c["errors"]["physical"]["flip_mean"], _t(c) or math.inf))
    flip = best["errors"]["physical"]["flip_mean"]
    beat = [c for c in path if c["errors"]["physical"]["flip_mean"] < flip and _t(c) is not None]
    first = min(beat, key=lambda c: _t(c)) if beat else None  # type: ignore[arg-type, return-value]
    best_path = min(path, key=lambda c: c["errors"]["physical"]["flip_mean"])
    return {"lecture_best": {"renderer": best["renderer"], "label": best["label"], "flip_mean": flip,
                             "time": _t(best), "role": best.get("role")},
            "path_beats_it": None if first is None else {"label": first["label"], "time": _t(first),
                                                         "flip_mean": first["errors"]["physical"]["flip_mean"]},
            "path_best": {"label": best_path["label"], "time": _t(best_path),
                          "flip_mean": best_path["errors"]["physical"]["flip_mean"]}}


#: The error the forward/backward comparison equalises (module doc: RMSE follows 1/√spp, FLIP saturates).
FVB_METRIC = "rmse"



def _fvb_curve(scene: dict[str, Any], integrator: str, metric: str) -> list[dict[str, Any]]:
    """The physical-mode main-axis cells of one integrator with their error against the physical truth,
    by time (main-axis cells only: a one-knob cell changes the depth, i.e. the image it converges to)."""
    fb = forward_backward()
    if fb is None:
        return []
    knob, _, backward = fb
    pts = []
    for c in scene.get("cells", []):
        if c["renderer"] != physical_truth_renderer() or c.get("role") != "cell" or c.get("axis") != "main":
            continue
        if (c.get("knobs") or {}).get(knob, backward) != integrator or c.get("status") != "ok":
            continue
        e = ((c.get("errors") or {}).get("physical") or {}).get(metric)
        t = c.get("time") or {}
        if e is None or t.get("median") is None:
            continue
        pts.append({"label": c["label"], "spp": (c.get("knobs") or {}).get("spp"), "error": float(e),
                    "time": {k: float(t.get(k) or t["median"]) for k in ("median", "min", "max")}})
    return sorted(pts, key=lambda p: p["time"]["median"])


def time_at_error(points: list[dict[str, Any]], target: float, which: str = "median") -> float | None:
    """When an error–time curve (points by time) first reaches ``target``: log–log interpolation between the
    last point above it and the first at or below it (the first point's own time when that one is already at
    or below: the curve reached it no later); ``which`` picks the cells' ``median``/``min``/``max`` time. None
    when it never does."""
    prev: dict[str, Any] | None = None
    for p in points:
        if p["error"] <= target:
            t1 = p["time"][which]
            if prev is None or target <= 0 or p["error"] <= 0:
                return float(t1)
            t0 = prev["time"][which]
            f = (math.log(target) - math.log(prev["error"])) / (math.log(p["error"]) - math.log(prev["error"]))
            return float(math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0))))
        prev = p
    return None


def forward_vs_backward(scene: dict[str, Any], metric: str = FVB_METRIC) -> dict[str, Any]:
    """Particle tracing (forward) vs path tracing (backward) on the physical plane (module doc). ``status``:
    ``ratio`` (``ratio`` = t_forward / t_backward at the ``target`` error, ``spread`` [lo, hi] from the cells'
    min–max times: forward min / backward max … forward max / backward min; ``bound`` None when both times are
    interpolated, else ``lower``/``upper``/``unbracketed`` with ``note``: :func:`_fvb_bound`), ``no-ratio`` (delta
    BSDFs: ``reason`` and ``plateau``) or ``missing`` (a curve was not measured: ``reason``)."""
    _, forward, backward = forward_backward() or ("", "forward", "backward")
    fwd = _fvb_curve(scene, forward, metric)
    bwd = _fvb_curve(scene, backward, metric)
    out: dict[str, Any] = {"metric": metric, "forward": fwd, "backward": bwd, "ratio": None, "spread": None,
                           "target": None, "times": None, "plateau": None, "reason": "", "bound": None,
                           "note": ""}
    delta = scene.get("delta_bsdfs") or []
    if delta:
        out["status"] = "no-ratio"
        out["reason"] = (f"delta BSDFs ({', '.join(delta)}: mirror, smooth glass or smooth coating in physical "
                         "mode): a light path cannot be connected from a delta BSDF to a pinhole camera, so "
                         "particle tracing converges to another image (what is seen in or through them is "
                         "missing)")
        if fwd:
            by_spp = sorted(fwd, key=lambda p: p["spp"] or 0)
            out["plateau"] = {"forward_first": by_spp[0], "forward_last": by_spp[-1],
                              "forward_best": min(fwd, key=lambda p: p["error"]),
                              "backward_best": min(bwd, key=lambda p: p["error"]) if bwd else None,
                              **plateau_reached(by_spp)}
        else:
            out["reason"] += (f"; no plateau to show: no measured {forward} cell (cut by the budget, failed, or "
                              "not swept: see the cut list)")
        return out
    if not fwd or not bwd:
        missing = [n for n, c in ((forward, fwd), (backward, bwd)) if not c]
        out["status"] = "missing"
        out["reason"] = (f"no measured {' and no '.join(missing)} cell (cut by the budget, failed, or not swept: "
                         "see the cut list)")
        return out
    target = max(min(p["error"] for p in fwd), min(p["error"] for p in bwd))
    times = {k: {"forward": time_at_error(fwd, target, k), "backward": time_at_error(bwd, target, k)}
             for k in ("median", "min", "max")}
    tf, tb = times["median"]["forward"], times["median"]["backward"]
    out["target"], out["times"] = target, times
    if tf is None or tb is None or tb <= 0:
        out["status"], out["reason"] = "missing", "a curve does not reach the common error"
        return out
    out["status"], out["ratio"] = "ratio", tf / tb
    f_lo, f_hi = times["min"]["forward"], times["max"]["forward"]
    b_lo, b_hi = times["min"]["backward"], times["max"]["backward"]
    if f_lo and f_hi and b_lo and b_hi:
        out["spread"] = [f_lo / b_hi, f_hi / b_lo]
    out["bound"], out["note"] = _fvb_bound(fwd, bwd, target, forward, backward)
    return out


#: The forward curve has flattened when its last step fell by less than this share of the 1/√spp fall (in log).
PLATEAU_FALL_SHARE = 0.5


def plateau_reached(by_spp: list[dict[str, Any]]) -> dict[str, Any]:
    """``reached``: whether the forward curve (points by spp) has stopped falling like Monte Carlo noise — its
    last step's error fell by less than :data:`PLATEAU_FALL_SHARE` of the 1/√spp fall, in log — and ``fall``,
    that share (None with fewer than two spp). A curve still falling at its last spp shows no plateau yet: the
    bias is hidden under the noise there (the budget cut the higher spp)."""
    pts = [p for p in by_spp if p.get("spp") and p["error"] > 0]
    if len(pts) < 2 or pts[-1]["spp"] <= pts[-2]["spp"]:
        return {"reached": None, "fall": None}
    a, b = pts[-2], pts[-1]
    fall = math.log(b["error"] / a["error"]) / math.log(math.sqrt(a["spp"] / b["spp"]))
    return {"reached": bool(fall < PLATEAU_FALL_SHARE), "fall": fall}


def _fvb_bound(fwd: list[dict[str, Any]], bwd: list[dict[str, Any]], target: float, forward: str = "forward",
               backward: str = "backward") -> tuple[str | None, str]:
    """Whether the ratio is a time-to-equal-error ratio (None) or only a bound: a curve whose cheapest cell is
    already at or below the target reached it no later than that cell, so its time is an upper bound —
    ``"lower"`` (backward's is: t_forward / t_backward is at least the ratio), ``"upper"`` (forward's is: at
    most) or ``"unbracketed"`` (both are: no bound either way). With ``note``, the sentence that says so
    (``forward``/``backward``: the two integrators' names)."""
    f0, b0 = fwd[0], bwd[0]
    f_first, b_first = f0["error"] <= target, b0["error"] <= target
    if not (f_first or b_first):
        return None, ""

    def cell(name: str, p: dict[str, Any]) -> str:
        return f"{name}'s cheapest cell (spp={p['spp']}, {FVB_METRIC} {p['error']:.3g})"

    if b_first and not f_first:
        return "lower", (f"{cell(backward, b0)} is already at or below the target {target:.3g}: backward needs at "
                         "most that cell's time, so forward is at least this many times slower (the curves do not "
                         "overlap within the swept spp)")
    if f_first and not b_first:
        return "upper", (f"{cell(forward, f0)} is already at or below the target {target:.3g}: forward needs at "
                         "most that cell's time, so the ratio is at most this")
    return "unbracketed", (f"both cheapest cells ({backward} {b0['error']:.3g}, {forward} {f0['error']:.3g}) are "
                           f"already at or below the target {target:.3g}: a ratio of two upper bounds, no bound "
                           "either way")
