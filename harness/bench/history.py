"""The throughput history: one JSON line per ``rtbench bench`` run, so a slow drift shows that no A/B shows.

Every run appends one record to the history file (``--history FILE``; default ``<cache>/bench-history.jsonl``,
the per-machine cache of :func:`harness.bench.ref.cache_root`): rtbench's version, the head commit (and whether
``reference_tracer/`` had uncommitted changes; none for an installed rtbench, which is no checkout), the date,
the CPU model and core count, the configuration, the base it was compared against, and per benchmark row its
Mrays/s (median and interquartile range), × base, × bound and status. A same-run A/B compares two neighbouring
commits; a regression of 10 % per commit over five commits passes each A/B and shows only here. Absolute
figures are comparable only on one CPU model, so the report draws the trend grouped by CPU model
(:func:`trend`).

The file is append-only, one record per line (a crashed run cannot corrupt earlier lines; a torn last line
is skipped on reading).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from harness.bench.ref import cache_root, head_commit

HISTORY_NAME = "bench-history.jsonl"
SCHEMA = "rtbench.bench-history/1"


def default_path() -> Path:
    return cache_root() / HISTORY_NAME


def make_record(block: dict[str, Any]) -> dict[str, Any]:
    """The history record of a run's ``rtbench`` block (see :func:`harness.bench.gate.summary`)."""
    from harness import __version__

    commit, dirty = head_commit()
    base = block.get("base") or {}
    figures = {}
    for r in block.get("rows", []):
        figures[r["name"]] = {"mrays": r["mrays"].get("median"), "mrays_q25": r["mrays"].get("q25"),
                              "mrays_q75": r["mrays"].get("q75"),
                              "x_base": (r.get("x_base") or {}).get("median"),
                              "x_bound": (r.get("x_bound") or {}).get("median"),
                              "x_peer": r.get("x_peer"), "peer": r.get("peer"), "status": r["status"]}
    return {"schema": SCHEMA, "rtbench_version": __version__, "commit": commit, "dirty": dirty,
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "cpu": block.get("cpu"), "cores": block.get("cores"), "config": block.get("config"),
            "base_commit": base.get("commit"), "head_tree": block.get("head_tree"), "failed": block.get("failed"),
            "figures": figures}


def append(path: Path, record: dict[str, Any]) -> None:
    """Append one record as one line (``O_APPEND``: concurrent runs do not interleave within a line)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    line = (json.dumps(record, separators=(",", ":")) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)
    finally:
        os.close(fd)


def read(path: Path) -> list[dict[str, Any]]:
    """Every well-formed record of the file, oldest first (torn or foreign lines are skipped)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        return []
    out = []
    for line in text.splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and rec.get("schema") == SCHEMA and isinstance(rec.get("figures"), dict):
            out.append(rec)
    return out


def trend(records: list[dict[str, Any]], config: str) -> dict[str, dict[str, list[tuple[str, float]]]]:
    """Benchmark row → CPU model → [(commit label, Mrays/s)] in file order, for one configuration. Runs of a
    tree with uncommitted changes are labelled ``<commit>+``, those of an installed rtbench (no commit) ``v<version>``;
    a commit measured several times keeps its last figure."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for rec in records:
        if rec.get("config") != config:
            continue
        commit = rec.get("commit")
        label = (commit[:8] if commit else f"v{rec.get('rtbench_version') or '?'}") + ("+" if rec.get("dirty") else "")
        cpu = f"{rec.get('cpu')} ×{rec.get('cores')}"
        for name, fig in rec["figures"].items():
            value = fig.get("mrays")
            if isinstance(value, int | float) and value == value:
                series = out.setdefault(name, {}).setdefault(cpu, {})
                series.pop(label, None)
                series[label] = float(value)
    return {n: {c: list(s.items()) for c, s in cpus.items()} for n, cpus in out.items()}
