"""rtbench bench — run the intersection-throughput benchmarks (pytest-benchmark on tests/bench) and the CI
gate.

Prints Mrays/s per kernel and engine with two same-run ratios (to the memory-bandwidth bound and to Mitsuba),
the targets table and, with --compare, the gate: exit 1 when a gated figure fell by more than its
noise-derived threshold (see harness/bench.py). The CI gate is

    rtbench bench --quick --compare tests/bench/baseline.json

--save-baseline FILE --runs N makes a baseline from N consecutive runs and records their measured noise.
Environment: RTBENCH_BENCH_SLOWDOWN=k makes every kernel under test do its work k times (a deliberate
regression for testing the gate); RTBENCH_BENCH_THREADS=n sets the worker threads (quick default 1).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="the quick CI configuration (well under 2 minutes; the baseline's)")
    parser.add_argument("--json", metavar="FILE", type=Path,
                        help="write pytest-benchmark's JSON (extra_info per benchmark) to FILE")
    parser.add_argument("--compare", metavar="BASELINE", type=Path,
                        help="compare with a baseline of normalised figures; exit 1 when the gate fails")
    parser.add_argument("--save-baseline", metavar="FILE", type=Path,
                        help="write a baseline made of --runs consecutive runs (median + measured noise)")
    parser.add_argument("--runs", type=int, default=1, metavar="N",
                        help="number of consecutive runs for --save-baseline (10 recommended; default 1)")
    parser.add_argument("--noise-from", metavar="BASELINE", type=Path,
                        help="with --save-baseline: widen each threshold to the one an earlier noise series "
                             "(another baseline file) measured, e.g. under heavier load")
    parser.add_argument("--output", metavar="DIR", type=Path, default=Path("reports/latest"),
                        help="results directory: bench.json is written there and registered in results.json "
                             "'sections' if that exists (default reports/latest)")
    parser.add_argument("-k", dest="select", metavar="EXPR",
                        help="only benchmarks matching this pytest -k expression (the gate then ignores the "
                             "others)")
    parser.add_argument("--threads", type=int, metavar="N",
                        help="numba/drjit worker threads (default: 1 with --quick, all cores otherwise)")


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.markup import escape

    from harness import bench

    console = Console(width=None if sys.stdout.isatty() else 170)
    if args.runs < 1:
        print("rtbench bench: --runs: expected an integer ≥ 1", file=sys.stderr)
        return 2
    if args.runs > 1 and not args.save_baseline:
        print("rtbench bench: --runs is only used with --save-baseline", file=sys.stderr)
        return 2
    baseline: dict[str, Any] | None = None
    if args.compare:
        baseline = bench.load_baseline(args.compare)
        if baseline.get("config") != ("quick" if args.quick else "full"):
            console.print(f"[yellow]warning:[/] baseline {args.compare} was made with the "
                          f"{baseline.get('config')} configuration; this run is "
                          f"{'quick' if args.quick else 'full'}")
    env = {"RTBENCH_BENCH_THREADS": str(args.threads)} if args.threads is not None else {}

    runs: list[dict[str, Any]] = []
    for i in range(args.runs):
        if args.runs > 1:
            console.print(f"run {i + 1}/{args.runs} …")
        try:
            runs.append(bench.run_once(quick=args.quick, select=args.select, env=env))
        except bench.BenchError as exc:
            print(f"rtbench bench: {exc}", file=sys.stderr)
            return 1
    data = runs[-1]

    comparisons = bench.compare(data, baseline, partial=bool(args.select)) if baseline else None
    if baseline and baseline.get("reference_source") not in (None, data["rtbench"].get("reference_source")):
        console.print(f"[yellow]note:[/] the baseline was recorded against reference_tracer source "
                      f"{baseline.get('reference_source')}, this tree is {data['rtbench'].get('reference_source')}: "
                      "a deliberate change of the kernels needs a new baseline (--save-baseline)")
    bench.print_tables(data, comparisons, console)
    data["rtbench"] = bench.summary(data, comparisons, str(args.compare) if args.compare else None)
    data["rtbench"]["command"] = " ".join(["rtbench", *sys.argv[1:]])

    if args.json:
        _write(args.json, data)
    if args.output:
        _write(Path(args.output) / "bench.json", data)
        if bench.register_section(Path(args.output)):
            console.print(f"registered bench.json in {Path(args.output) / 'results.json'}")
            from harness.report import build_report

            console.print(f"report: {build_report(Path(args.output))}")
    if args.save_baseline:
        base = bench.make_baseline(runs, quick=args.quick, command=" ".join(["rtbench", *sys.argv[1:]]))
        if args.noise_from:
            base = bench.merge_noise(base, bench.load_baseline(args.noise_from), str(args.noise_from))
        _write(args.save_baseline, base)
        console.print(f"baseline of {len(runs)} run(s) written to {args.save_baseline}")
        for name, entry in base["benchmarks"].items():
            noise = entry["figures"][entry["figure"]]["noise"]
            console.print(f"  {escape(f'{name:34s}')} {entry['figure']:18s} {entry['value']:.4f}  "
                          f"σ {noise['sigma_rel']:.1%}  "
                          f"worst drop {noise['worst_drop_rel']:.1%}  threshold −{entry['threshold']:.0%}"
                          f"{'' if entry['gated'] else '  (not gated: too noisy)'}")

    exit_code = 0
    if data["rtbench"].get("pytest_exit", 0) not in (0, 5):
        print(f"rtbench bench: a benchmark failed (pytest exit {data['rtbench']['pytest_exit']}):\n"
              f"{data['rtbench'].get('pytest_tail', '')}", file=sys.stderr)
        exit_code = 1
    if comparisons is not None and bench.gate_failed(comparisons):
        exit_code = 1
    return exit_code


def _write(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2), encoding="utf-8")
