"""The results document (``results.json``, schema ``rtbench.results`` version 2) and its flat CSV twin.

Layout (docs/TEAM.md is the contract; every path is relative to the results directory)::

    {"schema": "rtbench.results", "schema_version": 2,
     "provenance": {rtbench_version, rtbench_commit|null, date (ISO 8601 UTC), cpu, threads (logical CPUs),
                    render_threads, jobs, executor, command, python, platform, client_host, hosts,
                    engines: {renderer: EngineInfo dict}},
     "scenes": {name: {file, hash (content hash), file_sha256, description, width, height}},
     "renderers": [column order], "records": [record, ...], "scene_errors": [{file, field, message}],
     "suite": {"started", "finished"|null, "complete": bool, "wall_s"}}

A record: ``scene, renderer, status, reason, metrics|null, thresholds|null, timing, rays|null, deviations,
matched_deviations, noise|null, diagnosis|null, images, engine_inputs, engine, host, settings, cache,
worst_pixel|null, reproduce|null``.

Version 2 (issue 13, "verdicts that cannot be fooled") over version 1:

* statuses ``measured`` (a cell that is not gated: figures, no verdict) and ``reference`` (the reference
  renderer's own row); in v1 both were ``pass`` (reasons "measured, not gated" and "reference");
* ``metrics.nonfinite_pixels`` / ``metrics.nonfinite_pixel`` (NaN or ±inf pixels fail the cell),
  ``metrics.scale_fit`` / ``metrics.psnr_scaled`` (least-squares scale of the test image to the reference
  and PSNR after it);
* ``worst_pixel`` (``[x, y]``) and ``reproduce`` (the ``rtbench compare … --force`` command that re-renders
  exactly that cell);
* added later in version 2 (no existing field changed meaning; absent in older files = null / []):
  ``deviations[].scope`` and ``deviations[].emulation``, ``emulation`` (the engine against the emulated
  reference: its deviations, image, metrics, ``psnr`` and ``psnr_lecture``), ``probable_causes`` and
  ``ray_check`` (docs/TEAM.md).

:func:`load_results` reads both versions and returns version 2 (:func:`upgrade`).

Writes are atomic (a temporary file in the same directory, fsync, ``os.replace``): a run killed at any moment
leaves either the previous complete file or the new complete file, never a torn one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import socket
import sys
import tempfile
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

SCHEMA = "rtbench.results"
SCHEMA_VERSION = 2
#: Versions :func:`load_results` reads (older ones are upgraded by :func:`upgrade`).
READABLE_VERSIONS = (1, 2)
#: The status (and reason) of the lecture truth's own record: the baseline, not a judged cell. A schema value
#: (it happens to be the reference tracer's renderer name too; code compares statuses with this constant).
REFERENCE_STATUS = "reference"
#: ``extra["ray_rules"]`` of an engine whose rays by kind are counted by the lecture truth's rules (Mitsuba
#: lecture mode), and ``ray_check.rules`` of its records: its counts are gated against the reference's.
RAY_RULES_REFERENCE = "reference"
STATUSES = ("pass", "warn", "fail", "expected-deviation", "measured", "error", "skipped", REFERENCE_STATUS)
#: Statuses that make ``rtbench compare`` exit with 1.
FAILING_STATUSES = frozenset({"fail", "error"})
#: Statuses that are not counted in a headline: the reference row is the baseline, not a judged cell.
UNCOUNTED_STATUSES = frozenset({REFERENCE_STATUS})
#: Display names of statuses in headlines.
STATUS_LABELS = {s: s.replace("-", " ") for s in STATUSES}


def jsonable(x: Any) -> Any:
    """A JSON-safe copy: numpy scalars → Python numbers, arrays → lists, tuples → lists, non-finite → None."""
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple | set | frozenset):
        return [jsonable(v) for v in x]
    if hasattr(x, "tolist") and not isinstance(x, str | bytes):  # numpy array or scalar
        return jsonable(x.tolist())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, bool | int | str) or x is None:
        return x
    if isinstance(x, Path):
        return str(x)
    return str(x)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file in the same directory, fsync, ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: str | Path, doc: Any, pretty: bool = True) -> None:
    """Atomic, strict JSON (``allow_nan=False`` after :func:`jsonable`); ``pretty=False`` writes it compact
    (the C encoder: several times faster, used for the per-cell rewrites of a running suite)."""
    text = json.dumps(jsonable(doc), indent=1 if pretty else None, allow_nan=False)
    atomic_write_text(path, text + "\n")


def cpu_model() -> str:
    """The CPU model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance(command: Iterable[str], jobs: int, render_threads: int, executor: str) -> dict[str, Any]:
    """The run's provenance block (engines and hosts are filled in by the suite as renders finish)."""
    from harness import version

    return {"rtbench_version": version.version(), "rtbench_commit": version.commit(),
            "date": datetime.now(UTC).isoformat(timespec="seconds"), "cpu": cpu_model(),
            "threads": os.cpu_count(), "render_threads": render_threads, "jobs": jobs, "executor": executor,
            "command": " ".join(command), "python": sys.version.split()[0], "platform": platform.platform(),
            "client_host": socket.gethostname(), "hosts": [], "engines": {}}


