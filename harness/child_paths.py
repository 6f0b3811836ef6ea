"""Paths handed to child processes: absolute, because a child may run in another working directory.

rtbench starts children with a working directory of their own — the selftest's ``rtbench compare`` runs in
their output folder, Mitsuba's worker and the benchmark's workers wherever their driver says — so a relative
path inherited from the user's command line (``--output reports/latest``, ``PYTHONPATH=.``) would name another
place there (issue 25: the self-test scored 0 / 10 on a fresh clone that way). Every path a child is given is
made absolute here first, against the parent's working directory.
"""

from __future__ import annotations

import os
from pathlib import Path


def absolute_search_path(value: str | None) -> str:
    """``value`` (a ``PYTHONPATH``-style list) with every entry made absolute; an empty entry — which Python
    reads as "the current directory" — becomes the parent's current directory, the one it meant."""
    if not value:
        return ""
    return os.pathsep.join(str(Path(p or ".").resolve()) for p in value.split(os.pathsep))


def with_search_path_first(env: dict[str, str], *first: str | Path) -> dict[str, str]:
    """``env`` with ``PYTHONPATH = first… : <its old entries>``, every entry absolute (no ``PYTHONPATH`` when
    both are empty)."""
    parts = [str(Path(p).resolve()) for p in first]
    old = absolute_search_path(env.get("PYTHONPATH"))
    value = os.pathsep.join([*parts, old] if old else parts)
    if value:
        env["PYTHONPATH"] = value
    else:
        env.pop("PYTHONPATH", None)
    return env
