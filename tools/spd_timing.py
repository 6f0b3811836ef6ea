"""Time and memory of ``rtbench spd`` at the big sizes (10× the SPD table's primitives and more).

    .venv/bin/python tools/spd_timing.py                 # balls 5, tetra 10 (the issue's two)
    .venv/bin/python tools/spd_timing.py tree:16 teapot:100

Each case runs ``python -m harness.cli spd NAME --size N -o FILE`` in a fresh process and reports wall time,
the child's peak resident memory (getrusage ru_maxrss), the file's size and its primitive count.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(name: str, size: int) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / f"{name}{size}.nff"
        before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "harness.cli", "spd", name, "--size", str(size), "-o", str(out)],
                       check=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        text = out.read_text()
        prims = sum(1 for line in text.splitlines() if line.split(" ", 1)[0] in ("s", "p", "pp", "c"))
        rss = f"peak RSS {peak / 1024:.0f} MB" if peak > before else "peak RSS ≤ an earlier case's"
        return (f"{name} --size {size}: {wall:.2f} s wall, {rss}, {len(text) / 1e6:.1f} MB of NFF, "
                f"{prims} primitives")


def main(argv: list[str]) -> int:
    cases = [a.split(":") for a in argv] or [["balls", "5"], ["tetra", "10"]]
    for name, size in cases:
        print(measure(name, int(size)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
