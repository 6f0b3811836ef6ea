"""Per scene: description, images side by side (swap with the reference, wipe between two), the pixel
inspector (every engine's linear value at a clicked pixel, exposure in stops; data in pixels/<id>.js, see
:mod:`harness.report.pixels`), FLIP and |Δ| maps, metrics, declared deviations, timing bars (per host), rays by
kind, diagnosis, engine inputs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from harness.report.model import (
    number,
    read_text_file,
    record_for,
    records_by_host,
    reference_renderer,
    safe_relpath,
    scene_ids,
)
from harness.report.pixels import scene_payload, write_scene_script

name = "scenes"
title = "Scenes"

#: metric table columns: (key in record["metrics"], header, formatter name, tooltip)
METRIC_COLUMNS: list[tuple[str, str, str, str]] = [
    ("psnr", "PSNR", "psnr", "peak signal-to-noise ratio vs the reference (higher is better)"),
    ("ssim", "SSIM", "num", "structural similarity (1 = identical)"),
    ("rmse", "RMSE", "num", "root-mean-square error of linear RGB"),
    ("flip_mean", "FLIP", "num", "mean LDR-FLIP (0 = identical, lower is better)"),
    ("hdr_flip_mean", "HDR-FLIP", "num", "mean HDR-FLIP"),
    ("delta_e2000_mean", "ΔE00", "num", "mean CIEDE2000 colour difference"),
    ("delta_e2000_p99", "ΔE00 p99", "num", "99th percentile CIEDE2000"),
    ("max_abs", "max |Δ|", "num", "largest absolute difference of linear RGB (pixel in brackets)"),
    ("fail_fraction", "fail px", "pct", "fraction of pixels beyond the per-pixel tolerance"),
]


def _image(results_dir: Path, rec: dict[str, Any] | None, key: str) -> dict[str, Any]:
    """{"src": relative path or None, "state": "ok" | "missing" | "none"} for one image of a record."""
    if rec is None or key not in rec["images"]:
        return {"src": None, "state": "none", "declared": None}
    declared = rec["images"][key]
    src = safe_relpath(results_dir, declared)
    return {"src": src, "state": "ok" if src else "missing", "declared": declared}


def _columns(results_dir: Path, results: dict[str, Any], scene: str, ref: str | None) -> list[dict[str, Any]]:
    ref_rec = record_for(results, scene, ref) if ref else None
    ref_png = _image(results_dir, ref_rec, "png")["src"]
    cols = []
    for renderer in results["renderers"]:
        rec = record_for(results, scene, renderer)
        is_ref = renderer == ref
        png = _image(results_dir, rec, "png")
        cols.append({
            "renderer": renderer, "is_ref": is_ref,
            "status": rec["status"] if rec else None, "reason": rec["reason"] if rec else "not run",
            "png": png, "ref_png": None if is_ref or not png["src"] else ref_png,
            "flip": None if is_ref else _image(results_dir, rec, "flip_map"),
            "diff": None if is_ref else _image(results_dir, rec, "diff_map"),
        })
    return cols


def _timing_groups(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Bars per host; each host's bars are scaled to that host's slowest whole-process time."""
    groups = []
    for host, group in records_by_host(recs):
        rows = []
        for r in group:
            t = r["timing"]
            render = t["render_s"]["median"] if t["render_s"] else None
            wall = t["wall_s"]["median"] if t["wall_s"] else None
            if render is None and wall is None:
                continue
            rows.append({"renderer": r["renderer"], "render": render, "wall": wall,
                         "render_range": t["render_s"], "wall_range": t["wall_s"],
                         "startup": t["startup_s"]["median"] if t["startup_s"] else None,
                         "compile": t["compile_s"]["median"] if t["compile_s"] else None})
        if not rows:
            continue
        top = max(max(x["render"] or 0, x["wall"] or 0) for x in rows) or 1.0
        for x in rows:
            x["render_pct"] = 100.0 * (x["render"] or 0) / top
            x["wall_pct"] = 100.0 * (x["wall"] or 0) / top
        groups.append({"host": host, "rows": rows})
    return groups


