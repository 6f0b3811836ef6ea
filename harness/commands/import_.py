"""rtbench import — convert a scene file of another format into an rtbench TOML scene.

``rtbench import nff IN.nff -o OUT.toml`` reads IN.nff exactly as every verb reads it (the NFF reader,
:mod:`harness.scene.nff_format`, with the ``[nff]`` options of the ``rtbench.toml`` beside it) and writes the
same scene as TOML (:meth:`harness.scene.Scene.to_toml`): every number as the shortest decimal that reads back
to the same float64 (Python's ``repr``), polygons as polygons. So the two files are one scene: the same
content hash and a bit-identical reference image. The reader's warnings (hither, a non-square image) are
printed on stderr. Exit 0 written, 2 bad input (``FILE:LINE: ENTITY: what was expected``) or usage.

Examples:
  rtbench import nff tetra.nff -o scenes/tetra.toml
  rtbench import nff balls.nff -o - | less
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_OK = 0
EXIT_USAGE = 2
#: format → the file suffix its reader is registered under in :data:`harness.scene.READERS`
FORMATS = {"nff": ".nff"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``import`` options: the format, the input file, the output file."""
    parser.add_argument("format", choices=sorted(FORMATS), help="the input file's format")
    parser.add_argument("input", type=Path, metavar="IN", help="the scene file to convert (e.g. IN.nff)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.toml",
                        help="the TOML scene file to write ('-': standard output)")
    parser.add_argument("--force", action="store_true", help="overwrite OUT.toml if it exists")


def run(args: argparse.Namespace) -> int:
    """Read, convert, write atomically."""
    from harness.scene import READERS, FieldError, SceneError

    src: Path = args.input
    reader = READERS[FORMATS[args.format]]
    try:
        try:
            text = src.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise SceneError([FieldError(str(src), "", "file not found")]) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise SceneError([FieldError(str(src), "", f"cannot read the file: {exc}")]) from None
        scene = reader(text, str(src), default_name=src.stem, source=src)
    except SceneError as exc:
        for e in exc.errors:
            print(str(e), file=sys.stderr)
        return EXIT_USAGE
    for note in scene.notes:
        print(f"{src}: {note}", file=sys.stderr)
    header = (f"# Imported from {src.name} ({args.format}) by `rtbench import {args.format}`: the same scene (content "
              f"hash {scene.content_hash()[:16]}…).\n\n")
    out = header + scene.to_toml()
    if args.output == "-":
        sys.stdout.write(out)
        return EXIT_OK
    dest = Path(args.output)
    if dest.suffix.lower() != ".toml":
        print(f"rtbench import: {dest}: expected an output file ending in .toml", file=sys.stderr)
        return EXIT_USAGE
    if dest.exists() and not args.force:
        print(f"rtbench import: {dest} exists; pass --force to overwrite it", file=sys.stderr)
        return EXIT_USAGE
    tmp = dest.with_name(f".{dest.name}.tmp")
    try:
        tmp.write_text(out, encoding="utf-8")
        tmp.replace(dest)
    except OSError as exc:
        print(f"rtbench import: {dest}: cannot write: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"wrote {dest} ({scene.name}: {len(scene.objects)} objects)")
    return EXIT_OK
