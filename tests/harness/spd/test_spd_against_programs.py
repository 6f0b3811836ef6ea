"""Opt-in: rtbench's generators against SPD programs built locally (fixtures/README.md says how), at sizes too
big to commit. ``RTBENCH_SPD_PROGRAMS=DIR pytest -m slow tests/harness/spd/test_spd_against_programs.py``."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from harness import spd

PROGRAMS = os.environ.get("RTBENCH_SPD_PROGRAMS")
SIZES = {"balls": [4, 5], "gears": [3, 4, 6], "mount": [6, 7], "rings": [7, 10], "teapot": [6, 12, 24],
         "tetra": [6, 8, 9], "tree": [11, 15]}

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not PROGRAMS, reason="RTBENCH_SPD_PROGRAMS (a directory of built SPD programs)"
                                                      " is not set")]


@pytest.mark.parametrize(("name", "size"), [(n, s) for n, sizes in SIZES.items() for s in sizes])
def test_equals_the_program(name: str, size: int) -> None:
    program = Path(PROGRAMS or "") / name
    theirs = subprocess.run([str(program), "-s", str(size), "-r", "1", "-c"], capture_output=True, text=True,
                            check=True, timeout=600).stdout
    assert spd.generate(name, size) == theirs
