"""Reading ``results.json`` tolerantly: any optional field may be missing or ``null``, any file absent.

:func:`load_results` parses and checks the envelope (``schema`` / ``schema_version``) and raises
:class:`ReportError` (a ``ValueError``, so the CLI exits 2) with ``file: field: message`` text.
:func:`normalize` returns a copy in which every field the templates read exists with a sane default, so
templates never meet a missing key. Helpers here (formatting, safe paths, lookups) are shared by all sections.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from harness.geometry_info import describe
from harness.results import (
    READABLE_VERSIONS,
    REFERENCE_STATUS,
    SCHEMA,
    SCHEMA_VERSION,
    UNCOUNTED_STATUSES,
    upgrade_record,
)

#: every status, in the order summaries count them (``reference`` last: it is not counted)
STATUSES: tuple[str, ...] = ("pass", "warn", "fail", "expected-deviation", "measured", "error", "skipped",
                             REFERENCE_STATUS)
#: statuses the headline counts (the reference rows are the baseline, not judged cells)
COUNTED_STATUSES: tuple[str, ...] = tuple(s for s in STATUSES if s not in UNCOUNTED_STATUSES)
#: statuses the "failures" filter keeps
FAILURE_STATUSES = frozenset({"fail", "error"})
#: statuses the "deviations" filter keeps
DEVIATION_STATUSES = frozenset({"expected-deviation"})

#: metric keys of schema v1; normalised records always have all of them (None when absent)
METRIC_KEYS: tuple[str, ...] = ("rmse", "psnr", "ssim", "flip_mean", "hdr_flip_mean", "delta_e2000_mean",
                                "delta_e2000_p99", "max_abs", "max_abs_pixel", "fail_fraction",
                                "nonfinite_pixels", "nonfinite_pixel", "scale_fit", "psnr_scaled")
#: metric keys whose value is a pixel ``[x, y]``
_PIXEL_KEYS = ("max_abs_pixel", "nonfinite_pixel")

#: largest engine-input file shown inline (bytes); bigger files are linked, not embedded
MAX_INLINE_INPUT = 256 * 1024


class ReportError(ValueError):
    """results.json is missing, not JSON, or not schema ``rtbench.results`` v1 or v2. The message names the
    file."""


def load_results(results_dir: Path) -> dict[str, Any]:
    """Read and check ``results_dir/results.json``; returns the raw parsed dict."""
    path = Path(results_dir) / "results.json"
    if not path.is_file():
        raise ReportError(f"{path}: file not found (expected the results.json written by `rtbench compare`)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ReportError(f"{path}: line {exc.lineno} column {exc.colno}: not valid JSON: {exc.msg}") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ReportError(f"{path}: cannot read: {exc}") from exc
    if not isinstance(data, dict):
        raise ReportError(f"{path}: top level: expected a JSON object, got {type(data).__name__}")
    if data.get("schema") != SCHEMA:
        raise ReportError(f"{path}: schema: expected {SCHEMA!r}, got {data.get('schema')!r}")
    if data.get("schema_version") not in READABLE_VERSIONS:
        got = data.get("schema_version")
        expected = " or ".join(map(str, READABLE_VERSIONS))
        raise ReportError(f"{path}: schema_version: expected {expected}, got {got!r}")
    if not isinstance(data.get("records", []), list):
        raise ReportError(f"{path}: records: expected a list")
    return data


def _dict(value: Any) -> dict[str, Any]:
    return value if isinstance(value, dict) else {}


def _list(value: Any) -> list[Any]:
    return value if isinstance(value, list) else []


def _stat(value: Any) -> dict[str, Any] | None:
    """A timing statistic {"median","min","max","values"} or None; a bare number is taken as the median."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return {"median": float(value), "min": float(value), "max": float(value), "values": [float(value)]}
    if not isinstance(value, dict):
        return None
    median = number(value.get("median"))
    if median is None:
        return None
    return {"median": median, "min": number(value.get("min")), "max": number(value.get("max")),
            "values": [v for v in _list(value.get("values")) if number(v) is not None]}


