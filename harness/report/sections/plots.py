"""Plots: PSNR and FLIP per scene per engine, time per engine (one plot per host); SVGs beside index.html."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from harness.report import plots as P

name = "plots"
title = "Plots"


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    """Writes the SVG files and lists them; None when there is no metric or timing to plot."""
    figures = []
    psnr = P.quality_plot(results, Path(results_dir) / "plot-psnr.svg", "psnr")
    if psnr:
        figures.append({"src": psnr.name, "alt": "PSNR per scene per engine",
                        "caption": "PSNR vs the reference per scene (higher = closer)"})
    flip = P.quality_plot(results, Path(results_dir) / "plot-flip.svg", "flip_mean")
    if flip:
        figures.append({"src": flip.name, "alt": "FLIP per scene per engine",
                        "caption": "Mean FLIP vs the reference per scene (lower = closer)"})
    timing = P.timing_plots(results, Path(results_dir))
    for host, path in timing:
        figures.append({"src": path.name, "alt": f"time per engine{' on ' + host if host else ''}",
                        "caption": "Median render time (solid) and whole process (pale) per engine"
                        + (f" — host {host}, not comparable with other hosts" if len(timing) > 1 else "")})
    return {"figures": figures} if figures else None
