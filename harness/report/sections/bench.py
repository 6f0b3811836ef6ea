"""Throughput: the gate's table (Mrays/s, × DRAM bound, × compute, × the kernel peer, × base with their spreads and the
verdict per benchmark and thread configuration), the targets, the object-count and mesh scaling plots and the history
trend of every gated figure by commit, grouped by CPU model. Reads ``bench.json``
(``results["sections"]["bench"]``, written by ``rtbench bench --output DIR``: pytest-benchmark's JSON plus the
``rtbench`` block of :func:`harness.bench.gate.summary`, which carries the rows and the history records)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

name = "bench"
title = "Throughput"


def _num(value: Any) -> float | None:
    if isinstance(value, int | float) and not isinstance(value, bool) and not math.isnan(value):
        return float(value)
    return None


def _med(value: Any) -> float | None:
    return _num(value.get("median")) if isinstance(value, dict) else _num(value)


def rows(block: dict[str, Any]) -> list[dict[str, Any]]:
    """The display rows of the ``rtbench`` block's ``rows`` (missing or malformed fields become None)."""
    out = []
    for r in block.get("rows") or []:
        if not isinstance(r, dict):
            continue
        mrays = r.get("mrays") if isinstance(r.get("mrays"), dict) else {}
        x_base = r.get("x_base") if isinstance(r.get("x_base"), dict) else {}
        verdict = r.get("verdict") if isinstance(r.get("verdict"), dict) else {}
        out.append({"name": str(r.get("name", "")), "benchmark": str(r.get("benchmark", "")),
                    "thread_config": str(r.get("thread_config", "")), "clock": str(r.get("clock", "")),
                    "kernel": str(r.get("kernel", "")), "objects": r.get("objects"), "rays": r.get("rays"),
                    "dtype": str(r.get("dtype", "")), "mrays": _med(mrays), "mrays_q25": _num(mrays.get("q25")),
                    "mrays_q75": _num(mrays.get("q75")), "x_bound": _med(r.get("x_bound")),
                    "x_bound_q25": _num((r.get("x_bound") or {}).get("q25")),
                    "x_bound_q75": _num((r.get("x_bound") or {}).get("q75")),
                    "x_peer_q25": _num((_old(r, "x_peer_spread", "x_mitsuba_spread") or {}).get("q25")),
                    "x_peer_q75": _num((_old(r, "x_peer_spread", "x_mitsuba_spread") or {}).get("q75")),
                    "x_compute": _num(r.get("x_compute")), "x_peer": _num(_old(r, "x_peer", "x_mitsuba")),
                    "peer": str(r.get("peer") or ""),
                    "x_frame_peer": _num(_old(r, "x_frame_peer", "x_povray")), "x_base": _med(x_base),
                    "x_base_q25": _num(x_base.get("q25")), "x_base_q75": _num(x_base.get("q75")),
                    "x_embreex": _med(r.get("x_embreex")), "build_s": _num(r.get("build_s")),
                    "p": _num(verdict.get("p")), "status": str(r.get("status", "")),
                    "reason": str(r.get("reason", "")), "bound_note": str(r.get("bound_note", "")),
                    "gated": bool(verdict)})
    return out


def _old(row: dict[str, Any], key: str, before: str) -> Any:
    """``row[key]``, or in a bench.json written before the peers came from the registry, ``row[before]``
    (``x_mitsuba``, ``x_mitsuba_spread``, ``x_povray``: the same figures under the peers' names of then)."""
    return row[key] if key in row else row.get(before)


