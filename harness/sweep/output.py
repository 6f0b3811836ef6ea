"""The files a sweep writes: ``sweep.json`` (schema ``rtbench.sweep`` v1, :func:`sweep_document`; docs/TEAM.md
lists its additive fields) and ``sweep.csv`` (one row per cell × truth, :func:`to_csv`), both written atomically,
``sweep/<scene>/truth-*.png``, and ``"sweep": "sweep.json"`` in results.json's sections
(:func:`register_section`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from harness import engines
from harness import results as res
from harness.cache import copy_atomic
from harness.sweep.analysis import ERROR_METRICS, FLIP_TARGETS, analyse
from harness.sweep.grid import MAX_KNOB_VALUES, Cell
from harness.sweep.specs import PLANES, engine_axes, lecture_truth, physical_truth_renderer

if TYPE_CHECKING:
    from harness.sweep.run import Sweep

SCHEMA = "rtbench.sweep"
SCHEMA_VERSION = 1


def sweep_document(sweep: Sweep) -> dict[str, Any]:
    """The ``sweep.json`` document of a finished run (:func:`~harness.sweep.analysis.analyse` fills the per-scene
    analysis)."""
    prov = res.provenance(sweep.o.command, sweep.o.jobs, sweep.render_threads, sweep.o.executor)
    hosts = sorted({c.meta.get("host") for c in sweep.all_cells() if c.meta.get("host")})
    prov["hosts"] = hosts
    prov["engines"] = sweep.engine_info
    physical = physical_truth_renderer()
    delta_materials = (engines.hook(physical, "delta_bsdfs") if physical else None) or (lambda _s: [])

    scenes_doc: dict[str, Any] = {}
    for s in sweep.scenes:
        truths = {}
        for plane, c in sweep.truths.get(s.name, {}).items():
            d = cell_dict(c, sweep.o.time_metric)
            if c.status == "ok":
                rel = Path("sweep") / s.name / f"truth-{plane}.png"
                try:
                    copy_atomic(Path(c.meta["dir"]) / "image.png", sweep.outdir / rel)
                    d["image"] = str(rel)
                except OSError:
                    d["image"] = None
                noise = (c.meta.get("extra") or {}).get("noise")
                d["noise"] = noise
            truths[plane] = d
        scenes_doc[s.name] = {"file": str(s.source) if s.source else None, "hash": s.content_hash(),
                              "width": s.camera.width, "height": s.camera.height, "max_depth": s.max_depth,
                              "samples": s.camera.samples, "truths": truths,
                              "delta_bsdfs": delta_materials(s),
                              "cells": [cell_dict(c, sweep.o.time_metric) for c in sweep.cells
                                        if c.scene == s.name]}
    doc = {
        "schema": SCHEMA, "schema_version": SCHEMA_VERSION, "provenance": prov,
        "config": {
            "renderers": list(sweep.o.renderers), "size_scale": sweep.o.size_scale, "repeat": sweep.o.repeat,
            "jobs": sweep.o.jobs, "executor": sweep.o.executor, "budget_s": sweep.o.budget_s,
            "time_metric": sweep.o.time_metric, "error_metrics": list(ERROR_METRICS),
            "flip_targets": list(FLIP_TARGETS), "one_at_a_time": sweep.o.one_at_a_time,
            "grid": ("one knob at a time around each engine's defaults, plus the engine's main quality axis "
                     "(a full cartesian product is too big); depth knobs only below the scene's max_depth, "
                     f"at most {MAX_KNOB_VALUES} values"),
            "resolution": (f"scenes swept at {sweep.o.size_scale:g} × their resolution"
                           + (" (reduced)" if sweep.o.size_scale < 1 else "")),
            "timing": ("median (min–max) of the engine's own render_s over all runs of a cell (JIT/kernel "
                       "compilation is compile_s, never in render_s); wall_s = the whole engine call"),
            "comparable": "times are comparable only inside one run on one host",
            "axes": {r: {"main": s.main, "pivot": s.pivot, "pivot_for": s.pivot_for}
                     for r, s in engine_axes().items()},
        },
        "truths": {
            "lecture": {"renderer": lecture_truth()["renderer"], "samples": sweep.o.lecture_truth_samples,
                        "precision": lecture_truth()["precision"], "max_depth": "the scene's",
                        "description": (f"reference tracer at samples = {sweep.o.lecture_truth_samples} "
                                        f"({sweep.o.lecture_truth_samples}² rays per pixel), float64, the "
                                        "scene's max_depth: the converged lecture-model image")},
            "physical": {"renderer": physical_truth_renderer(), "spp": sweep.physical_truth_spp,
                         "max_depth": "the scene's (+1 path segment)", "choice": sweep.truth_choice,
                         "description": (f"Mitsuba physical mode (path tracing) at {sweep.physical_truth_spp} "
                                         "spp at the sweep resolution; its own noise (sigma) is the floor "
                                         "of the physical plane")},
        },
        "engines": {r: {"knobs": [{"name": k.name, "values": list(k.values), "trades": k.trades,
                                   "default": k.default} for k in sweep.knobs.get(r, [])],
                        "lecture_model": sweep._lecture_model(r),
                        "cost_model": sweep.costs[r].to_dict() if r in sweep.costs else None,
                        "info": sweep.engine_info.get(r)}
                    for r in dict.fromkeys([*sweep.o.renderers, *sweep.engine_info])},
        "scenes": scenes_doc,
        "plan": {**sweep.plan_info, "order": "the most important cells first; the budget drops the most "
                 "expensive cell of the (scene, engine) group with the largest estimated total first",
                 "cut": [{"scene": c.scene, "renderer": c.renderer, "label": c.label, "axis": c.axis,
                          "est_s": c.est_s, "reason": c.reason} for c in sweep.cells if c.status == "cut"],
                 "estimated_s": sum(c.est_s for c in sweep.all_cells() if c.status not in ("cut",)),
                 "calibration_scene": sweep.scenes[0].name if sweep.scenes else None,
                 "metrics_s_per_pair": sweep.metrics_cost_s},
        "notes": list(sweep.notes),
        "run": {"wall_s": sweep.elapsed(), "complete": True, **sweep.stats},
    }
    analyse(doc)
    return doc

def cell_dict(c: Cell, time_metric: str = "render_s") -> dict[str, Any]:
    """A cell as JSON (the ``cells`` entries of sweep.json)."""
    t = c.timing or {}
    return {"id": c.id, "renderer": c.renderer, "label": c.label, "knobs": c.knobs, "axis": c.axis,
            "series": c.series, "role": c.role, "status": c.status, "reason": c.reason, "settings": c.settings,
            "resolution_scale": c.resolution_scale, "runs": c.runs,
            "time": (t.get(time_metric) or None), "timing": t or None, "est_s": c.est_s,
            "errors": {p: c.errors.get(p) for p in PLANES}, "host": c.meta.get("host"),
            "worker": c.meta.get("worker"),
            "engine": {k: (c.meta.get("engine") or {}).get(k) for k in ("version", "variant")},
            "cache": {"key": c.key, "reused": c.cached}, "on_front": {}}


CSV_COLUMNS = ["scene", "renderer", "label", "axis", "role", "status", "reason", "plane", "flip_mean", "rmse",
               "delta_e2000_mean", "psnr", "time_median", "time_min", "time_max", "wall_median", "runs",
               "on_front", "est_s", "reused", "knobs"]


def to_csv(doc: dict[str, Any]) -> str:
    """One row per cell × truth (cells without errors: one row with an empty ``plane``)."""
    import csv
    import io
    import json

    buf = io.StringIO()
    w = csv.DictWriter(buf, CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for name, s in doc["scenes"].items():
        rows = list(s["cells"]) + [t for t in s["truths"].values()]
        for c in rows:
            t = c.get("time") or {}
            wall = ((c.get("timing") or {}).get("wall_s") or {})
            base = {"scene": name, "renderer": c["renderer"], "label": c["label"], "axis": c["axis"],
                    "role": c["role"], "status": c["status"], "reason": c["reason"], "time_median": t.get("median"),
                    "time_min": t.get("min"), "time_max": t.get("max"), "wall_median": wall.get("median"),
                    "runs": c["runs"], "est_s": round(c["est_s"], 3), "reused": c["cache"]["reused"],
                    "knobs": json.dumps(c["knobs"], sort_keys=True)}
            planes = [p for p in PLANES if (c.get("errors") or {}).get(p)]
            if not planes:
                w.writerow(base)
            for p in planes:
                e = c["errors"][p]
                w.writerow({**base, "plane": p, **{k: e.get(k) for k in ("flip_mean", "rmse", "delta_e2000_mean",
                                                                          "psnr")},
                            "on_front": (c.get("on_front") or {}).get(p)})
    return buf.getvalue()


def write_sweep(outdir: Path, doc: dict[str, Any]) -> None:
    """``sweep.json`` and ``sweep.csv`` (atomic), and ``"sweep": "sweep.json"`` in results.json's sections
    when results.json exists."""
    outdir = Path(outdir)
    res.write_json(outdir / "sweep.json", doc)
    res.atomic_write_text(outdir / "sweep.csv", to_csv(doc))
    register_section(outdir)


def register_section(outdir: Path) -> bool:
    """Add ``"sweep": "sweep.json"`` to ``results.json``'s ``sections`` (atomically); False when there is no
    readable results.json."""
    import json

    path = Path(outdir) / "results.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not isinstance(doc, dict):
        return False
    sections = doc.get("sections") if isinstance(doc.get("sections"), dict) else {}
    if sections.get("sweep") == "sweep.json":
        return True
    doc["sections"] = {**sections, "sweep": "sweep.json"}
    res.atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return True
