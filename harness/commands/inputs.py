"""Command-line inputs shared by the suite verbs (compare, sweep): executor spec, adapter overrides, scene files,
and the project file declaring command engines (``--engines FILE``, or ``rtbench.toml`` beside the scenes)."""

from __future__ import annotations

import argparse
from pathlib import Path

from harness import engines


class UsageError(ValueError):
    """Bad command-line input; the message names the option or the file."""


def resolve_suite_inputs(args: argparse.Namespace) -> tuple[dict[str, str], list[Path]]:
    """Check ``--executor`` and ``--adapter RENDERER=MODULE:CLASS`` and expand the scene arguments (paths, or the
    names of canonical scenes; default: the canonical scenes' folder) into scene files. Returns (adapter
    overrides, scene files); raises :class:`UsageError`."""
    from harness.executors_dask import check_executor_spec
    from harness.scene import SCENE_PATTERNS, collect_scene_files

    bad_executor = check_executor_spec(args.executor)
    if bad_executor:
        raise UsageError(f"--executor: {bad_executor}")
    adapters: dict[str, str] = {}
    for spec in args.adapter:
        name, _, target = spec.partition("=")
        if name not in engines.names() or ":" not in target:
            raise UsageError(f"--adapter: expected RENDERER=MODULE:CLASS, got {spec!r}")
        adapters[name] = target
    paths = [scene_argument(p) for p in args.scenes] or [canonical_folder()]
    missing = [p for p in paths if not Path(p).exists()]
    if missing:
        raise UsageError(f"{missing[0]}: file not found (nor a canonical scene: `rtbench scenes` lists them)")
    files = collect_scene_files(paths)
    if not files:
        raise UsageError(f"no scene files ({', '.join(SCENE_PATTERNS)}) in {', '.join(paths)}")
    return adapters, files


#: ``--help`` of the scene arguments of compare and sweep
SCENES_HELP = ("scene files (.toml, .nff), directories of them (their *.toml and *.nff), or names of canonical "
               "scenes (`rtbench scenes` lists them; default: every canonical scene)")


def canonical_folder() -> str:
    """The canonical scenes' folder (:func:`harness.locations.canonical_scenes_dir`); UsageError if missing."""
    from harness.locations import canonical_scenes_dir

    try:
        return str(canonical_scenes_dir())
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from None


def scene_argument(arg: str) -> str:
    """A scene argument as a path: itself when it exists, else the canonical scene of that name, else itself."""
    if Path(arg).exists():
        return arg
    from harness.locations import canonical_scene

    found = canonical_scene(arg)
    return str(found) if found is not None else arg


#: verbs that take ``--engines FILE`` (and find ``rtbench.toml`` beside their scenes, or in the current directory)
ENGINE_VERBS = ("compare", "sweep", "stability", "doctor", "render")


def add_engines_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--engines", metavar="FILE", default=None,
                        help=f"project file declaring command engines ([engines.NAME] tables; default: "
                             f"{engines.PROJECT_FILE} beside the scenes, else in the current directory)")


def pre_parse(argv: list[str]) -> argparse.Namespace:
    """``--engines`` and the existing paths among the arguments (the scenes), read before the verb's parser is
    built (its defaults and ``--help`` then name the command engines)."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--engines", default=None)
    known, rest = pre.parse_known_args(argv)
    paths = [a for a in rest[1:] if not a.startswith("-") and Path(a).exists()]
    return argparse.Namespace(engines=known.engines, scenes=paths)


def project_file(args: argparse.Namespace) -> Path | None:
    """The project file of this invocation: ``--engines FILE``; else the first ``rtbench.toml`` beside the
    scene arguments (in a directory given, or beside a file given); else ``./rtbench.toml``; else None."""
    given = getattr(args, "engines", None)
    if given:
        return Path(given)
    scenes = getattr(args, "scenes", None) or []
    one = getattr(args, "scene", None)
    if one is not None:
        scenes = [one]
    for p in map(Path, scenes):
        cand = (p if p.is_dir() else p.parent) / engines.PROJECT_FILE
        if cand.is_file():
            return cand
    cand = Path.cwd() / engines.PROJECT_FILE
    return cand if cand.is_file() else None


def activate_project(args: argparse.Namespace) -> Path | None:
    """Register the command engines of :func:`project_file` (the registry keeps them for child processes);
    returns the file, or None. A bad file raises :class:`UsageError` naming the file, field and expectation."""
    path = project_file(args)
    if path is None:
        return None
    try:
        engines.use_project(path)
    except ValueError as exc:  # ProjectError: one "file: field: message" per line
        raise UsageError(str(exc)) from None
    return path
