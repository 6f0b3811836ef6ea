"""Command-line inputs shared by the suite verbs (compare, sweep): executor spec, adapter overrides, scene files."""

from __future__ import annotations

import argparse
from pathlib import Path

from harness import engines

ROOT = Path(__file__).resolve().parents[2]


class UsageError(ValueError):
    """Bad command-line input; the message names the option or the file."""


def resolve_suite_inputs(args: argparse.Namespace) -> tuple[dict[str, str], list[Path]]:
    """Check ``--executor`` and ``--adapter RENDERER=MODULE:CLASS`` and expand the scene arguments (default: the
    repository's scenes/) into scene files. Returns (adapter overrides, scene files); raises :class:`UsageError`."""
    from harness.executors_dask import check_executor_spec
    from harness.suite import collect_scene_files

    bad_executor = check_executor_spec(args.executor)
    if bad_executor:
        raise UsageError(f"--executor: {bad_executor}")
    adapters: dict[str, str] = {}
    for spec in args.adapter:
        name, _, target = spec.partition("=")
        if name not in engines.names() or ":" not in target:
            raise UsageError(f"--adapter: expected RENDERER=MODULE:CLASS, got {spec!r}")
        adapters[name] = target
    paths = args.scenes or [str(ROOT / "scenes")]
    missing = [p for p in paths if not Path(p).exists()]
    if missing:
        raise UsageError(f"{missing[0]}: file not found")
    files = collect_scene_files(paths)
    if not files:
        raise UsageError(f"no scene files (*.toml) in {', '.join(paths)}")
    return adapters, files
