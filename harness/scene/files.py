"""Scene files: finding them in the directories a command names (:func:`collect_scene_files`)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


def collect_scene_files(paths: Iterable[str | Path]) -> list[Path]:
    """Scene files named directly or found (``*.toml``, sorted) in named directories (not the project file
    ``rtbench.toml`` that declares command engines)."""
    from harness.engines import PROJECT_FILE

    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out.extend(f for f in sorted(p.glob("*.toml")) if f.name != PROJECT_FILE)
        else:
            out.append(p)
    return out
