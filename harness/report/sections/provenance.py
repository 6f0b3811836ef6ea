"""Provenance: where, when, with what and how the results were made."""

from __future__ import annotations

from pathlib import Path
from typing import Any

name = "provenance"
title = "Provenance"


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    """The run's facts (commit, date, CPU, threads, command line…) and one row per engine."""
    prov = results["provenance"]
    labels = [("rtbench_version", "rtbench"), ("rtbench_commit", "commit"), ("date", "date"), ("cpu", "CPU"),
              ("threads", "threads"), ("python", "Python"), ("platform", "platform")]
    facts = [{"label": label, "value": "" if prov.get(key) is None else str(prov.get(key))}
             for key, label in labels]
    command = prov.get("command")
    if isinstance(command, list):
        command = " ".join(str(c) for c in command)
    engines = []
    seen = set()
    for renderer in [*results["renderers"], *prov["engines"]]:
        if renderer in seen:
            continue
        seen.add(renderer)
        e = prov["engines"].get(renderer, {})
        used = sorted({f"{r['engine']['version']} {r['engine']['variant']}".strip()
                       for r in results["records"] if r["renderer"] == renderer and r["engine"]["version"]})
        engines.append({"name": renderer, "available": e.get("available"),
                        "version": str(e.get("version") or ""), "variant": str(e.get("variant") or ""),
                        "reason": str(e.get("reason") or ""),
                        "install_command": str(e.get("install_command") or ""),
                        "used": used})
    return {"facts": facts, "command": "" if command is None else str(command), "hosts": prov["hosts"],
            "engines": engines, "results_dir": str(results_dir)}
