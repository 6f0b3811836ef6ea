"""rtbench validate — check scene files against the scene schema.

Prints ``ok NAME (FILE)`` for every good file, with a note per mesh that lost zero-area triangles and the
reader's warnings (NFF: objects nearer the eye than ``hither``, a non-square image). At the
first bad file, prints every error of that file as
``FILE: FIELD: what was expected`` (NFF: ``FILE:LINE: ENTITY: what was expected``) and exits 2 (later files are
not checked). A directory stands for its scene files (:data:`harness.scene.SCENE_PATTERNS`: ``*.toml`` and
``*.nff``; sorted, not recursive; not ``rtbench.toml``).

Examples:
  rtbench validate scenes
  rtbench validate scenes/cornell-box.toml my-scene.toml tetra.nff
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_OK = 0
EXIT_USAGE = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``validate`` options: one or more scene files or directories."""
    parser.add_argument("paths", nargs="+", metavar="FILE", type=Path,
                        help="scene files (.toml, .nff), or directories of them (their *.toml and *.nff files)")
    parser.add_argument("-q", "--quiet", action="store_true", help="print only errors")


def expand_paths(paths: list[Path]) -> tuple[list[Path], list[str]]:
    """The scene files named by ``paths`` (a directory → its scene files, :func:`harness.scene.scene_files_in`)
    and problems found."""
    from harness.scene import SCENE_PATTERNS, scene_files_in

    files: list[Path] = []
    problems: list[str] = []
    for p in paths:
        if p.is_dir():
            found = scene_files_in(p)
            if not found:
                problems.append(f"{p}: no {' or '.join(SCENE_PATTERNS)} scene files in this directory")
            files.extend(found)
        else:
            files.append(p)  # a missing file is reported by load_scene as "file not found"
    return files, problems


def run(args: argparse.Namespace) -> int:
    """Validate every file in order; stop at the first bad one (exit 2)."""
    from harness.scene import SceneError, load_scene

    files, problems = expand_paths(list(args.paths))
    if problems:
        for line in problems:
            print(line, file=sys.stderr)
        return EXIT_USAGE
    for f in files:
        try:
            scene = load_scene(f)
        except SceneError as exc:
            for e in exc.errors:
                print(str(e), file=sys.stderr)
            n = len(exc.errors)
            print(f"rtbench validate: {f}: {n} error{'s' if n != 1 else ''}", file=sys.stderr)
            return EXIT_USAGE
        if not args.quiet:
            from harness.geometry_info import mesh_notes

            tris = f", {scene.triangle_count} mesh triangles" if scene.triangle_count else ""
            print(f"ok {scene.name} ({f}{tris})")
            for note in (*mesh_notes(scene), *scene.notes):
                print(f"  {f}: {note}")
    return EXIT_OK
