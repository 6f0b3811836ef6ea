"""Eric Haines's Standard Procedural Databases (SPD, 1987; github erich666/StandardProceduralDatabases) as
rtbench's own generators: ``rtbench spd NAME [--size N] [-o FILE.nff]``.

Written from the published definitions (the SPD programs read, none of their code copied); each writes the
same primitives as the SPD program, text-equal after ``%g`` formatting (tests/harness/spd/ holds the
original programs' NFF at several sizes). What lives where, one concept a module:

- databases.py   the seven by name, size ranges, writing to a stream or a file (atomically), counting
- nff.py         how SPD's library prints each NFF entity (``%g`` layout, polygon vertex removal, Surface)
- arith.py       SPD's double arithmetic: row-vector 4 × 4 matrices, its summation order, the C library's
                 transcendentals — scalar or elementwise on numpy arrays
- preorder.py    depth-first output of a complete k-ary recursion, vectorised a level at a time
- projection.py  the NFF camera as a pinhole projection (the orientation check against SPD's pictures)
- balls.py gears.py mount.py rings.py teapot.py tetra.py tree.py   one database each (its docstring is its
                 definition: geometry, size factor, primitive count, range, which way is up)
- teapot_data.py the teapot's Bézier control points and patches (data, with provenance)
"""

from __future__ import annotations

from harness.spd.databases import (
    DATABASES,
    TABLE_PRIMITIVES,
    SizeError,
    check_size,
    chunks,
    count_primitives,
    database,
    generate,
    write,
    write_file,
)

__all__ = ["DATABASES", "TABLE_PRIMITIVES", "SizeError", "check_size", "chunks", "count_primitives", "database",
           "generate", "write", "write_file"]
