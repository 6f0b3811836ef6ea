"""Self-test section: the mutation score of ``rtbench selftest`` (planted engine-port bugs caught / planted), the
clean cells it checked first and one row per mutant (engine, scene, kind of bug, the status it got, caught or not,
and the known hole that lets it escape, if any). It tells a user who adds an engine how sensitive the verdicts are.

Data: ``selftest.json`` (schema ``rtbench.selftest`` v1, :mod:`harness.mutations.runner`), declared in
results.json as ``"sections": {"selftest": "selftest.json"}``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

name = "selftest"
title = "Self-test: planted bugs"


def _rows(items: Any) -> list[dict[str, Any]]:
    return [r for r in items if isinstance(r, dict)] if isinstance(items, list) else []


def context(results_dir: Path, results: dict[str, Any]) -> dict[str, Any] | None:
    from harness.report import load_section_json

    data = load_section_json(results_dir, results, "selftest")
    if data is None:
        return None
    mutants = _rows(data.get("mutants"))
    if not mutants:
        return None
    score = data.get("score") if isinstance(data.get("score"), dict) else {}
    caught = sum(1 for r in mutants if r.get("caught") is True)
    holes = [r for r in mutants if not r.get("caught") and r.get("escaped_by_known_hole")]
    return {"mutants": mutants, "clean": _rows(data.get("clean")), "clean_ok": bool(data.get("clean_ok")),
            "caught": int(score.get("caught", caught)), "planted": int(score.get("planted", len(mutants))),
            "fraction": score.get("fraction"), "quick": bool(data.get("quick")), "date": data.get("date"),
            "wall_s": data.get("wall_s"), "known_holes": len(holes), "ok": bool(data.get("ok"))}