def _rays(recs: list[dict[str, Any]]) -> dict[str, Any] | None:
    kinds: list[str] = []
    for r in recs:
        for k in r["rays"] or {}:
            if k not in kinds:
                kinds.append(k)
    if not kinds:
        return None
    if "total" in kinds:  # the total goes last
        kinds.remove("total")
        kinds.append("total")
    rows = [{"renderer": r["renderer"], "counts": [(r["rays"] or {}).get(k) for k in kinds],
             "known": bool(r["rays"])} for r in recs]
    return {"kinds": kinds, "rows": rows}


def _deviations(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out, seen = [], set()
    for r in recs:
        for d in r["deviations"]:
            key = (r["renderer"], d["feature"], d["why"])
            if key in seen:
                continue
            seen.add(key)
            out.append({**d, "renderer": r["renderer"], "matched": d["feature"] in r["matched_deviations"],
                        "status": r["status"]})
    return out


def _diagnosis(value: Any) -> dict[str, Any] | None:
    """A diagnosis (list of str or of dicts, a dict, a str) as {"kind": "list" | "table" | "kv", ...}."""
    if value is None or value == [] or value == {}:
        return None
    if isinstance(value, str):
        return {"kind": "list", "items": [value]}
    if isinstance(value, dict):
        return {"kind": "kv", "items": [(str(k), v) for k, v in value.items()]}
    if all(isinstance(v, dict) for v in value):
        keys: list[str] = []
        for v in value:
            keys.extend(str(k) for k in v if str(k) not in keys)
        return {"kind": "table", "keys": keys, "rows": [[v.get(k) for k in keys] for v in value]}
    return {"kind": "list", "items": [v if isinstance(v, str) else str(v) for v in value]}


def _inputs(results_dir: Path, recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for r in recs:
        files = []
        for fname, rel in r["engine_inputs"].items():
            safe = safe_relpath(results_dir, rel)
            files.append({"name": fname, "href": safe, "declared": rel,
                          "text": read_text_file(results_dir, rel) if safe else None})
        if files:
            out.append({"renderer": r["renderer"], "files": files})
    return out


def _inspector(results_dir: Path, results: dict[str, Any], scene: str, key: str,
               ref: str | None) -> dict[str, Any] | None:
    """The pixel inspector of a scene: its data script (written here) and what the controls list."""
    payload = scene_payload(results_dir, results, scene, ref)
    if payload is None:
        return None
    return {"script": write_scene_script(results_dir, key, payload), "key": key,
            "width": payload["width"], "height": payload["height"],
            "engines": [e["renderer"] for e in payload["engines"]],
            "worst": [{"renderer": w["renderer"], "x": w["pixel"][0], "y": w["pixel"][1]} for w in payload["worst"]]}


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    """One entry per scene with everything its block shows."""
    ref = reference_renderer(results)
    ids = scene_ids(results)
    scenes = []
    for scene, info in results["scenes"].items():
        recs = [r for r in (record_for(results, scene, x) for x in results["renderers"]) if r is not None]
        size = (f"{info['width']}×{info['height']}" if number(info["width"]) is not None
                and number(info["height"]) is not None else "")
        scenes.append({
            "name": scene, "id": ids[scene], "info": info, "size": size,
            "width": int(info["width"]) if number(info["width"]) else None,
            "height": int(info["height"]) if number(info["height"]) else None,
            "statuses": sorted({r["status"] for r in recs}),
            "columns": _columns(results_dir, results, scene, ref),
            "records": [{**r, "is_ref": r["renderer"] == ref, "diag": _diagnosis(r["diagnosis"])}
                        for r in recs],
            "deviations": _deviations(recs),
            "timing": _timing_groups(recs),
            "multi_host": len({r["host"] for r in recs}) > 1,
            "rays": _rays(recs),
            "inputs": _inputs(results_dir, recs),
            "inspector": _inspector(results_dir, results, scene, ids[scene], ref),
            # a metric no engine reported (e.g. HDR-FLIP when not computed) is left out of the table
            "metric_columns": [c for c in METRIC_COLUMNS
                               if any(r["metrics"] and r["metrics"].get(c[0]) is not None for r in recs)]
                              or METRIC_COLUMNS[:1],
        })
    if not scenes:
        return None
    return {"scenes": scenes, "reference": ref}
