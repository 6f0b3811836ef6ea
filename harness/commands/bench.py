"""rtbench bench — the throughput benchmarks, the working tree against a baseline commit, and the CI gate.

The baseline is a commit (``harness/bench/baseline.toml``: ``ref = "<commit>"``), never a table of numbers: its
``reference_tracer/`` is materialised from git and timed beside the working tree, in separate processes, on the
same rays, in interleaved rounds, in one thread (CPU time) and on all cores (wall clock). Each benchmark prints
Mrays/s, × DRAM bound, × compute, × the kernel peer (with --peers: the registry's, ``EngineSpec.bench``) and
× base, each with its spread over the rounds;
× base is the gated figure (see harness/bench/gate.py, harness/bench/stats.py). The CI gate is

    rtbench bench --quick

Exit codes: 0 gate passed (or no base), 1 a benchmark regressed, improved, or its outputs are wrong, 2 bad
usage, pytest-benchmark missing, or the baseline commit cannot be read. Deliberately changing the kernels'
speed means moving the ref in harness/bench/baseline.toml to the commit that changed them.

An installed rtbench (a wheel, no repository) runs ``rtbench bench --no-base``: the installed kernels with
their peers, from any directory, with the benchmark's code and cases from the package (:mod:`harness.bench`).
A base commit (the default, or ``--compare-ref``) is read from git and needs a git checkout of rtbench.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

#: what the throughput benchmarks run under, beyond rtbench's own modules: module → distribution (both are
#: dependencies of rtbench; an install with --no-deps can lack them)
PYTEST_MODULES = {"pytest": "pytest", "pytest_benchmark": "pytest-benchmark"}


def _peers() -> str:
    """The registry's benchmark peers, for the help: who times the kernels, who renders the frame."""
    from harness import engines

    kernel, frame = engines.bench_kernel_peer(), engines.bench_frame_peer()
    return f"{kernel or 'no engine'} on the kernels' rays, {frame or 'no engine'} on the frame"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="the quick CI configuration (128 k rays, 96×96 frame; the gate's)")
    parser.add_argument("--compare-ref", metavar="REF",
                        help="compare against this commit instead of the one harness/bench/baseline.toml names "
                             "(e.g. HEAD for a same-commit A/A run, which measures the noise)")
    parser.add_argument("--baseline", metavar="FILE", type=Path,
                        help="the baseline file naming the ref (default harness/bench/baseline.toml)")
    parser.add_argument("--no-base", action="store_true", help="time the head only (no gate)")
    parser.add_argument("--head-tree", metavar="DIR", type=Path,
                        help="time the reference_tracer in DIR/reference_tracer instead of the one beside this "
                             "harness (a patched copy: how the tests plant bugs the gate must catch)")
    parser.add_argument("--peers", action=argparse.BooleanOptionalAction, default=None,
                        help=f"also time the benchmark peers on the same work — {_peers()} — as information "
                             "(default: on for the full configuration, off with --quick)")
    parser.add_argument("--threads", choices=("1,all", "1", "all"), default="1,all",
                        help="thread configurations: one thread (CPU time) and/or all cores (wall clock)")
    parser.add_argument("--history", metavar="FILE", type=Path,
                        help="append this run's record to FILE (default ~/.cache/rtbench/bench-history.jsonl)")
    parser.add_argument("--json", metavar="FILE", type=Path,
                        help="also write the run's JSON (pytest-benchmark's, plus the rtbench block) to FILE")
    parser.add_argument("--output", metavar="DIR", type=Path, default=Path("reports/latest"),
                        help="results directory: bench.json is written there and registered in results.json "
                             "'sections' if that exists (default ./reports/latest of the working directory)")
    parser.add_argument("--cold-start", action="store_true",
                        help="instead of the throughput benchmarks: the reference kernels' compile time on an "
                             "empty numba cache, the first render, the warm start, against issue 17's targets "
                             "(harness/bench/cold_start.py; several minutes)")
    parser.add_argument("--first-hit", action="store_true",
                        help="instead of the throughput benchmarks: time to first hit on meshes of 1.3 k … 1.3 M "
                             "triangles (load + validate + build + trace, each in a fresh process), bytes per "
                             "triangle and peak RSS (harness/bench/first_hit.py)")
    parser.add_argument("-k", dest="select", metavar="EXPR",
                        help="only benchmarks matching this pytest -k expression (e.g. 'sphere and float32')")


