"""Stability envelope section: per engine and precision, the scales and distances within tolerance (table + SVG),
the mechanism behind each failure with its measured figure, and the pass/fail grid of every case.

Data: ``stability.json`` (schema ``rtbench.stability`` v1, written by :mod:`harness.stability.runner`), declared
in results.json as ``"sections": {"stability": "stability.json"}``. The plot ``plot-stability.svg`` (beside
index.html) has one horizontal bar per engine variant on three log axes: scale s, distance from the origin T,
and D/r of the smallest/farthest sphere drawn within 1 %; a bar spans the contiguous passing range, a cross
marks the first failing value.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from harness.report import load_section_json
from harness.report import plots as P

name = "stability"
title = "Numerical stability envelope"


def _fmt(x: Any) -> str:
    if x is None:
        return "—"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if v == 0:
        return "0"
    e = math.log10(abs(v))
    return f"1e{round(e):+d}".replace("+", "") if abs(e - round(e)) < 1e-9 else f"{v:.3g}"


def _span(env: dict[str, Any] | None, lo: str = "lo", hi: str = "hi") -> str:
    if not env:
        return "fails at the pivot"
    text = f"{_fmt(env[lo])} … {_fmt(env[hi])}"
    return text + (" (all tested)" if env.get("all_pass") else "")


def _rows(doc: dict[str, Any]) -> list[dict[str, Any]]:
    mech: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for m in doc.get("mechanisms", []):
        mech.setdefault((m["engine"], m["variant"]), []).append(m)
    rows = []
    for e in doc.get("envelope", []):
        tr = e.get("translation")
        cov = {}
        for fam in ("coverage_tiny", "coverage_far"):
            c = e.get(fam)
            cov[fam] = "—" if not c else (_fmt(c.get("min_ratio")) if c.get("min_ratio") is not None else "fails")
        rows.append(
            {
                "engine": e["engine"],
                "variant": e["variant"],
                "precision": e.get("precision") or "",
                "counts": e.get("counts", {}),
                "scale": _span(e.get("scale")),
                "scale_fail": ", ".join(
                    _fmt(x)
                    for x in ((e.get("scale") or {}).get("fail_below"), (e.get("scale") or {}).get("fail_above"))
                    if x is not None
                ),
                "translation": "fails at 0"
                if not tr
                else f"≤ {_fmt(tr['hi'])}" + (" (all)" if tr.get("all_pass") else ""),
                "translation_fail": _fmt(tr.get("fail_above")) if tr and tr.get("fail_above") else "",
                "tiny": cov["coverage_tiny"],
                "far": cov["coverage_far"],
                "mechanisms": mech.get((e["engine"], e["variant"]), []),
            }
        )
    return rows


def _grid(doc: dict[str, Any]) -> dict[str, Any]:
    cols = [(v["engine"], v["variant"]) for v in doc.get("variants", [])]
    res = {(r["engine"], r["variant"], r["case"]): r for r in doc.get("results", [])}
    rows = []
    for c in doc.get("cases", []):
        cells = []
        for eng, var in cols:
            r = res.get((eng, var, c["id"]))
            if r is None:
                cells.append({"status": None, "title": "not run", "error": ""})
                continue
            mech = r.get("mechanism") or {}
            tip = r.get("summary") or r.get("reason") or ""
            if mech:
                tip += f" — {mech.get('name')}: {mech.get('figure')}"
            err = r.get("error")
            cells.append(
                {
                    "status": r["status"],
                    "title": tip,
                    "error": "" if err is None or isinstance(err, str) else f"{float(err):.2g}",
                }
            )
        rows.append(
            {
                "id": c["id"],
                "family": c["family"],
                "description": c["description"],
                "tolerance": ", ".join(f"{k} ≤ {_fmt(v)}" for k, v in c.get("tolerance", {}).items()),
                "cells": cells,
            }
        )
    return {"columns": [{"engine": e, "variant": v} for e, v in cols], "rows": rows}


def envelope_plot(doc: dict[str, Any], path: Path) -> Path | None:
    """Three panels (scale, distance from origin, D/r), one bar per engine variant; None without envelopes."""
    envs = doc.get("envelope", [])
    if not envs:
        return None
    fig = P._figure(10.5, 0.32 * len(envs) + 1.4)
    axes = fig.subplots(1, 3, sharey=True)
    labels = [f"{e['engine']} {e['variant']}" if e["variant"] != "default" else e["engine"] for e in envs]
    colours = P.renderer_colours(list(dict.fromkeys(e["engine"] for e in envs)))

    def bar(ax: Any, y: int, lo: float | None, hi: float | None, fail: list[float | None], colour: str) -> None:
        if lo is not None and hi is not None:
            ax.plot([lo, hi], [y, y], color=colour, lw=6, solid_capstyle="butt")
        for f in fail:
            if f is not None:
                ax.plot([f], [y], marker="x", color="#cf222e", ms=7, mew=2)

    for y, e in enumerate(envs):
        col = colours[e["engine"]]
        s = e.get("scale") or {}
        bar(axes[0], y, s.get("lo"), s.get("hi"), [s.get("fail_below"), s.get("fail_above")], col)
        t = e.get("translation") or {}
        bar(axes[1], y, 1e1 if t else None, t.get("hi") if t else None, [t.get("fail_above")], col)
        for fam, k in (("coverage_tiny", 0.0), ("coverage_far", 0.25)):
            c = e.get(fam) or {}
            mr = c.get("min_ratio")
            bar(
                axes[2],
                y + k,
                1e2 if mr else None,
                1.0 / mr if mr else None,
                [1.0 / c["fail_at"] if c.get("fail_at") else None],
                col if fam == "coverage_tiny" else "#8c959f",
            )
    for ax, label, lim in (
        (axes[0], "scene scale s", (3e-7, 3e6)),
        (axes[1], "distance from origin T", (5, 3e6)),
        (axes[2], "D/r (colour: r shrinks, D = 1; grey: D grows, r = 1)", (50, 3e8)),
    ):
        ax.set_xscale("log")
        ax.set_xlim(*lim)
        ax.set_xlabel(label)
    axes[0].set_yticks(range(len(envs)), labels)
    axes[0].invert_yaxis()
    fig.suptitle("Range within tolerance (bar) and first failure (×)", fontsize=10)
    return P.save_svg(fig, path)


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    doc = load_section_json(results_dir, results, "stability")
    if doc is None or doc.get("schema") != "rtbench.stability":
        return None
    plot = envelope_plot(doc, Path(results_dir) / "plot-stability.svg")
    prov = doc.get("provenance", {})
    degenerate = doc.get("degenerate", [])
    return {
        "rows": _rows(doc),
        "grid": _grid(doc),
        "plot": plot.name if plot else None,
        "degenerate": degenerate,
        "degenerate_pass": sum(1 for d in degenerate if d["status"] == "pass"),
        "quick": bool(prov.get("quick")),
        "date": prov.get("date", ""),
        "elapsed": prov.get("elapsed_s"),
        "engines": doc.get("engines", {}),
    }
