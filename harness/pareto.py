"""Exact Pareto fronts of (time, error) points, both minimised, and "time to reach error ≤ x".

A point ``p`` is *dominated* when some other point ``q`` is no worse in both coordinates and strictly better in
at least one: ``q.t ≤ p.t and q.e ≤ p.e and (q.t < p.t or q.e < p.e)``. The front is every point that is not
dominated. Ties are handled exactly by that definition:

* two points with identical ``(t, e)`` do not dominate each other: both are on the front (or both are off it);
* of two points with the same time, the one with the larger error is dominated (and vice versa for equal
  errors);
* points with a non-finite or missing coordinate take no part (they are neither on the front nor dominate).

:func:`pareto_front` is O(n log n) (sort by time then error, one pass keeping the best error so far);
:func:`pareto_front_bruteforce` is the O(n²) definition itself, for tests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def _finite(x: float | None) -> bool:
    return x is not None and isinstance(x, int | float) and math.isfinite(x)


def pareto_front(times: Sequence[float | None], errors: Sequence[float | None]) -> list[int]:
    """Indices (ascending) of the points on the front of ``(times[i], errors[i])``, both minimised."""
    if len(times) != len(errors):
        raise ValueError(f"times and errors differ in length ({len(times)} vs {len(errors)})")
    idx = [i for i in range(len(times)) if _finite(times[i]) and _finite(errors[i])]
    idx.sort(key=lambda i: (float(times[i]), float(errors[i])))  # type: ignore[arg-type]
    front: list[int] = []
    best = math.inf  # lowest error among points with a strictly smaller time
    k = 0
    while k < len(idx):
        t = float(times[idx[k]])  # type: ignore[arg-type]
        group = []  # all points with this exact time, sorted by error
        while k < len(idx) and float(times[idx[k]]) == t:  # type: ignore[arg-type]
            group.append(idx[k])
            k += 1
        e_min = float(errors[group[0]])  # type: ignore[arg-type]
        if e_min < best:  # not dominated by an earlier (faster) point; only the group's minimum survives
            front.extend(i for i in group if float(errors[i]) == e_min)  # type: ignore[arg-type]
            best = e_min
    return sorted(front)


def pareto_front_bruteforce(times: Sequence[float | None], errors: Sequence[float | None]) -> list[int]:
    """The front straight from the definition (O(n²)); the reference for :func:`pareto_front` in tests."""
    pts = [(i, float(t), float(e)) for i, (t, e) in enumerate(zip(times, errors, strict=True))  # type: ignore[arg-type]
           if _finite(t) and _finite(e)]
    out = []
    for i, t, e in pts:
        dominated = any(tq <= t and eq <= e and (tq < t or eq < e) for j, tq, eq in pts if j != i)
        if not dominated:
            out.append(i)
    return out


def time_to_reach(times: Sequence[float | None], errors: Sequence[float | None], threshold: float
                  ) -> int | None:
    """Index of the fastest point with ``error ≤ threshold`` (ties in time: the lower error, then the lower
    index), or None when no point reaches it."""
    best: int | None = None
    for i, (t, e) in enumerate(zip(times, errors, strict=True)):
        if not (_finite(t) and _finite(e)) or float(e) > threshold:  # type: ignore[arg-type]
            continue
        if best is None or (float(t), float(e)) < (float(times[best]), float(errors[best])):  # type: ignore[arg-type]
            best = i
    return best


__all__ = ["pareto_front", "pareto_front_bruteforce", "time_to_reach"]
