"""Printed benchmark of ``rtbench compare``: the canonical suite cold (empty cache), then warm (unchanged).

Run: ``.venv/bin/python -m harness.bench.suite_speed [--size-scale 1] [--jobs 1] [--repeat 3] [--keep DIR]``.
Targets (docs: issue "Cache and resume"): cold ≤ 3 min on 2 cores at default sizes; warm rerun ≤ 10 s. Each
figure is the wall time of the whole ``rtbench compare`` process (interpreter start, imports, report build),
measured here; nothing is asserted (the machine is shared, so the figures are indicative).
A script, not a benchmark case: neither ``pytest tests/`` nor ``rtbench bench`` runs it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the checkout (its scenes/)


def run(outdir: Path, extra: list[str]) -> tuple[float, int, dict]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(ROOT / "scenes"), "--output",
                        str(outdir), *extra], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    doc = json.loads((outdir / "results.json").read_text()) if (outdir / "results.json").exists() else {}
    if p.returncode not in (0, 1):
        sys.stderr.write(p.stdout[-3000:] + p.stderr[-3000:])
    return wall, p.returncode, doc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-scale", default="1")
    ap.add_argument("--jobs", default="1")
    ap.add_argument("--repeat", default="3")
    ap.add_argument("--renderers", default=None)
    ap.add_argument("--keep", default=None, help="output directory to use (default: a temporary one)")
    a = ap.parse_args()
    extra = ["--size-scale", a.size_scale, "--jobs", a.jobs, "--repeat", a.repeat]
    if a.renderers:
        extra += ["--renderers", a.renderers]
    with tempfile.TemporaryDirectory(prefix="rtbench-suite-speed-") as tmp:
        out = Path(a.keep) if a.keep else Path(tmp) / "out"
        cold, rc_cold, doc = run(out, extra + ["--force"])
        warm, rc_warm, doc2 = run(out, extra)
    stats_c = doc.get("suite", {}).get("stats", {})
    stats_w = doc2.get("suite", {}).get("stats", {})
    n = len(doc.get("records", []))
    print(f"rtbench compare suite ({n} records, size-scale {a.size_scale}, jobs {a.jobs}, repeat {a.repeat})")
    print(f"  cold: {cold:7.1f} s  (exit {rc_cold}; {stats_c.get('rendered', 0)} renders, "
          f"{stats_c.get('metrics_computed', 0)} metric pairs)   target ≤ 180 s")
    print(f"  warm: {warm:7.1f} s  (exit {rc_warm}; {stats_w.get('rendered', 0)} renders, "
          f"{stats_w.get('reused', 0)} reused)   target ≤ 10 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
