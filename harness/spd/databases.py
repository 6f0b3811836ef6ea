"""The seven databases by name, their size ranges and the one way to write one (stdout or a file, atomically).

Every database module has ``NAME``, ``DEFAULT_SIZE`` (the SPD table's size factor), ``MIN_SIZE``/``MAX_SIZE``
and ``RANGE_NOTE`` (why the range ends there), ``SUMMARY``, ``primitives(size)`` (spheres + polygons + patches
+ cones/cylinders written) and ``chunks(size)`` (the NFF text in pieces, so the biggest sizes stream).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import TextIO

from harness.spd import balls, gears, mount, rings, teapot, tetra, tree

DATABASES: dict[str, ModuleType] = {m.NAME: m for m in (balls, gears, mount, rings, teapot, tetra, tree)}

#: the SPD Readme's table: primitives at the default size factor
TABLE_PRIMITIVES = {"balls": 7382, "gears": 9345, "mount": 8196, "rings": 8401, "teapot": 9264, "tetra": 4096,
                    "tree": 8191}


class SizeError(ValueError):
    """A size factor outside a database's range (the message names the range and why it ends)."""


def database(name: str) -> ModuleType:
    try:
        return DATABASES[name]
    except KeyError:
        raise ValueError(f"unknown database {name!r}; expected one of {', '.join(DATABASES)}") from None


def check_size(name: str, size: int) -> None:
    db = database(name)
    if not db.MIN_SIZE <= size <= db.MAX_SIZE:
        raise SizeError(f"{name}: size {size} is outside {db.MIN_SIZE}..{db.MAX_SIZE} ({db.RANGE_NOTE})")


def chunks(name: str, size: int | None = None) -> Iterator[str]:
    """The NFF of database ``name`` at ``size`` (its default when None), in pieces."""
    db = database(name)
    size = db.DEFAULT_SIZE if size is None else size
    check_size(name, size)
    return db.chunks(size)


def generate(name: str, size: int | None = None) -> str:
    return "".join(chunks(name, size))


def write(name: str, size: int | None, out: TextIO) -> None:
    for piece in chunks(name, size):
        out.write(piece)


def write_file(name: str, size: int | None, path: Path) -> None:
    """Write the NFF to ``path`` atomically: a temporary file beside it, then one ``os.replace``."""
    pieces = chunks(name, size)  # a bad size fails here, before any file exists
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="ascii", newline="\n") as f:
            for piece in pieces:
                f.write(piece)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def count_primitives(text: str) -> int:
    """Entities ``s``, ``p``, ``pp``, ``c`` in NFF text (the SPD table's "total prim.")."""
    n = 0
    for line in text.splitlines():
        head = line.split(" ", 1)[0]
        if head in ("s", "p", "pp", "c"):
            n += 1
    return n