def new_document(prov: Mapping[str, Any], renderers: list[str]) -> dict[str, Any]:
    return {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "provenance": dict(prov), "scenes": {},
            "renderers": list(renderers), "records": [], "scene_errors": [],
            "suite": {"started": datetime.now(UTC).isoformat(timespec="seconds"), "finished": None,
                      "complete": False, "wall_s": None}}


def sort_records(doc: dict[str, Any]) -> None:
    """Order records by scene (as listed in ``scenes``) then renderer (as in ``renderers``)."""
    scene_order = {name: i for i, name in enumerate(doc["scenes"])}
    renderer_order = {name: i for i, name in enumerate(doc["renderers"])}
    doc["records"].sort(key=lambda r: (scene_order.get(r["scene"], len(scene_order)), r["scene"],
                                       renderer_order.get(r["renderer"], len(renderer_order))))


# ---------------------------------------------------------------------------------------------------------
# CSV: one row per record, nested fields flattened with dots

CSV_COLUMNS = [
    "scene", "renderer", "status", "reason",
    "metrics.rmse", "metrics.psnr", "metrics.identical", "metrics.ssim", "metrics.flip_mean",
    "metrics.hdr_flip_mean", "metrics.delta_e2000_mean", "metrics.delta_e2000_p99", "metrics.max_abs",
    "metrics.max_abs_x", "metrics.max_abs_y", "metrics.fail_fraction", "metrics.pixel_threshold",
    "timing.render_s.median", "timing.render_s.min", "timing.render_s.max",
    "timing.wall_s.median", "timing.wall_s.min", "timing.wall_s.max",
    "timing.startup_s.median", "timing.compile_s.median", "timing.warm_runs", "timing.cold_only",
    "metrics.nonfinite_pixels", "metrics.scale_fit", "metrics.psnr_scaled", "worst_pixel", "reproduce",
    "rays.total", "noise.rmse", "matched_deviations", "deviations", "diagnosis.carrier",
    "emulation.status", "emulation.psnr", "emulation.psnr_lecture", "probable_causes", "ray_check.status",
    "engine.version", "engine.variant", "host", "worker", "settings.threads", "cache.key", "cache.reused",
    "images.exr", "images.png", "images.flip_map", "images.diff_map", "images.diff_scale",
]


