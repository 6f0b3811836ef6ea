"""Throughput: Mrays/s per kernel and engine with the same-run ratios, the targets, the CI gate's verdict and
the object-count scaling plot (SVG). Reads ``bench.json`` (``results["sections"]["bench"]``, written by
``rtbench bench --output DIR``: pytest-benchmark's JSON plus an ``rtbench`` block)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

name = "bench"
title = "Throughput"


def _num(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def rows(data: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per benchmark, in the file's order."""
    out = []
    for b in data.get("benchmarks", []) if isinstance(data.get("benchmarks"), list) else []:
        e = b.get("extra_info") if isinstance(b, dict) and isinstance(b.get("extra_info"), dict) else {}
        out.append({"name": str(b.get("name", "")), "engine": str(e.get("engine", "")),
                    "kernel": str(e.get("kernel", "")), "objects": e.get("objects"), "rays": e.get("rays"),
                    "dtype": str(e.get("dtype", "")), "mrays": _num(e.get("mrays_per_s")),
                    "bound": _num(e.get("bound_mrays_per_s")), "fraction": _num(e.get("fraction_of_bound")),
                    "ratio_mitsuba": _num(e.get("ratio_to_mitsuba")),
                    "mitsuba_mrays": _num(e.get("mitsuba_mrays_per_s")),
                    "ratio_povray": _num(e.get("ratio_to_povray")),
                    "threads": e.get("threads"), "config": str(e.get("config", ""))})
    return out


def scaling_plot(table: list[dict[str, Any]], path: Path) -> Path | None:
    """Mrays/s against object count (log–log), one line per engine; None when there is nothing to plot."""
    series: dict[str, list[tuple[float, float]]] = {}
    for r in table:
        if r["kernel"] == "closest-hit" and r["mrays"] and isinstance(r["objects"], int):
            series.setdefault(r["engine"], []).append((float(r["objects"]), r["mrays"]))
    if not series:
        return None
    from harness.report import plots as P

    fig = P._figure(5.5, 3.4)
    ax = fig.add_subplot()
    colours = P.renderer_colours(sorted(series))
    for engine, pts in sorted(series.items()):
        pts.sort()
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=engine, color=colours.get(engine))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("spheres in the scene")
    ax.set_ylabel("closest-hit Mrays/s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return P.save_svg(fig, path)


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    from harness.report import load_section_json

    data = load_section_json(results_dir, results, "bench")
    if data is None:
        return None
    table = rows(data)
    if not table:
        return None
    block = data.get("rtbench") if isinstance(data.get("rtbench"), dict) else {}
    plot = scaling_plot(table, Path(results_dir) / "plot-bench-scaling.svg")
    machine = data.get("machine_info") if isinstance(data.get("machine_info"), dict) else {}
    cpu = machine.get("cpu") if isinstance(machine.get("cpu"), dict) else {}
    return {"rows": table, "targets": block.get("targets") or [], "comparison": block.get("comparison"),
            "plot": plot.name if plot else None, "datetime": data.get("datetime"),
            "cpu": cpu.get("brand_raw")}