def _log_log(ax: Any, xlabel: str, ylabel: str, legend: bool = True) -> None:
    """Both axes logarithmic, labelled, a light grid, the legend small."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    if legend:
        ax.legend(fontsize=6)


def scaling_plot(table: list[dict[str, Any]], path: Path) -> Path | None:
    """Closest-hit Mrays/s against sphere count (log–log): the reference per thread configuration and, where the
    peer ran, the kernel peer on the same rays; None when there is nothing to plot."""
    series: dict[str, list[tuple[float, float]]] = {}
    peers: set[str] = set()  # the peer's series are drawn dashed
    for r in table:
        if r["kernel"] != "closest-hit" or not r["mrays"] or not isinstance(r["objects"], int):
            continue
        series.setdefault(f"reference ({r['thread_config']} thr.)", []).append((float(r["objects"]), r["mrays"]))
        if r["x_peer"]:
            label = f"{r['peer'] or 'peer'} ({r['thread_config']} thr.)"
            peers.add(label)
            series.setdefault(label, []).append((float(r["objects"]), r["mrays"] / r["x_peer"]))
    if not series:
        return None
    from harness.report import plots as P

    fig = P._figure(5.5, 3.4)
    ax = fig.add_subplot()
    for label, pts in sorted(series.items()):
        pts.sort()
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=label,
                linestyle="--" if label in peers else "-")
    _log_log(ax, "spheres in the scene", "closest-hit Mrays/s")
    return P.save_svg(fig, path)


def _ray_kind(benchmark: str) -> str:
    """``coherent`` of ``mesh[20k-coherent]`` (the rays a mesh benchmark traces)."""
    inner = benchmark.partition("[")[2].rstrip("]")
    return inner.rpartition("-")[2] or inner


def mesh_scaling_series(table: list[dict[str, Any]]) -> tuple[dict[str, list[tuple[float, float]]], dict[str, str],
                                                                dict[float, float]]:
    """What :func:`mesh_scaling_plot` draws: label → [(triangles, Mrays/s)] — the reference per ray kind and thread
    configuration, the kernel peer (the reference's Mrays/s ÷ × peer) and embreex (÷ × embreex) on the same
    rays —, label → line style, and triangles → the reference's build time (the fastest of its rows: the build is
    parallel, so the all-cores worker's)."""
    series: dict[str, list[tuple[float, float]]] = {}
    style: dict[str, str] = {}
    build: dict[float, float] = {}
    for r in table:
        if r["kernel"] != "mesh-closest" or not r["mrays"] or not isinstance(r["objects"], int):
            continue
        n, kind, cfg = float(r["objects"]), _ray_kind(r["benchmark"]), r["thread_config"]
        for label, x, line in (("reference", 1.0, "-"), (r["peer"] or "peer", r["x_peer"], "--"),
                               ("embreex", r["x_embreex"], ":")):
            if x:
                key = f"{label} {kind} ({cfg} thr.)"
                series.setdefault(key, []).append((n, r["mrays"] / x))
                style[key] = line
        if r["build_s"]:
            build[n] = min(build.get(n, math.inf), r["build_s"])
    for pts in series.values():
        pts.sort()
    return series, style, build


def mesh_scaling_plot(table: list[dict[str, Any]], path: Path) -> Path | None:
    """Two panels against the mesh's triangle count (log–log): closest-hit Mrays/s of the reference per ray kind
    and thread configuration, with the kernel peer (dashed) and embreex (dotted) on the same rays where they
    ran; and the reference's build time of the mesh (pack + BVH, wall seconds). None without mesh rows."""
    series, style, build = mesh_scaling_series(table)
    if not series:
        return None
    from harness.report import plots as P

    fig = P._figure(9.5, 3.4)
    ax, bx = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    # one colour per ray kind and thread configuration, one line style per engine
    colours = {k: f"C{i}" for i, k in enumerate(sorted({lb.partition(" ")[2] for lb in series}))}
    for label, pts in sorted(series.items()):
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=label, linestyle=style[label],
                color=colours[label.partition(" ")[2]])
    _log_log(ax, "triangles in the mesh", "closest-hit Mrays/s")
    if build:
        ns = sorted(build)
        bx.plot(ns, [build[n] for n in ns], marker="o", label="reference: pack + BVH build")
        _log_log(bx, "triangles in the mesh", "build time (s, wall)")
    else:
        bx.text(0.5, 0.5, "no build time in this bench.json", ha="center", va="center", transform=bx.transAxes)
        bx.set_xlabel("triangles in the mesh")
        bx.set_ylabel("build time (s, wall)")
    return P.save_svg(fig, path)


def trend_plot(block: dict[str, Any], path: Path) -> Path | None:
    """Small multiples, one per benchmark row: Mrays/s by commit (history order), one line per CPU model. None
    with fewer than two records of this configuration."""
    from harness.bench import history as bench_history

    records = (block.get("history") or {}).get("records") or []
    trend = bench_history.trend(records, str(block.get("config", "quick")))
    trend = {n: cpus for n, cpus in trend.items() if any(len(s) >= 2 for s in cpus.values())}
    if not trend:
        return None
    from harness.report import plots as P

    names = sorted(trend)
    cols = 4
    nrows = math.ceil(len(names) / cols)
    fig = P._figure(11.0, 2.1 * nrows)
    for k, n in enumerate(names):
        ax = fig.add_subplot(nrows, cols, k + 1)
        for cpu, pts in sorted(trend[n].items()):
            ax.plot(range(len(pts)), [p[1] for p in pts], marker=".", label=cpu)
            ax.set_xticks(range(len(pts)), [p[0] for p in pts], rotation=60, fontsize=5)
        ax.set_title(n, fontsize=7)
        ax.tick_params(axis="y", labelsize=6)
        ax.grid(True, alpha=0.3)
        if k == 0:
            ax.legend(fontsize=5)
    fig.supylabel("Mrays/s")
    return P.save_svg(fig, path)


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    from harness.report import load_section_json

    data = load_section_json(results_dir, results, "bench")
    if data is None:
        return None
    block = data.get("rtbench") if isinstance(data.get("rtbench"), dict) else {}
    table = rows(block)
    if not table:
        return None
    plot = scaling_plot(table, Path(results_dir) / "plot-bench-scaling.svg")
    mesh_plot = mesh_scaling_plot(table, Path(results_dir) / "plot-bench-mesh-scaling.svg")
    trend = trend_plot(block, Path(results_dir) / "plot-bench-trend.svg")
    base = block.get("base") if isinstance(block.get("base"), dict) else None
    peer = next((r["peer"] for r in table if r["peer"]), "peer")
    return {"rows": table, "peer": peer, "targets": block.get("targets") or [], "base": base,
            "failed": block.get("failed"),
            "config": block.get("config"), "plot": plot.name if plot else None,
            "mesh_plot": mesh_plot.name if mesh_plot else None,
            "trend": trend.name if trend else None, "datetime": data.get("datetime"), "cpu": block.get("cpu"),
            "cores": block.get("cores"), "min_effect": block.get("min_effect"), "alpha": block.get("alpha"),
            "history_path": (block.get("history") or {}).get("path")}
