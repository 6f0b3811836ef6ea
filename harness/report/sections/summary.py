"""The summary matrix: scenes × renderers, cells coloured by status with PSNR and FLIP, linking to scenes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from harness.report.model import headline_counts, record_for, reference_renderer, scene_ids

name = "summary"
title = "Summary"


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    """Rows (one per scene) of cells (one per renderer), the status counts, and the column headers."""
    ref = reference_renderer(results)
    ids = scene_ids(results)
    rows = []
    for scene, info in results["scenes"].items():
        cells = []
        for renderer in results["renderers"]:
            rec = record_for(results, scene, renderer)
            if rec is None:
                cells.append({"renderer": renderer, "status": None, "metrics": None, "reason": "not run",
                              "is_ref": renderer == ref, "reproduce": "", "worst_pixel": None})
                continue
            cells.append({"renderer": renderer, "status": rec["status"], "metrics": rec["metrics"],
                          "reason": rec["reason"], "is_ref": renderer == ref, "reproduce": rec["reproduce"],
                          "worst_pixel": rec["worst_pixel"]})
        statuses = sorted({c["status"] for c in cells if c["status"]})
        rows.append({"name": scene, "id": ids[scene], "description": info["description"], "cells": cells,
                     "statuses": statuses})
    if not rows:
        return None
    engines = results["provenance"]["engines"]
    columns = []
    for renderer in results["renderers"]:
        e = engines.get(renderer, {})
        columns.append({"name": renderer, "version": str(e.get("version") or ""),
                        "variant": str(e.get("variant") or ""), "is_ref": renderer == ref})
    counts = headline_counts(results["records"])
    return {"rows": rows, "columns": columns, "counts": counts, "total": sum(counts.values())}
