"""Time and memory of ``rtbench spd`` at the big sizes (10× the SPD table's primitives and more).

    .venv/bin/python tools/spd_timing.py                 # balls 5, tetra 10 (the issue's two)
    .venv/bin/python tools/spd_timing.py tree:16 teapot:100

Each case runs ``python -m harness.cli spd NAME --size N -o FILE`` in a fresh process and reports wall time,
the child's peak resident memory (its own ru_maxrss, from wait4), the file's size and its primitive count.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(name: str, size: int) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / f"{name}{size}.nff"
        t0 = time.perf_counter()
        child = subprocess.Popen([sys.executable, "-m", "harness.cli", "spd", name, "--size", str(size), "-o",
                                  str(out)], cwd=ROOT)
        _, status, usage = os.wait4(child.pid, 0)  # this child's own rusage (RUSAGE_CHILDREN is a running max)
        wall = time.perf_counter() - t0
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode:
            raise SystemExit(f"{name} --size {size}: exit {child.returncode}")
        nbytes, prims = out.stat().st_size, 0
        with out.open() as f:
            for line in f:
                prims += line.split(" ", 1)[0].rstrip("\n") in ("s", "p", "pp", "c")
        return (f"{name} --size {size}: {wall:.2f} s wall, peak RSS {usage.ru_maxrss / 1024:.0f} MB, "
                f"{nbytes / 1e6:.1f} MB of NFF, {prims} primitives")


def main(argv: list[str]) -> int:
    cases = [a.split(":") for a in argv] or [["balls", "5"], ["tetra", "10"]]
    for name, size in cases:
        print(measure(name, int(size)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
