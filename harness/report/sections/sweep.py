"""Speed–accuracy sweep section: error vs time per scene (SVG), Pareto fronts, time-to-reach tables, cuts.

Data: ``sweep.json`` (schema ``rtbench.sweep`` v1, written by :mod:`harness.sweep`), declared in results.json as
``"sections": {"sweep": "sweep.json"}``. One SVG per scene (``plot-sweep-<scene id>.svg`` beside index.html)
with two panels: against the lecture truth (lecture-model engines) and against the physical truth (every
engine; the lecture truth as a star). Time on x (log), mean FLIP on y (log), horizontal bars min–max of the
runs, the FLIP Pareto front as a black step line; a series (``Cell.series``, e.g. ``ptracer``) is its own curve
(dashed). The forward-vs-backward table (:func:`harness.sweep.forward_vs_backward`) lists every scene: the
time-to-equal-error ratio t_forward / t_backward with its spread, or why there is none and the plateau.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from harness import engines as E
from harness.report import load_section_json
from harness.report import plots as P
from harness.report.model import number, slug

name = "sweep"
title = "Speed–accuracy sweep"

#: Values below this are drawn at it on the log axes (identical images have FLIP 0; POV-Ray times are in ms).
FLOOR = 1e-5


def _t(c: dict[str, Any]) -> dict[str, float | None]:
    t = c.get("time") or {}
    return {"median": number(t.get("median")), "min": number(t.get("min")), "max": number(t.get("max"))}


def _flip(c: dict[str, Any], plane: str) -> float | None:
    return number(((c.get("errors") or {}).get(plane) or {}).get("flip_mean"))


def _plane_axis(ax: Any, scene: dict[str, Any], plane: str, colours: dict[str, str], time_label: str) -> bool:
    cells = [c for c in scene["cells"] if c["status"] == "ok" and _flip(c, plane) is not None
             and _t(c)["median"] is not None]
    truth = (scene.get("truths") or {}).get("lecture")
    extra = []
    if plane == "physical" and truth and truth.get("status") == "ok" and _flip(truth, plane) is not None:
        extra.append(truth)
    if not cells and not extra:
        ax.set_axis_off()
        ax.text(0.5, 0.5, f"no {plane} truth", ha="center", va="center", transform=ax.transAxes)
        return False
    engines = [r for r in E.names() if any(c["renderer"] == r for c in cells)]
    engines += sorted({c["renderer"] for c in cells} - set(engines))
    for r, series in [(r, sv) for r in engines
                      for sv in dict.fromkeys(c.get("series", "") for c in cells if c["renderer"] == r)]:
        mine = [c for c in cells if c["renderer"] == r and c.get("series", "") == series]
        name = f"{r} {series}" if series else r
        for axis_kind, filled in (("main", True), ("other", False)):
            sel = [c for c in mine if (c["axis"] == "main") == (axis_kind == "main")]
            if not sel:
                continue
            xs = [max(FLOOR, _t(c)["median"]) for c in sel]  # type: ignore[type-var]
            ys = [max(FLOOR, _flip(c, plane)) for c in sel]  # type: ignore[type-var]
            lo = [max(0.0, x - max(FLOOR, _t(c)["min"] or x)) for x, c in zip(xs, sel, strict=True)]
            hi = [max(0.0, max(FLOOR, _t(c)["max"] or x) - x) for x, c in zip(xs, sel, strict=True)]
            fmt = ("s--" if series else "o-") if filled else "o"
            ax.errorbar(xs, ys, xerr=[lo, hi], fmt=fmt, ms=4 if filled else 4.5,
                        lw=1.0 if filled else 0, elinewidth=0.8, capsize=1.5, color=colours[r],
                        mfc=colours[r] if filled else "white", label=name if filled else None, alpha=0.95)
    for t in extra:
        ax.plot([max(FLOOR, _t(t)["median"] or FLOOR)], [max(FLOOR, _flip(t, plane))], "*", ms=10,  # type: ignore[type-var]
                color="#444444", label="lecture truth")
        ax.axhline(max(FLOOR, _flip(t, plane)), color="#444444", lw=0.6, ls=":")  # type: ignore[type-var]
    front_ids = set((scene.get("fronts") or {}).get(plane, {}).get("flip_mean", []))
    front = sorted((max(FLOOR, _t(c)["median"]), max(FLOOR, _flip(c, plane)))  # type: ignore[type-var]
                    for c in cells + extra if c["id"] in front_ids)
    if front:
        ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="black", lw=1.4, alpha=0.6,
                label="Pareto front", zorder=0)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"{time_label} [s] (median, bars min–max)")
    ax.set_ylabel(f"mean FLIP vs {plane} truth")
    ax.set_title(f"against the {plane} truth")
    ax.legend(fontsize=7, loc="best")
    return True


def scene_plot(scene_name: str, scene: dict[str, Any], path: Path, time_label: str) -> Path | None:
    """The two-panel error–time SVG of one scene, or None when nothing was measured."""
    colours = P.renderer_colours(list(E.names()))
    fig = P._figure(7.6, 3.1)
    axes = fig.subplots(1, 2)
    drawn = [_plane_axis(ax, scene, plane, colours, time_label) for ax, plane in zip(axes, ("lecture", "physical"),
                                                                                    strict=True)]
    if not any(drawn):
        return None
    fig.suptitle(scene_name, fontsize=9.5)
    return P.save_svg(fig, path)


def _fmt_ms(v: Any) -> str:
    x = number(v)
    if x is None:
        return "—"
    return f"{x * 1000:.3g} ms" if x < 1 else f"{x:.3g} s"


def _fvb_row(sname: str, f: dict[str, Any] | None) -> dict[str, Any]:
    """One row of the forward-vs-backward table (see :func:`harness.sweep.forward_vs_backward`)."""
    if not f:
        return {"scene": sname, "status": "missing", "reason": "not analysed (an older sweep.json)"}
    row: dict[str, Any] = {"scene": sname, "status": f.get("status"), "reason": f.get("reason", ""),
                           "metric": f.get("metric", "rmse"), "ratio": f.get("ratio"), "spread": f.get("spread"),
                           "target": f.get("target"), "t_fwd": None, "t_bwd": None, "plateau": None,
                           "bound": f.get("bound"), "note": f.get("note") or "",
                           "curve": ", ".join(f"{p['spp']}: {p['error']:.3g}" for p in
                                              sorted(f.get("forward") or [], key=lambda p: p["spp"] or 0))}
    times = (f.get("times") or {}).get("median") or {}
    row["t_fwd"], row["t_bwd"] = _fmt_ms(times.get("forward")), _fmt_ms(times.get("backward"))
    pl = f.get("plateau")
    if pl:
        bb = pl.get("backward_best")
        row["plateau"] = {"last": pl["forward_last"], "first": pl["forward_first"], "backward": bb,
                          "reached": pl.get("reached"), "fall": pl.get("fall"),
                          "last_time": _fmt_ms(pl["forward_last"]["time"]["median"]),
                          "backward_time": _fmt_ms(bb["time"]["median"]) if bb else "—"}
    return row


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    """Writes one SVG per scene and returns the template's variables; None without sweep data."""
    data = load_section_json(Path(results_dir), results, "sweep")
    if data is None or data.get("schema") != "rtbench.sweep":
        return None
    cfg = data.get("config") or {}
    time_label = cfg.get("time_metric", "render_s")
    taken: set[str] = set()
    scenes = []
    targets = [f"{x:g}" for x in cfg.get("flip_targets", (0.1, 0.05, 0.01))]
    for sname, s in (data.get("scenes") or {}).items():
        sid = slug(f"sweep-{sname}", taken)
        fig = scene_plot(sname, s, Path(results_dir) / f"plot-{sid}.svg", time_label)
        ttr = []
        for plane in ("lecture", "physical"):
            for r, row in ((s.get("time_to_reach") or {}).get(plane) or {}).items():
                ttr.append({"plane": plane, "renderer": r, "cells": [
                    None if row.get(x) is None else {"time": _fmt_ms(row[x]["time"]), "label": row[x]["label"]}
                    for x in targets]})
        statuses: dict[str, int] = {}
        for c in s.get("cells", []):
            statuses[c["status"]] = statuses.get(c["status"], 0) + 1
        problems = [c for c in s.get("cells", []) if c["status"] in ("error", "skipped")]
        truths = []
        for plane, t in (s.get("truths") or {}).items():
            noise = (t.get("noise") or {}).get("sigma") if isinstance(t.get("noise"), dict) else None
            truths.append({"plane": plane, "label": f"{t['renderer']} {t['label']}", "status": t["status"],
                           "reason": t.get("reason", ""), "time": _fmt_ms((t.get("time") or {}).get("median")),
                           "image": t.get("image"), "noise": noise})
        lv = s.get("lecture_vs_path")
        scenes.append({"name": sname, "id": sid, "plot": fig.name if fig else None, "ttr": ttr,
                       "statuses": statuses, "problems": problems, "truths": truths,
                       "width": s.get("width"), "height": s.get("height"),
                       "lvp": None if not lv else {
                           "lecture": lv["lecture_best"], "lecture_time": _fmt_ms(lv["lecture_best"]["time"]),
                           "beat": lv["path_beats_it"],
                           "beat_time": _fmt_ms((lv["path_beats_it"] or {}).get("time")),
                           "best": lv["path_best"], "best_time": _fmt_ms(lv["path_best"]["time"])}})
    fvb = [_fvb_row(sname, s.get("forward_vs_backward")) for sname, s in (data.get("scenes") or {}).items()]
    counts = {p: (data.get("front_counts") or {}).get(p, []) for p in ("lecture", "physical")}
    n_scenes = len(scenes)
    hosts = (data.get("provenance") or {}).get("hosts") or []
    engines = []
    for r, e in (data.get("engines") or {}).items():
        cm = e.get("cost_model") or {}
        engines.append({"name": r, "knobs": e.get("knobs") or [], "lecture_model": e.get("lecture_model"),
                        "overhead": _fmt_ms(cm.get("overhead_s")) if cm else "—",
                        "rate": (f"{1.0 / cm['s_per_unit'] / 1e6:.3g} M units/s"
                                 if cm and cm.get("s_per_unit") and math.isfinite(cm["s_per_unit"]) else "—"),
                        "available": (e.get("info") or {}).get("available", True),
                        "reason": (e.get("info") or {}).get("reason", "")})
    return {"cfg": cfg, "truths_doc": data.get("truths") or {}, "scenes": scenes, "targets": targets,
            "counts": counts, "n_scenes": n_scenes, "cut": (data.get("plan") or {}).get("cut", []),
            "plan": data.get("plan") or {}, "notes": data.get("notes") or [], "run": data.get("run") or {},
            "hosts": hosts, "engines": engines, "fmt_ms": _fmt_ms, "fvb": fvb}
