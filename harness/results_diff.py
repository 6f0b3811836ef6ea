"""Do two runs give the same verdicts? ``python -m harness.results_diff A/results.json B/results.json``.

For every (scene, renderer) cell of either file it compares what a verdict is made of — status, reason,
metrics, thresholds, rays and the ray check, deviations (declared, matched, probable causes), the emulation
(status, reason, metrics, PSNRs), the diagnosis, the noise estimate, the worst pixel and the reproduce command
— and ignores what legitimately differs between two runs (timings, cache reuse, host, provenance, engine
versions, image paths). Numbers are equal when ``|a − b| ≤ atol + rtol·|b|`` (default: exactly equal; NaN
equals NaN). Both files may be any schema version :func:`harness.results.load_results` reads (v1 records are
upgraded first). Two ``stability.json`` files (schema ``rtbench.stability``) are compared the same way, per
(engine, variant, case) result — status, reason, error, metrics, summary, mechanism — and per degenerate input;
two ``sweep.json`` (``rtbench.sweep``) per scene and cell id — the grid (knobs, axis, series, role, settings),
status and errors against both truths, the truths, the delta BSDFs, each engine's knobs and axes, the grid's
notes — leaving out what depends on timings (times, estimates, Pareto fronts, time-to-reach tables) and whether
an engine's probe came from its cache. (A cell cut by the budget is compared by its status.)
Exit 0 when every cell agrees, 1 with the differences listed, 2 on unreadable input.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from harness import results as res

#: Record fields that make up a verdict (compared); everything else is run-specific.
VERDICT_FIELDS = ("status", "reason", "metrics", "thresholds", "rays", "ray_check", "deviations",
                  "matched_deviations", "probable_causes", "emulation", "diagnosis", "noise", "worst_pixel",
                  "reproduce")
#: Keys ignored at any depth inside those fields (paths of files written by the run, timings).
#: ``cached_probe``: whether an engine's probe (sweep.json ``engines.<name>.info``) came from its own cache.
IGNORED_KEYS = frozenset({"images", "image", "timing", "cache", "dir", "files", "key", "host", "wall_s",
                          "render_s", "compile_s", "startup_s", "cost_model", "cached_probe"})
STABILITY_SCHEMA = "rtbench.stability"
SWEEP_SCHEMA = "rtbench.sweep"
#: Sweep cell fields that make up the grid and its errors (compared).
SWEEP_CELL_FIELDS = ("renderer", "label", "knobs", "axis", "series", "role", "status", "settings",
                     "resolution_scale", "runs", "errors")


def _diff(a: Any, b: Any, path: str, rtol: float, atol: float, out: list[str]) -> None:
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for k in sorted(set(a) | set(b), key=str):
            if k in IGNORED_KEYS:
                continue
            if k not in a or k not in b:
                out.append(f"{path}.{k}: {'absent' if k not in a else _short(a[k])} → "
                           f"{'absent' if k not in b else _short(b[k])}")
                continue
            _diff(a[k], b[k], f"{path}.{k}", rtol, atol, out)
        return
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} items → {len(b)} items")
            return
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _diff(x, y, f"{path}[{i}]", rtol, atol, out)
        return
    if isinstance(a, bool) or isinstance(b, bool) or not (isinstance(a, int | float) and isinstance(b, int | float)):
        if a != b:
            out.append(f"{path}: {_short(a)} → {_short(b)}")
        return
    fa, fb = float(a), float(b)
    if math.isnan(fa) and math.isnan(fb):
        return
    if fa == fb or abs(fa - fb) <= atol + rtol * abs(fb):
        return
    out.append(f"{path}: {a!r} → {b!r}")


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 90 else text[:87] + "..."


def cells(doc: Mapping[str, Any]) -> dict[tuple[str, str], dict[str, Any]]:
    """(scene, renderer) → the record's verdict fields."""
    return {(r["scene"], r["renderer"]): {k: r.get(k) for k in VERDICT_FIELDS}
            for r in res.upgrade(dict(doc))["records"]}


def verdict_diff(a: Mapping[str, Any], b: Mapping[str, Any], rtol: float = 0.0, atol: float = 0.0
                 ) -> list[str]:
    """The differences between two results documents' verdicts, one line each ([] = the same verdicts)."""
    ca, cb = cells(a), cells(b)
    out: list[str] = []
    for key in sorted(set(ca) | set(cb)):
        name = f"{key[0]} × {key[1]}"
        if key not in ca or key not in cb:
            out.append(f"{name}: only in {'the second' if key not in ca else 'the first'} file")
            continue
        lines: list[str] = []
        _diff(ca[key], cb[key], "", rtol, atol, lines)
        out += [f"{name}: {line.lstrip('.')}" for line in lines]
    if list(a.get("renderers", [])) != list(b.get("renderers", [])):
        out.append(f"renderers: {a.get('renderers')} → {b.get('renderers')}")
    return out


def stability_diff(a: Mapping[str, Any], b: Mapping[str, Any], rtol: float = 0.0, atol: float = 0.0
                   ) -> list[str]:
    """The differences between two stability documents' results ([] = the same verdicts)."""
    out: list[str] = []
    for part, key in (("results", ("engine", "variant", "case")), ("degenerate", ("case",))):
        ca = {tuple(r[k] for k in key): r for r in a.get(part) or []}
        cb = {tuple(r[k] for k in key): r for r in b.get(part) or []}
        for k in sorted(set(ca) | set(cb)):
            name = " × ".join(k)
            if k not in ca or k not in cb:
                out.append(f"{part} {name}: only in {'the second' if k not in ca else 'the first'} file")
                continue
            lines: list[str] = []
            _diff(ca[k], cb[k], "", rtol, atol, lines)
            out += [f"{part} {name}: {line.lstrip('.')}" for line in lines]
    return out


