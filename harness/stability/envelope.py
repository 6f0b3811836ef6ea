"""The stability envelope: per engine and variant, the range of a swept parameter that stays within tolerance.

For a sweep with values p₁ < … < pₙ and a pivot (the value that must work, e.g. scale 1), the envelope is the
largest *contiguous* run of passing values containing the pivot: ``[lo, hi]``, with ``fail_below`` /
``fail_above`` the nearest failing values just outside it (None when the whole tested range passes).

* ``scale``: pivot 1, both directions;
* ``translation``: distances 1e2 … 1e6 from the origin, pivot 0 (the scale-1 case), upwards only;
* ``coverage-tiny`` (D = 1) and ``coverage-far`` (r = 1): r/D from 1e-2 downwards — ``min_ratio`` is the
  smallest r/D such that every larger tested r/D passes (``max_distance`` = 1/min_ratio for the far family).
"""

from __future__ import annotations

from typing import Any


def _status_map(doc: dict[str, Any], engine: str, variant: str, family: str) -> dict[float, str]:
    return {
        float(r["param"]): r["status"]
        for r in doc["results"]
        if r["engine"] == engine and r["variant"] == variant and r["family"] == family
    }


def contiguous(statuses: dict[float, str], pivot: float, upwards_only: bool = False) -> dict[str, Any] | None:
    """The passing run around ``pivot`` (which must itself be tested and pass), or None."""
    values = sorted(statuses)
    if pivot not in statuses or statuses[pivot] != "pass":
        return None
    i = values.index(pivot)
    lo = hi = i
    while not upwards_only and lo > 0 and statuses[values[lo - 1]] == "pass":
        lo -= 1
    while hi + 1 < len(values) and statuses[values[hi + 1]] == "pass":
        hi += 1
    below = values[lo - 1] if lo > 0 and not upwards_only else None
    above = values[hi + 1] if hi + 1 < len(values) else None
    return {
        "lo": values[lo],
        "hi": values[hi],
        "fail_below": below,
        "fail_above": above,
        "tested": [values[0], values[-1]],
        "all_pass": below is None and above is None and all(s == "pass" for s in statuses.values()),
    }


def envelopes(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per (engine, variant) that produced results (see the module docstring for the fields)."""
    rows = []
    for v in doc["variants"]:
        engine, variant = v["engine"], v["variant"]
        mine = [r for r in doc["results"] if r["engine"] == engine and r["variant"] == variant]
        if not mine:
            continue
        counts = {s: sum(1 for r in mine if r["status"] == s) for s in ("pass", "fail", "error", "skipped")}
        scale = contiguous(_status_map(doc, engine, variant, "scale"), 1.0)
        trans_st = _status_map(doc, engine, variant, "translation")
        base = _status_map(doc, engine, variant, "scale").get(1.0)
        translation = None
        if base is not None and trans_st:
            translation = contiguous({0.0: base, **trans_st}, 0.0, upwards_only=True)
        cov: dict[str, Any] = {}
        for fam in ("coverage-tiny", "coverage-far"):
            st = _status_map(doc, engine, variant, fam)
            if not st:
                cov[fam] = None
                continue
            by_dr = {1.0 / k: s for k, s in st.items()}  # D/r ascending from the largest r/D
            run = contiguous(by_dr, min(by_dr), upwards_only=True)
            if run is None:
                cov[fam] = {
                    "min_ratio": None,
                    "fail_at": max(st),
                    "tested": [min(st), max(st)],
                    "all_pass": False,
                }
            else:
                cov[fam] = {
                    "min_ratio": 1.0 / run["hi"],
                    "fail_at": None if run["fail_above"] is None else 1.0 / run["fail_above"],
                    "tested": [min(st), max(st)],
                    "all_pass": run["all_pass"],
                }
        others = {}
        for r in mine:
            if r["family"] not in ("scale", "translation", "coverage-tiny", "coverage-far"):
                others.setdefault(r["family"], {"pass": [], "fail": [], "error": [], "skipped": []})
                others[r["family"]][r["status"]].append(r["case"])
        rows.append(
            {
                "engine": engine,
                "variant": variant,
                "precision": v.get("precision"),
                "counts": counts,
                "scale": scale,
                "translation": translation,
                "coverage_tiny": cov["coverage-tiny"],
                "coverage_far": cov["coverage-far"],
                "other_families": others,
            }
        )
    return rows