def number(value: Any) -> float | None:
    """``value`` as a float, or None when it is missing, not a number or NaN (±inf is kept)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    value = float(value)
    return None if math.isnan(value) else value


def normalize_record(raw: Any, version: Any = SCHEMA_VERSION) -> dict[str, Any]:
    """One record with every field the templates read present (missing → None / {} / []); a record of an
    older schema version is upgraded first (:func:`harness.results.upgrade_record`)."""
    r = _dict(raw)
    if isinstance(version, int):
        r = upgrade_record(r, version)
    status = r.get("status") if r.get("status") in STATUSES else ("error" if r.get("status") else "skipped")
    metrics = None
    if isinstance(r.get("metrics"), dict):
        metrics = {k: (number(v) if k not in _PIXEL_KEYS else v) for k, v in r["metrics"].items()}
        for k in METRIC_KEYS:
            metrics.setdefault(k, None)
        if metrics["psnr"] is None and metrics.get("identical"):
            metrics["psnr"] = math.inf  # results.json writes null + identical (JSON has no infinity)
        for k in _PIXEL_KEYS:
            pixel = metrics[k]
            metrics[k] = pixel if isinstance(pixel, list) and len(pixel) == 2 else None
    timing = _dict(r.get("timing"))
    engine = _dict(r.get("engine"))
    deviations = []
    for d in _list(r.get("deviations")):
        d = _dict(d)
        deviations.append({"feature": str(d.get("feature") or ""), "engine": str(d.get("engine") or ""),
                           "why": str(d.get("why") or ""),
                           "expected_effect": str(d.get("expected_effect") or ""),
                           "terms": [str(t) for t in _list(d.get("terms"))],
                           "scope": {str(k): [str(x) for x in _list(v)] for k, v in _dict(d.get("scope")).items()},
                           "emulated": bool(d.get("emulation"))})
    emu = _dict(r.get("emulation"))
    emulation = None
    if emu:
        emulation = {"deviations": [str(f) for f in _list(emu.get("deviations"))],
                     "status": str(emu.get("status") or ""), "reason": str(emu.get("reason") or ""),
                     "psnr": number(emu.get("psnr")), "psnr_lecture": number(emu.get("psnr_lecture")),
                     "images": {k: v for k, v in _dict(emu.get("images")).items() if isinstance(v, str) and v}}
        if emulation["psnr"] is None and _dict(emu.get("metrics")).get("identical"):
            emulation["psnr"] = math.inf
    rays = r.get("rays") if isinstance(r.get("rays"), dict) else None
    return {
        "scene": str(r.get("scene") if r.get("scene") is not None else "?"),
        "renderer": str(r.get("renderer") if r.get("renderer") is not None else "?"),
        "status": status,
        "raw_status": r.get("status"),
        "reason": "" if r.get("reason") is None else str(r.get("reason")),
        "metrics": metrics,
        "thresholds": _dict(r.get("thresholds")),
        "timing": {k: _stat(timing.get(k)) for k in ("render_s", "wall_s", "startup_s", "compile_s")},
        "rays": {str(k): v for k, v in rays.items() if number(v) is not None} if rays else None,
        "deviations": deviations,
        "matched_deviations": [str(f) for f in _list(r.get("matched_deviations"))],
        "emulation": emulation,
        "probable_causes": [str(f) for f in _list(r.get("probable_causes"))],
        "noise": r.get("noise") if isinstance(r.get("noise"), dict) else None,
        "diagnosis": r.get("diagnosis") if isinstance(r.get("diagnosis"), list | dict | str) else None,
        "images": {k: v for k, v in _dict(r.get("images")).items() if isinstance(v, str) and v},
        "engine_inputs": {str(k): v for k, v in _dict(r.get("engine_inputs")).items() if isinstance(v, str)},
        "engine": {"version": str(engine.get("version") or ""), "variant": str(engine.get("variant") or "")},
        "host": str(r.get("host") or ""),
        "worker": str(r.get("worker") or ""),
        "settings": _dict(r.get("settings")),
        "cache": {"key": str(_dict(r.get("cache")).get("key") or ""),
                  "reused": bool(_dict(r.get("cache")).get("reused"))},
        "worst_pixel": (r["worst_pixel"] if isinstance(r.get("worst_pixel"), list)
                        and len(r["worst_pixel"]) == 2 else None),
        "reproduce": str(r["reproduce"]) if isinstance(r.get("reproduce"), str) and r["reproduce"] else "",
    }


def normalize(raw: dict[str, Any]) -> dict[str, Any]:
    """The whole results dict with defaults filled in; scenes / renderers named only by records are added."""
    version = raw.get("schema_version", SCHEMA_VERSION)
    records = [normalize_record(r, version) for r in _list(raw.get("records"))]
    scenes: dict[str, dict[str, Any]] = {}
    for name, s in _dict(raw.get("scenes")).items():
        s = _dict(s)
        scenes[str(name)] = {"file": str(s.get("file") or ""), "hash": str(s.get("hash") or ""),
                             "description": str(s.get("description") or ""),
                             "width": s.get("width"), "height": s.get("height"),
                             "geometry_line": describe(_dict(s.get("geometry")), _dict(s.get("acceleration")))}
    for r in records:
        scenes.setdefault(r["scene"],
                          {"file": "", "hash": "", "description": "", "width": None, "height": None,
                           "geometry_line": ""})
    renderers = [str(x) for x in _list(raw.get("renderers"))]
    for r in records:
        if r["renderer"] not in renderers:
            renderers.append(r["renderer"])
    prov = _dict(raw.get("provenance"))
    hosts = [str(h) for h in _list(prov.get("hosts"))]
    for r in records:
        if r["host"] and r["host"] not in hosts:
            hosts.append(r["host"])
    provenance = {k: prov.get(k) for k in ("rtbench_version", "rtbench_commit", "date", "cpu", "threads",
                                           "command", "python", "platform")}
    provenance["hosts"] = hosts
    provenance["engines"] = {str(k): _dict(v) for k, v in _dict(prov.get("engines")).items()}
    return {"schema": raw.get("schema"), "schema_version": raw.get("schema_version"),
            "provenance": provenance, "scenes": scenes, "renderers": renderers, "records": records,
            "sections": {str(k): v for k, v in _dict(raw.get("sections")).items() if isinstance(v, str)}}


def headline_counts(records: list[dict[str, Any]]) -> dict[str, int]:
    """Status → count of the judged and measured cells (every status of :data:`COUNTED_STATUSES`, zeros
    included); the reference rows are not counted."""
    counts = dict.fromkeys(COUNTED_STATUSES, 0)
    for r in records:
        if r["status"] in counts:
            counts[r["status"]] += 1
    return counts


def record_for(results: dict[str, Any], scene: str, renderer: str) -> dict[str, Any] | None:
    """The (first) record of ``scene`` × ``renderer``, or None."""
    for r in results["records"]:
        if r["scene"] == scene and r["renderer"] == renderer:
            return r
    return None


def reference_renderer(results: dict[str, Any]) -> str | None:
    """The renderer the others are compared with: the lecture truth (the reference tracer) if present, else one
    whose records say so."""
    from harness import engines

    truth = engines.lecture_truth()
    if truth in results["renderers"]:
        return truth
    for r in results["records"]:
        if r["reason"] == REFERENCE_STATUS and r["metrics"] is None:
            return r["renderer"]
    return None


def safe_relpath(results_dir: Path, rel: str | None) -> str | None:
    """``rel`` as a URL-safe relative path if it names an existing file inside ``results_dir``, else None.

    Absolute paths and paths escaping the directory are refused: the report must stay self-contained.
    """
    if not rel:
        return None
    p = Path(rel)
    if p.is_absolute():
        return None
    root = Path(results_dir).resolve()
    try:
        full = (root / p).resolve()
        full.relative_to(root)
    except (ValueError, OSError):
        return None
    if not full.is_file():
        return None
    return full.relative_to(root).as_posix()


def read_text_file(results_dir: Path, rel: str | None, limit: int = MAX_INLINE_INPUT) -> str | None:
    """The text of a file inside ``results_dir`` (cut at ``limit`` bytes, with a note), or None if missing."""
    safe = safe_relpath(results_dir, rel)
    if safe is None:
        return None
    try:
        data = (Path(results_dir) / safe).read_bytes()
    except OSError:
        return None
    text = data[:limit].decode("utf-8", errors="replace")
    if len(data) > limit:
        text += f"\n… ({len(data) - limit} more bytes: open the file)"
    return text


def slug(text: str, taken: set[str]) -> str:
    """An HTML id from ``text`` (``scene-`` prefix, [a-z0-9-]), unique within ``taken`` (which it extends)."""
    base = "scene-" + (re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "x")
    out, i = base, 2
    while out in taken:
        out, i = f"{base}-{i}", i + 1
    taken.add(out)
    return out


def fmt_num(value: Any, digits: int = 3) -> str:
    """A metric for display: ``—`` if missing, ``∞`` for infinity, else ``digits`` significant figures."""
    v = number(value)
    if v is None:
        return "—"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    if v == 0:
        return "0"
    if abs(v) >= 10 ** digits or abs(v) < 10 ** -(digits + 1):
        return f"{v:.{max(digits - 1, 0)}e}"
    return f"{v:.{digits}g}"


def fmt_psnr(value: Any) -> str:
    """PSNR in dB with one decimal (``∞`` for identical images)."""
    v = number(value)
    if v is None:
        return "—"
    if math.isinf(v):
        return "∞ dB"
    return f"{v:.1f} dB"


def fmt_seconds(value: Any) -> str:
    """A duration: ms below one second, else seconds."""
    v = number(value)
    if v is None:
        return "—"
    if v < 1:
        return f"{v * 1000:.3g} ms"
    return f"{v:.3g} s"


def fmt_count(value: Any) -> str:
    """An integer count with thin-space thousands separators."""
    v = number(value)
    if v is None:
        return "—"
    return f"{int(v):,}".replace(",", "\u202f")


def scene_ids(results: dict[str, Any]) -> dict[str, str]:
    """Scene name → unique HTML id, the same for every section (the matrix links to the scene sections)."""
    taken: set[str] = set()
    return {scene: slug(scene, taken) for scene in results["scenes"]}


def records_by_host(records: list[dict[str, Any]]) -> list[tuple[str, list[dict[str, Any]]]]:
    """Records grouped by ``host`` (first-seen order): timings from different hosts are never compared.

    A record run on a Dask worker (``worker`` = its address) is grouped by host *and* worker, labelled
    ``"host (tcp://…)"``: two workers on one machine are not compared either."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        host, worker = r.get("host") or "", r.get("worker") or ""
        groups.setdefault(f"{host} ({worker})" if worker else host, []).append(r)
    return list(groups.items())


def fmt_date(value: Any) -> str:
    """An ISO-8601 timestamp as ``YYYY-MM-DD HH:MM`` (+ zone); anything else unchanged."""
    from datetime import datetime

    if not isinstance(value, str):
        return "" if value is None else str(value)
    try:
        d = datetime.fromisoformat(value)
    except ValueError:
        return value
    zone = d.strftime("%Z") if d.tzinfo else ""
    return d.strftime("%Y-%m-%d %H:%M") + (f" {zone}" if zone else "")