def _get(d: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        if not isinstance(d, Mapping):
            return None
        d = d.get(part)
    return d


def flatten_record(rec: Mapping[str, Any]) -> dict[str, Any]:
    """One CSV row: :data:`CSV_COLUMNS` → value ('' for missing; lists joined with ';')."""
    row: dict[str, Any] = {}
    for col in CSV_COLUMNS:
        if col == "worst_pixel":
            pix = rec.get("worst_pixel")
            v: Any = f"{pix[0]},{pix[1]}" if pix else None
        elif col == "metrics.max_abs_x" or col == "metrics.max_abs_y":
            pix = _get(rec, "metrics.max_abs_pixel")
            v = pix[0 if col.endswith("_x") else 1] if pix else None
        elif col == "deviations":
            v = ";".join(d.get("feature", "") for d in rec.get("deviations") or [])
        elif col in ("matched_deviations", "probable_causes"):
            v = ";".join(rec.get(col) or [])
        elif col == "diagnosis.carrier":
            diag = rec.get("diagnosis") or []
            worst = [d for d in diag if d.get("carrier")]
            v = worst[0]["term"] if worst else None
        else:
            v = _get(rec, col)
        row[col] = "" if v is None else v
    return row


def to_csv(doc: Mapping[str, Any]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for rec in doc["records"]:
        w.writerow(flatten_record(rec))
    return buf.getvalue()


def write_results(outdir: str | Path, doc: dict[str, Any], pretty: bool = True) -> None:
    """Write ``results.json`` and ``results.csv`` atomically (each its own replace; JSON last)."""
    outdir = Path(outdir)
    sort_records(doc)
    safe = jsonable(doc)
    atomic_write_text(outdir / "results.csv", to_csv(safe))
    write_json(outdir / "results.json", safe, pretty=pretty)


def upgrade_record(rec: dict[str, Any], version: int) -> dict[str, Any]:
    """A record of schema ``version`` as a version-2 record (a copy; v2 records are returned unchanged).

    v1 wrote ``pass`` for the reference's own row (reason "reference", no metrics) and for cells that are not
    gated (reason "measured, not gated"); v2 calls them ``reference`` and ``measured``."""
    if version >= 2:
        return rec
    out = dict(rec)
    if out.get("status") == "pass" and out.get("reason") == REFERENCE_STATUS and not out.get("metrics"):
        out["status"] = REFERENCE_STATUS
    elif out.get("status") == "pass" and out.get("reason") == "measured, not gated":
        out["status"] = "measured"
    out.setdefault("worst_pixel", None)
    out.setdefault("reproduce", None)
    return out


def upgrade(doc: dict[str, Any]) -> dict[str, Any]:
    """A results document of any :data:`READABLE_VERSIONS` as version 2 (a shallow copy)."""
    version = doc.get("schema_version")
    out = dict(doc)
    out["records"] = [upgrade_record(r, version) if isinstance(r, dict) else r  # type: ignore[arg-type]
                      for r in doc.get("records") or []]
    out["schema_version"] = SCHEMA_VERSION
    return out


def headline_counts(records: Iterable[Mapping[str, Any]]) -> dict[str, int]:
    """Status → count over the judged and measured cells, in :data:`STATUSES` order, zero counts left out
    (the reference rows are not counted: they are the baseline)."""
    counts = dict.fromkeys(STATUSES, 0)
    for r in records:
        st = r.get("status")
        if st in counts and st not in UNCOUNTED_STATUSES:
            counts[st] += 1
    return {k: n for k, n in counts.items() if n}


def format_counts(counts: Mapping[str, int]) -> str:
    """``"23 pass · 1 expected deviation · 12 measured"``."""
    return " · ".join(f"{n} {STATUS_LABELS.get(k, k)}" for k, n in counts.items()) or "no cells"


def register_section(outdir: str | Path, name: str, filename: str) -> bool:
    """Add ``"<name>": filename`` to the "sections" of ``outdir/results.json`` (an extra page section, e.g. the
    bench's or the selftest's JSON beside it) when results.json exists; True if it did."""
    path = Path(outdir) / "results.json"
    if not path.is_file():
        return False
    doc = json.loads(path.read_text(encoding="utf-8"))
    sections = doc.get("sections") if isinstance(doc.get("sections"), dict) else {}
    sections[name] = filename
    doc["sections"] = sections
    write_json(path, doc)
    return True


def load_results(path: str | Path) -> dict[str, Any]:
    """Read a results.json, checking the schema name and version (any of :data:`READABLE_VERSIONS`); the
    document is returned upgraded to version 2."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    if doc.get("schema") != SCHEMA or doc.get("schema_version") not in READABLE_VERSIONS:
        raise ValueError(f"{path}: not an {SCHEMA} document of version "
                         f"{' or '.join(map(str, READABLE_VERSIONS))}")
    return upgrade(doc)
