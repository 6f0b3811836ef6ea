"""rtbench stability — where each engine breaks: scale, translation, tiny/far spheres, grazing rays, critical
angle, coplanar polygons, cracks and degenerate input, each against an analytic (float64/mpmath) expectation.

Writes OUTPUT/stability.json (and the generated scene files under OUTPUT/stability/scenes/), registers it in
OUTPUT/results.json "sections" when that file exists, and rebuilds the HTML report there.
Exit code 0 when the reference tracer in float64 (robust, scale-aware) passes every case and validation
rejects every degenerate input; 1 otherwise (other engines' and variants' failures are findings, not errors).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness import engines
from harness.locations import DEFAULT_OUTPUT_HELP, default_output_dir
from harness.stability.runner import TRUTH_DEFAULT_VARIANT, default_renderers


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--renderers",
        nargs="+",
        metavar="NAME",
        default=default_renderers(),
        help=f"engines to test (default: {' '.join(default_renderers())}; known: {', '.join(engines.names())})",
    )
    parser.add_argument(
        "--output",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"results directory (default: {DEFAULT_OUTPUT_HELP})",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a subset of cases and reference variants (under a minute; for tests)",
    )
    parser.add_argument("--jobs", type=int, default=1, metavar="N", help="engine variants rendered at once")
    parser.add_argument("--executor", default="local", metavar="SPEC", help="executor spec (default: local)")
    parser.add_argument("--force", action="store_true",
                        help="render every case again (default: reuse the renders kept in OUTPUT/.cache)")


def run(args: argparse.Namespace) -> int:
    renderers = []
    for r in args.renderers:
        for name in r.split(","):
            if name and name not in renderers:
                renderers.append(name)
    unknown = [r for r in renderers if r not in engines.names()]
    if unknown:
        print(
            f"rtbench stability: --renderers: unknown renderer {unknown[0]!r}; "
            f"expected one of: {', '.join(engines.names())}",
            file=sys.stderr,
        )
        return 2
    if args.jobs < 1:
        print("rtbench stability: --jobs: expected an integer ≥ 1", file=sys.stderr)
        return 2
    from harness.executors import ExecutorSpecError
    from harness.executors_dask import check_executor_spec

    problem = check_executor_spec(args.executor)
    if problem:
        print(f"rtbench stability: --executor: {problem}", file=sys.stderr)
        return 2
    from harness.stability.runner import register_in_results, run_stability

    out: Path = args.output if args.output is not None else default_output_dir()
    try:  # the spec, not an executor: the scheduler makes the executor again when a worker dies
        doc = run_stability(
            out,
            renderers,
            quick=args.quick,
            jobs=args.jobs,
            executor=args.executor,
            command=["rtbench", *sys.argv[1:]],
            progress=lambda m: print(m, file=sys.stderr),
            force=args.force,
        )
    except ExecutorSpecError as exc:  # e.g. a Dask scheduler that does not answer: usage error, no traceback
        print(f"rtbench stability: --executor: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out / 'stability.json'}")
    if register_in_results(out):
        print(f"registered in {out / 'results.json'}")
        try:
            from harness.report import build_report
        except ImportError:
            pass
        else:
            try:
                print(f"report: {build_report(out)}")
            except Exception as exc:  # noqa: BLE001 - the JSON is written; a report problem is reported
                print(f"rtbench stability: report not rebuilt: {exc}", file=sys.stderr)
    _print_summary(doc)
    truth = engines.lecture_truth()
    ref = [r for r in doc["results"] if r["engine"] == truth and r["variant"] == TRUTH_DEFAULT_VARIANT]
    bad_ref = [r for r in ref if r["status"] != "pass"]
    bad_val = [d for d in doc["degenerate"] if d["status"] != "pass"]
    for r in bad_ref:
        print(f"reference float64 FAILS {r['case']}: {r['summary'] or r['reason']}", file=sys.stderr)
    for d in bad_val:
        print(f"validation does not reject {d['case']}: {d['message']}", file=sys.stderr)
    return 1 if bad_ref or bad_val else 0


def _span(env: dict | None, key_lo: str = "lo", key_hi: str = "hi") -> str:
    if not env:
        return "—"
    return f"{env[key_lo]:g} … {env[key_hi]:g}"


def _print_summary(doc: dict) -> None:
    print(
        f"{'engine':<12} {'variant':<28} {'pass':>4} {'fail':>4} {'err':>3}  {'scale':<16} {'translation':<12} "
        f"{'min r/D':<8}"
    )
    for e in doc["envelope"]:
        c = e["counts"]
        tr = e["translation"]["hi"] if e["translation"] else None
        cov = [x["min_ratio"] for x in (e["coverage_tiny"], e["coverage_far"]) if x]
        mr = max((x for x in cov if x is not None), default=None) if cov and None not in cov else None
        print(
            f"{e['engine']:<12} {e['variant']:<28} {c['pass']:>4} {c['fail']:>4} {c['error']:>3}  "
            f"{_span(e['scale']):<16} {'—' if tr is None else f'≤ {tr:g}':<12} {'—' if mr is None else f'{mr:g}':<8}"
        )
    for m in doc["mechanisms"]:
        print(f"  {m['engine']} {m['variant']}: {m['mechanism']}: {m['figure']}")