def sweep_diff(a: Mapping[str, Any], b: Mapping[str, Any], rtol: float = 0.0, atol: float = 0.0) -> list[str]:
    """The differences between two sweep documents' grids and errors ([] = the same)."""
    out: list[str] = []
    for part in ("engines",):
        lines: list[str] = []
        _diff(a.get(part), b.get(part), "", rtol, atol, lines)
        out += [f"{part}{line}" for line in lines]
    lines = []
    _diff((a.get("config") or {}).get("axes"), (b.get("config") or {}).get("axes"), "", rtol, atol, lines)
    out += [f"config.axes{line}" for line in lines]
    lines = []
    _diff(a.get("notes") or [], b.get("notes") or [], "", rtol, atol, lines)
    out += [f"notes{line}" for line in lines]
    sa, sb = a.get("scenes") or {}, b.get("scenes") or {}
    for name in sorted(set(sa) | set(sb)):
        if name not in sa or name not in sb:
            out.append(f"scene {name}: only in {'the second' if name not in sa else 'the first'} file")
            continue
        for key in ("delta_bsdfs", "truths"):
            lines = []
            pick = (lambda t: {p: {k: c.get(k) for k in SWEEP_CELL_FIELDS} for p, c in (t or {}).items()}) \
                if key == "truths" else (lambda v: v)
            _diff(pick(sa[name].get(key)), pick(sb[name].get(key)), "", rtol, atol, lines)
            out += [f"scene {name} {key}{line}" for line in lines]
        ca = {c["id"]: {k: c.get(k) for k in SWEEP_CELL_FIELDS} for c in sa[name].get("cells") or []}
        cb = {c["id"]: {k: c.get(k) for k in SWEEP_CELL_FIELDS} for c in sb[name].get("cells") or []}
        for cid in sorted(set(ca) | set(cb)):
            if cid not in ca or cid not in cb:
                out.append(f"cell {cid}: only in {'the second' if cid not in ca else 'the first'} file")
                continue
            lines = []
            _diff(ca[cid], cb[cid], "", rtol, atol, lines)
            out += [f"cell {cid}: {line.lstrip('.')}" for line in lines]
    return out


def _load(path: Path) -> dict[str, Any]:
    if path.is_dir():
        path = path / next((n for n in ("results.json", "stability.json", "sweep.json") if (path / n).exists()),
                           "results.json")
    import json

    doc = json.loads(path.read_text(encoding="utf-8"))
    if doc.get("schema") in (STABILITY_SCHEMA, SWEEP_SCHEMA):
        return doc
    return res.load_results(path)


def summary(doc: Mapping[str, Any]) -> str:
    counts: dict[str, int] = {}
    rows = doc.get("records") or doc.get("results") or [c for s in (doc.get("scenes") or {}).values()
                                                          if isinstance(s, dict) for c in s.get("cells") or []]
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m harness.results_diff", description=__doc__.split("\n")[0])
    p.add_argument("first", type=Path, help="results.json (or its directory) of the first run")
    p.add_argument("second", type=Path, help="results.json (or its directory) of the second run")
    p.add_argument("--rtol", type=float, default=0.0, help="relative tolerance of numbers (default 0: exact)")
    p.add_argument("--atol", type=float, default=0.0, help="absolute tolerance of numbers (default 0)")
    args = p.parse_args(argv)
    try:
        docs = [_load(path) for path in (args.first, args.second)]
    except (OSError, ValueError, KeyError) as exc:
        print(f"results_diff: {exc}", file=sys.stderr)
        return 2
    kinds = [d.get("schema") for d in docs]
    if kinds[0] != kinds[1]:
        print(f"results_diff: different kinds of document ({kinds[0]}, {kinds[1]})", file=sys.stderr)
        return 2
    stability = [k == STABILITY_SCHEMA for k in kinds]
    if stability[0]:
        diffs = stability_diff(docs[0], docs[1], args.rtol, args.atol)
        n = len(docs[0].get("results") or []) + len(docs[0].get("degenerate") or [])
    elif kinds[0] == SWEEP_SCHEMA:
        diffs = sweep_diff(docs[0], docs[1], args.rtol, args.atol)
        n = sum(len(s.get("cells") or []) for s in (docs[0].get("scenes") or {}).values())
    else:
        diffs = verdict_diff(docs[0], docs[1], args.rtol, args.atol)
        n = len(cells(docs[0]))
    for label, path, doc in (("first: ", args.first, docs[0]), ("second:", args.second, docs[1])):
        print(f"{label} {path}: {summary(doc)}; schema {doc.get('schema')} v{doc.get('schema_version')}")
    if diffs:
        print(f"{len(diffs)} differences:")
        for d in diffs:
            print(f"  {d}")
        return 1
    what = ("status, reason, error, metrics, summary" if stability[0]
            else "grid, status, errors against both truths" if kinds[0] == SWEEP_SCHEMA
            else "status, reason, metrics, deviations, emulation, rays, diagnosis")
    print(f"same verdicts: all {n} cells agree ({what})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
