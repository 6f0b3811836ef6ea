"""Matplotlib SVG plots for the report (Agg/SVG canvases only, no pyplot state, no display needed).

Every function writes one ``.svg`` atomically and returns its path, or returns None when there is nothing to
plot. Text stays text in the SVG (``svg.fonttype = none``) so files are small and sharp; output is
deterministic (fixed hash salt, no date) so rebuilding an unchanged report changes no plot file.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # before anything else of matplotlib: never a GUI backend

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from harness.report.model import number, records_by_host, reference_renderer  # noqa: E402

#: one colour per renderer position (colour-blind-safe Okabe–Ito order)
PALETTE = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#000000"]

_RC = {"svg.fonttype": "none", "svg.hashsalt": "rtbench", "font.size": 8.5, "axes.titlesize": 9.5,
       "axes.spines.top": False, "axes.spines.right": False, "axes.grid": True, "grid.alpha": 0.3,
       "grid.linewidth": 0.6, "axes.axisbelow": True, "legend.frameon": False,
       "font.family": ["DejaVu Sans", "sans-serif"]}

def renderer_colours(renderers: Sequence[str]) -> dict[str, str]:
    """A stable colour per renderer (by column position)."""
    return {r: PALETTE[i % len(PALETTE)] for i, r in enumerate(renderers)}


def save_svg(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as SVG at ``path`` atomically (temp file in the same directory, then ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".svg", dir=path.parent)
    os.close(fd)
    try:
        with matplotlib.rc_context(_RC):
            fig.savefig(tmp, format="svg", metadata={"Date": None, "Creator": "rtbench"}, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _figure(width: float, height: float) -> Figure:
    with matplotlib.rc_context(_RC):
        return Figure(figsize=(width, height), layout="constrained")


def _grouped_bars(ax: Any, groups: list[str], series: dict[str, list[float | None]], colours: dict[str, str],
                  labels: dict[str, list[str]] | None = None) -> None:
    n = max(len(series), 1)
    width = 0.8 / n
    for i, (name, values) in enumerate(series.items()):
        xs = [g + (i - (n - 1) / 2) * width for g in range(len(groups))]
        present = [(x, v) for x, v in zip(xs, values, strict=True) if v is not None]
        if not present:
            continue
        bars = ax.bar([x for x, _ in present], [v for _, v in present], width * 0.92, label=name,
                      color=colours[name])
        if labels:
            texts = [t for t, v in zip(labels[name], values, strict=True) if v is not None]
            ax.bar_label(bars, texts, fontsize=7, padding=1.5)
    ax.set_xticks(range(len(groups)), [_tick(g) for g in groups])
    ax.grid(axis="x", visible=False)


def _tick(text: str, width: int = 12, n: int = 28) -> str:
    """A scene name as a tick label: cut at ``n`` characters, wrapped at a hyphen past ``width``."""
    text = text if len(text) <= n else text[: n - 1] + "…"
    if len(text) <= width:
        return text
    for sep in ("-", "_", " "):
        i = text.find(sep, len(text) // 3)
        if 0 < i < len(text) - 1:
            return text[: i + 1] + "\n" + text[i + 1:] if sep != " " else text[:i] + "\n" + text[i + 1:]
    return text


def _legend(ax: Any, n: int) -> None:
    """The engine legend in one row above the axes (keeps the plot area full width)."""
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.01), ncol=max(n, 1), fontsize=7.5, handlelength=1.2,
              columnspacing=1.0, borderaxespad=0.0)


def quality_plot(results: dict[str, Any], path: Path, metric: str) -> Path | None:
    """Grouped bars of ``metric`` ("psnr" or "flip_mean") per scene per engine (the reference is left out).

    An infinite PSNR (identical images) is drawn as a bar above the tallest finite one, labelled "∞".
    """
    ref = reference_renderer(results)
    engines = [r for r in results["renderers"] if r != ref]
    scenes = list(results["scenes"])
    lookup = {(r["scene"], r["renderer"]): r for r in results["records"]}
    series: dict[str, list[float | None]] = {}
    for e in engines:
        values = []
        for s in scenes:
            rec = lookup.get((s, e))
            values.append(number((rec["metrics"] or {}).get(metric)) if rec else None)
        if any(v is not None for v in values):
            series[e] = values
    if not series:
        return None
    finite = [v for vs in series.values() for v in vs if v is not None and not math.isinf(v)]
    top = max([*finite, 0.0])
    labels: dict[str, list[str]] = {}
    has_inf = any(v is not None and math.isinf(v) for vs in series.values() for v in vs)
    if has_inf:
        top = max(top * 1.1, 60.0 if metric == "psnr" else top)
    for e, vs in series.items():
        labels[e] = ["∞" if v is not None and math.isinf(v) else "" for v in vs]
        series[e] = [top if v is not None and math.isinf(v) else v for v in vs]
    fig = _figure(max(3.6, 0.8 + 1.0 * len(scenes)), 2.5)
    ax = fig.add_subplot()
    _grouped_bars(ax, scenes, series, renderer_colours(results["renderers"]), labels if has_inf else None)
    ax.set_ylabel("PSNR [dB]" if metric == "psnr" else "mean FLIP")
    ax.set_ylim(0, (top or 1.0) * 1.15)
    _legend(ax, len(series))
    return save_svg(fig, path)


def timing_plot(results: dict[str, Any], path: Path, records: list[dict[str, Any]], host: str) -> Path | None:
    """Render-only (solid) and whole-process (pale, behind) median times per scene per engine, log scale.

    Only the records of one ``host`` are drawn: times from different machines are never set side by side.
    """
    scenes = [s for s in results["scenes"] if any(r["scene"] == s for r in records)]
    engines = [e for e in results["renderers"] if any(r["renderer"] == e for r in records)]
    lookup = {(r["scene"], r["renderer"]): r for r in records}

    def med(rec: dict[str, Any] | None, key: str) -> float | None:
        t = rec["timing"][key] if rec else None
        v = t["median"] if t else None
        return v if v is not None and v > 0 else None

    render = {e: [med(lookup.get((s, e)), "render_s") for s in scenes] for e in engines}
    wall = {e: [med(lookup.get((s, e)), "wall_s") for s in scenes] for e in engines}
    if not any(v for vs in [*render.values(), *wall.values()] for v in vs):
        return None
    colours = renderer_colours(results["renderers"])
    fig = _figure(max(3.6, 0.8 + 1.0 * len(scenes), 1.2 * len(engines)), 2.5)
    ax = fig.add_subplot()
    n = max(len(engines), 1)
    width = 0.8 / n
    for i, e in enumerate(engines):
        xs = [g + (i - (n - 1) / 2) * width for g in range(len(scenes))]
        w = [(x, v) for x, v in zip(xs, wall[e], strict=True) if v]
        r = [(x, v) for x, v in zip(xs, render[e], strict=True) if v]
        if w:
            ax.bar([x for x, _ in w], [v for _, v in w], width * 0.92, color=colours[e], alpha=0.3)
        if r:
            ax.bar([x for x, _ in r], [v for _, v in r], width * 0.92, color=colours[e], label=e)
    ax.set_yscale("log")
    lows = [v for vs in [*render.values(), *wall.values()] for v in vs if v]
    ax.set_ylim(min(lows) / 2.5, max(lows) * 1.6)
    ax.set_xticks(range(len(scenes)), [_tick(s) for s in scenes])
    ax.grid(axis="x", visible=False)
    ax.set_ylabel("median time [s], log")
    _legend(ax, len(engines))
    return save_svg(fig, path)


def timing_plots(results: dict[str, Any], results_dir: Path,
                 stem: str = "plot-time") -> list[tuple[str, Path]]:
    """One timing plot per host: [(host, path)]."""
    out = []
    groups = records_by_host(results["records"])
    for i, (host, recs) in enumerate(groups):
        name = f"{stem}.svg" if len(groups) == 1 else f"{stem}-{i + 1}.svg"
        p = timing_plot(results, Path(results_dir) / name, recs, host)
        if p:
            out.append((host, p))
    return out
