"""The pixel inspector's data: every engine's linear image of a scene, as float16, in a script beside index.html.

One file per scene, ``pixels/<scene id>.js``, loaded by ``static/report.js`` only when the scene's inspector is
opened (a ``<script>`` element: it works from ``file://``, where ``fetch`` does not)::

    (window.RTBENCH_PIXELS = window.RTBENCH_PIXELS || {})["<scene id>"] = {
      "width": W, "height": H, "reference": "reference",
      "engines": [{"renderer", "status", "image": "<exr path>", "encoding": "value" | "delta",
                   "f16": base64 of H·W·3 little-endian float16, row 0 at the top, RGB interleaved}],
      "worst": [{"renderer", "status", "pixel": [x, y], "values": {renderer: [r, g, b] | null},
                 "trace": the reference's ray tree at that pixel as text | null, "trace_note": why not}]}

float16 (3 significant digits, range ±65504) is enough to read a value by eye and costs 6 bytes a pixel
(base64: 8). The reference's image is stored as values ("value"), every other engine's as its difference to the
reference ("delta", engine − reference in float32, then float16): a passing engine differs by ~1e-5, far below
a float16 step of the value (~1e-4 at 0.3), but its difference keeps 3 significant digits (float16 subnormals
reach 6e-8); the page adds it to the reference's values to show the engine's. The worst pixel of each failed
or expected-deviation cell is given exactly (the EXR's float32 values, non-finite as the strings "nan", "inf",
"-inf"). An image that cannot be read, or whose size is not the scene's, is left out (the inspector names the
engines it has).

The worst pixel's trace (:mod:`harness.tracing`, as ``rtbench trace --results``) is computed here, from the
scene file the run names, at the run's size and reference settings — only when that file still has the run's
content hash (otherwise it would explain another image; ``trace_note`` then says so).
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from harness.report.model import record_for, safe_relpath

#: the directory the scripts are written to, inside the results directory
PIXELS_OUT = "pixels"
#: statuses whose worst pixel is given exactly
WORST_STATUSES = ("fail", "expected-deviation")


def _exact(v: float) -> float | str:
    return float(v) if math.isfinite(v) else str(float(v))


def scene_payload(results_dir: Path, results: dict[str, Any], scene: str, ref: str | None) -> dict[str, Any] | None:
    """The inspector's data for ``scene`` (None when no engine's EXR can be read)."""
    from harness.images import read_image

    engines: list[dict[str, Any]] = []
    images: dict[str, np.ndarray] = {}
    shape = None
    for renderer in results["renderers"]:
        rec = record_for(results, scene, renderer)
        src = safe_relpath(results_dir, rec["images"].get("exr")) if rec else None
        if rec is None or src is None:
            continue
        try:
            img = read_image(results_dir / src)
        except OSError:
            continue
        if shape is None:
            shape = img.shape
        if img.shape != shape:
            continue
        images[renderer] = img
        engines.append({"renderer": renderer, "status": rec["status"], "image": src})
    if shape is None:
        return None
    base = images.get(ref) if ref is not None else None
    for e in engines:
        img = images[e["renderer"]]
        delta = base is not None and e["renderer"] != ref
        with np.errstate(invalid="ignore", over="ignore"):
            data = (img - base) if delta else img
        e["encoding"] = "delta" if delta else "value"
        e["f16"] = base64.b64encode(data.astype("<f2").tobytes()).decode("ascii")
    h, w = shape[:2]
    worst = []
    for renderer in results["renderers"]:
        rec = record_for(results, scene, renderer)
        pix = rec["worst_pixel"] if rec else None
        if rec is None or rec["status"] not in WORST_STATUSES or not pix:
            continue
        x, y = int(pix[0]), int(pix[1])
        if not (0 <= x < w and 0 <= y < h):
            continue
        trace, note = worst_trace(results_dir, results, scene, x, y)
        worst.append({"renderer": renderer, "status": rec["status"], "pixel": [x, y],
                      "values": {name: [_exact(v) for v in img[y, x]] for name, img in images.items()},
                      "trace": trace, "trace_note": note})
    return {"width": w, "height": h, "reference": ref if ref in images else None, "engines": engines,
            "worst": worst}


def worst_trace(results_dir: Path, results: dict[str, Any], scene: str, x: int, y: int) -> tuple[str | None, str]:
    """The reference's trace of pixel (x, y) of the run's ``scene`` as text, or (None, why not)."""
    from harness.scene import SceneError, load_scene
    from harness.tracing import format_text, resolve_settings, run_settings, trace_document

    info = results["scenes"].get(scene) or {}
    file = info.get("file") or ""
    found = next((p for p in (Path(file), results_dir / file) if file and p.is_file()), None)
    if found is None:
        return None, f"no trace: the scene file {file or '(none named)'} is not here"
    try:
        sc = load_scene(found)
    except SceneError:
        return None, f"no trace: {file} is no longer a valid scene"
    w, h = info.get("width"), info.get("height")
    if isinstance(w, int) and isinstance(h, int) and (w, h) != (sc.camera.width, sc.camera.height):
        sc = sc.with_camera(width=w, height=h)
    if sc.content_hash() != info.get("hash"):
        return None, f"no trace: {file} has changed since the run (content hash)"
    records = [r for r in results["records"] if r["scene"] == scene]
    try:
        doc = trace_document(sc, x, y, resolve_settings({}, run_settings(records)), file=file)
    except Exception as exc:  # noqa: BLE001 — a trace that fails must not take the scenes section with it
        return None, f"no trace: {type(exc).__name__}: {exc}"
    return format_text(doc), ""


def write_scene_script(results_dir: Path, key: str, payload: dict[str, Any]) -> str:
    """Write ``pixels/<key>.js``; returns its path relative to the results directory."""
    from harness.results import atomic_write_text

    rel = f"{PIXELS_OUT}/{key}.js"
    text = ("(window.RTBENCH_PIXELS = window.RTBENCH_PIXELS || {})[" + json.dumps(key) + "] = "
            + json.dumps(payload, separators=(",", ":"), allow_nan=False) + ";\n")
    atomic_write_text(results_dir / rel, text)
    (results_dir / rel).chmod(0o644)  # readable like the report's other files (mkstemp makes 0600)
    return rel