def _usage(message: str) -> int:
    print(f"rtbench bench: {message}", file=sys.stderr)
    return 2


def missing_pytest() -> list[str]:
    """The distributions of :data:`PYTEST_MODULES` this Python cannot import."""
    import importlib.util

    return [dist for module, dist in PYTEST_MODULES.items() if importlib.util.find_spec(module) is None]


def _absolute(path: Path | None) -> Path | None:
    return None if path is None else Path(path).expanduser().absolute()


def _cold_start(console: Any, json_path: Path | None) -> int:
    from harness.bench import cold_start
    from harness.results import write_json

    console.print("cold start: compiling the reference kernels on an empty numba cache (a few minutes)…")
    try:
        measured = cold_start.measure()
    except cold_start.ColdStartError as exc:
        print(f"rtbench bench --cold-start: {exc}", file=sys.stderr)
        return 1
    cold_start.print_report(measured, console)
    if json_path is not None:
        write_json(json_path, {"rtbench": {"cold_start": measured.to_json()}})
        console.print(f"written: {json_path}")
    return 0


def _first_hit(console: Any, json_path: Path | None) -> int:
    import subprocess

    from rich.table import Table

    from harness.bench import gate
    from harness.results import write_json

    console.print("time to first hit on the displaced icosphere (a fresh process per mesh)…")
    proc = subprocess.run([sys.executable, "-m", "harness.bench.first_hit"], capture_output=True, text=True,
                          check=False, cwd=str(gate.ROOT))
    if proc.returncode != 0:
        print(f"rtbench bench --first-hit: {proc.stderr[-2000:]}", file=sys.stderr)
        return 1
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    t = Table(title="Time to first hit (float32): load + validate + build + trace; sizes; peak RSS")
    for col in ("triangles", "load s", "validate s", "build s", "trace s", "first hit s", "path",
                "bytes/triangle (accel)", "peak RSS MiB", "kernels loaded s"):
        t.add_column(col, justify="right")
    for r in rows:
        t.add_row(f"{r['triangles']:,}", f"{r['load_s']:.3f}", f"{r['validate_s']:.3f}", f"{r['build_s']:.3f}",
                  f"{r['trace_s']:.4f}", f"{r['first_hit_s']:.3f}", r["accel"]["path"],
                  f"{r['bytes_per_triangle']:.0f} ({r['accel_bytes_per_triangle']:.0f})", f"{r['peak_rss_mib']:.0f}",
                  f"{r['kernels_s']:.2f}")
    console.print(t)
    if json_path is not None:
        write_json(json_path, {"rtbench": {"first_hit": rows}})
        console.print(f"written: {json_path}")
    return 0


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from harness.bench import gate
    from harness.bench import history as bench_history
    from harness.bench import ref as bench_ref

    console = Console(width=None if sys.stdout.isatty() else 200)
    if getattr(args, "cold_start", False):
        return _cold_start(console, args.json)
    if getattr(args, "first_hit", False):
        return _first_hit(console, args.json)
    missing = missing_pytest()
    if missing:
        return _usage(f"the throughput benchmarks run under pytest-benchmark, and {' and '.join(missing)} "
                      f"{'is' if len(missing) == 1 else 'are'} not installed for {sys.executable}: "
                      f"pip install {' '.join(missing)}")
    # every path is absolute before anything runs: the pytest child and the workers run in gate.ROOT
    args.output, args.json, args.history = _absolute(args.output), _absolute(args.json), _absolute(args.history)
    started = time.perf_counter()
    head_tree = gate.ROOT
    if args.head_tree is not None:
        head_tree = args.head_tree.resolve()
        if not (head_tree / "reference_tracer" / "__init__.py").is_file():
            return _usage(f"--head-tree {args.head_tree}: expected a directory containing reference_tracer/")
    base_info: dict[str, Any] | None = None
    base_tree = None
    if not args.no_base:
        try:
            ref = args.compare_ref or bench_ref.read_baseline_ref(args.baseline or bench_ref.BASELINE_FILE)
            base = bench_ref.materialise(ref)
        except bench_ref.BaselineRefError as exc:
            return _usage(str(exc))
        base_tree = base.path
        base_info = {"ref": base.ref, "commit": base.commit, "tree_id": base.tree_id, "subject": base.subject,
                     "path": str(base.path)}
        console.print(f"base: {base.ref} = {base.commit[:12]} «{base.subject}» (reference_tracer tree "
                      f"{base.tree_id}, in {base.path})")
        if bench_ref.same_sources(base.path, gate.ROOT):
            # the same kernels as this checkout's: the base processes import the checkout, whose kernels are
            # compiled already (tools/run-tests warms them first), instead of compiling the same sources again
            # in the materialised copy. A --head-tree (a planted bug) is then timed against the checkout.
            base_tree = gate.ROOT
            base_info.update(path=str(gate.ROOT), shares_checkout=True)
            console.print(f"base: this checkout's reference_tracer is byte-identical to tree {base.tree_id}: the "
                          f"base runs from {gate.ROOT} and its numba cache")
    config = "quick" if args.quick else "full"
    peers = (not args.quick) if args.peers is None else bool(args.peers)
    settings = gate.RunSettings(config=config, head_tree=head_tree, base_tree=base_tree, peers=peers,
                                threads=args.threads, select=args.select)
    console.print(f"head: {head_tree}; {config} configuration; threads {args.threads}; peers "
                  f"{'on' if peers else 'off'}; CPU {gate.cpu_model()} ×{_cores()}")
    try:
        data = gate.run_once(settings)
    except gate.BenchError as exc:
        print(f"rtbench bench: {exc}", file=sys.stderr)
        return 1
    table = gate.rows(data)
    if not args.select:
        expected = _expected_rows(args.threads, config)
        table += gate.missing_rows(table, expected)
    block = gate.summary(data, table, base_info)
    block.update(head_tree=str(head_tree), command=" ".join(["rtbench", *sys.argv[1:]]),
                 wall_s=round(time.perf_counter() - started, 1))
    history_path = args.history or bench_history.default_path()
    record = bench_history.make_record(block)
    bench_history.append(history_path, record)
    block["history"] = {"path": str(history_path), "records": bench_history.read(history_path)[-500:]}
    data["rtbench"] = block
    gate.print_tables(table, block, console)
    setup_s = sum(float((b.get("extra_info") or {}).get("base_setup_s") or 0) for b in data.get("benchmarks", []))
    console.print(f"bench wall time {block['wall_s']:.0f} s (of which setting up head and base side by side, "
                  f"numba compiles included: {setup_s:.0f} s)")
    print("history record: " + json.dumps(record, separators=(",", ":")))
    console.print(f"history: appended to {history_path}")

    from harness.results import register_section, write_json

    if args.json:
        write_json(args.json, data)
    if args.output:
        write_json(Path(args.output) / "bench.json", data)

        if register_section(Path(args.output), "bench", "bench.json"):
            from harness.report import build_report

            console.print(f"report: {build_report(Path(args.output))}")
    if data["rtbench"].get("pytest_exit", 0) not in (0, 5):
        print(f"rtbench bench: a benchmark failed (pytest exit {data['rtbench']['pytest_exit']}):\n"
              f"{data['rtbench'].get('pytest_tail', '')}", file=sys.stderr)
        return 1
    return 1 if (base_info and gate.gate_failed(table)) or any(r.status in ("wrong-output", "missing", "error")
                                                               for r in table) else 0


def _cores() -> int:
    import os

    return os.cpu_count() or 1


def _expected_rows(threads: str, config: str) -> list[str]:
    from harness.bench import catalogue

    configs = threads.split(",")
    if _cores() < 2:
        configs = [c for c in configs if c != "all"]
    return [f"{b.name}@{c}" for c in configs for b in catalogue.benchmarks(config)]
