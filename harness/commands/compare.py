"""rtbench compare — render every scene with every engine and compare each image with the reference tracer's.

Scenes: files, folders, or names of the canonical scenes (`rtbench scenes`); default: every canonical scene.
Writes into --output (default ./reports/latest of the working directory, never rtbench's own folder):
results.json (schema rtbench.results v2), results.csv, images/<scene>/<renderer>.exr|.png (linear EXR + sRGB
PNG), .flip.png (LDR-FLIP, magma), .diff.png (|Δ|·k, k in the record as images.diff_scale),
inputs/<scene>/<renderer>/ (each engine's generated input), and the HTML report (index.html) when
harness.report is installed.
Renders and metrics are cached in OUT/.cache (reused unless --force); results.json is rewritten atomically
after every finished cell, so an interrupted run keeps what finished and the next run resumes from the cache.

Exit codes: 0 nothing failed; 1 a cell is fail or error; 2 bad usage or an invalid scene file (the other
scenes still run and are written; an invalid file takes precedence over 1 because the input must be fixed).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from harness import engines
from harness.commands.inputs import SCENES_HELP
from harness.locations import DEFAULT_OUTPUT_HELP, default_output_dir

STATUS_STYLE = {"pass": "green", "warn": "yellow", "fail": "bold red", "expected-deviation": "cyan",
                "measured": "blue", "error": "bold magenta", "skipped": "dim", "reference": "dim"}
#: Statuses whose cells print how to reproduce them (and their worst pixel) after the table.
EXPLAINED_STATUSES = ("fail", "expected-deviation", "error")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenes", nargs="*", metavar="SCENE|DIR", help=SCENES_HELP)
    parser.add_argument("--renderers", default=",".join(engines.names()),
                        help=f"comma-separated renderers (default: {','.join(engines.names())}); the reference "
                             "tracer always runs: it is the baseline")
    parser.add_argument("--output", "-o", default=None, help=f"output directory (default: {DEFAULT_OUTPUT_HELP})")
    parser.add_argument("--repeat", type=int, default=3,
                        help="renders per cell; run 1 is cold (compile_s), timings are medians of runs 2..N "
                             "(default 3)")
    parser.add_argument("--jobs", "-j", type=int, default=1, help="cells rendered in parallel (default 1); "
                        "each render gets cpu_count/jobs threads")
    parser.add_argument("--force", action="store_true", help="re-render and re-measure even cached cells")
    parser.add_argument("--diagnose", action="store_true",
                        help="per-term diagnosis for every cell (default: only cells that are not pass)")
    parser.add_argument("--timeout", type=float, default=600.0, metavar="S",
                        help="per-render timeout in seconds (default 600)")
    parser.add_argument("--executor", default="local", help="local (process pool) or dask://HOST:PORT")
    parser.add_argument("--size-scale", type=float, default=1.0, metavar="F",
                        help="multiply every scene's width and height by F (e.g. 0.25 for quick runs)")
    parser.add_argument("--no-report", action="store_true", help="do not build the HTML report")
    parser.add_argument("--adapter", action="append", default=[], metavar="RENDERER=MODULE:CLASS",
                        help=argparse.SUPPRESS)  # developer/test hook: replace a renderer's adapter


def _fail_usage(message: str) -> int:
    print(f"rtbench compare: {message}", file=sys.stderr)
    return 2


def _fmt_psnr(rec: dict[str, Any]) -> str:
    m = rec.get("metrics")
    if not m:
        return ""
    if m.get("identical"):
        return "∞"
    p = m.get("psnr")
    text = "" if p is None else f"{p:.1f}"
    if rec.get("status") == "measured" and m.get("scale_fit") is not None and m.get("psnr_scaled") is not None:
        text += f" (×{m['scale_fit']:.3g}: {m['psnr_scaled']:.1f})"
    return text


def summary_table(doc: dict[str, Any]) -> Any:
    """The compact scene × renderer table: status and PSNR (dB) per cell."""
    from rich.table import Table

    t = Table(title="rtbench compare — status / PSNR dB vs reference (measured: after the best scale ×s)",
              show_lines=False)
    t.add_column("scene")
    from harness.results import REFERENCE_STATUS

    truth = engines.lecture_truth()
    renderers = [r for r in doc["renderers"] if r != truth]
    for r in renderers:
        t.add_column(r)
    by = {(r["scene"], r["renderer"]): r for r in doc["records"]}
    for scene in doc["scenes"]:
        row = [scene]
        ref = by.get((scene, truth))
        if ref and ref["status"] not in (REFERENCE_STATUS, "pass"):
            row[0] = f"{scene} [magenta]({truth} {ref['status']})[/]"
        for r in renderers:
            rec = by.get((scene, r))
            if rec is None:
                row.append("—")
                continue
            st = rec["status"]
            psnr = _fmt_psnr(rec)
            mark = " ♻" if (rec.get("cache") or {}).get("reused") else ""
            row.append(f"[{STATUS_STYLE.get(st, '')}]{st}[/] {psnr}{mark}")
        t.add_row(*row)
    return t


def explanations(doc: dict[str, Any]) -> list[str]:
    """For every fail / expected-deviation / error cell: its reason, its worst pixel and the command that
    re-renders exactly that cell."""
    lines: list[str] = []
    for rec in doc["records"]:
        if rec["status"] not in EXPLAINED_STATUSES:
            continue
        lines.append(f"{rec['scene']} / {rec['renderer']}: {rec['status']} — {rec['reason']}")
        pix = rec.get("worst_pixel")
        if pix:
            m = rec.get("metrics") or {}
            v = m.get("max_abs")
            what = "non-finite" if m.get("nonfinite_pixels") else (f"|Δ| = {v:.3g}" if v is not None else "")
            lines.append(f"  worst pixel: ({pix[0]}, {pix[1]}) {what}".rstrip())
        if rec.get("reproduce"):
            lines.append(f"  reproduce: {rec['reproduce']}")
    return lines


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from harness.executors import EXECUTOR_SPECS
    from harness.suite import Suite, SuiteOptions, exit_code

    console = Console(stderr=False)
    renderers = [r.strip() for r in args.renderers.split(",") if r.strip()]
    unknown = [r for r in renderers if r not in engines.names()]
    if unknown:
        return _fail_usage(f"--renderers: unknown {', '.join(unknown)}; "
                           f"expected some of {', '.join(engines.names())}")
    if args.repeat < 1 or args.jobs < 1:
        return _fail_usage("--repeat and --jobs must be ≥ 1")
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        return _fail_usage("--timeout must be a positive number of seconds")
    if not (args.size_scale > 0 and math.isfinite(args.size_scale)):
        return _fail_usage("--size-scale must be a positive number")
    if args.executor != "local" and not args.executor.startswith("dask://"):
        return _fail_usage(f"--executor: unknown {args.executor!r}; "
                           f"expected one of {', '.join(EXECUTOR_SPECS)}")
    from harness.commands.inputs import UsageError, resolve_suite_inputs

    try:
        adapters, files = resolve_suite_inputs(args)
    except UsageError as exc:
        return _fail_usage(str(exc))
    outdir = Path(args.output) if args.output else default_output_dir()

    opts = SuiteOptions(outdir=outdir, renderers=renderers, repeat=args.repeat, jobs=args.jobs,
                        force=args.force, diagnose_all=args.diagnose, timeout_s=args.timeout,
                        executor=args.executor,
                        size_scale=args.size_scale, command=["rtbench", *sys.argv[1:]],
                        adapters=adapters)
    t0 = time.perf_counter()
    from harness.executors import ExecutorSpecError

    try:
        doc = _run_with_progress(console, Suite, opts, files)
    except ExecutorSpecError as exc:  # e.g. a Dask scheduler that does not answer: usage error, no traceback
        return _fail_usage(str(exc))
    wall = time.perf_counter() - t0

    console.print(summary_table(doc))
    for e in doc["scene_errors"]:
        where = f"{e['file']}: {e['field']}" if e["field"] else e["file"]
        print(f"rtbench compare: invalid scene: {where}: {e['message']}", file=sys.stderr)
    from harness.results import format_counts, headline_counts

    for line in explanations(doc):
        console.print(line, highlight=False, soft_wrap=True, markup=False)
    s = doc["suite"].get("stats", {})
    console.print(format_counts(headline_counts(doc["records"])) +
                  f"  |  suite wall {wall:.1f} s ({s.get('rendered', 0)} renders, "
                  f"{s.get('reused', 0)} reused; "
                  f"metrics {s.get('metrics_computed', 0)} computed, {s.get('metrics_reused', 0)} reused)",
                  highlight=False, soft_wrap=True)
    console.print(f"results: {outdir / 'results.json'}", highlight=False, soft_wrap=True)
    if not getattr(args, "no_report", False):
        _build_report(console, outdir)
    return exit_code(doc)


def _run_with_progress(console: Any, suite_cls: Any, opts: Any, files: list[Path]) -> dict[str, Any]:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from harness.run.scheduler import describe, phase

    with Progress(TextColumn("[progress.description]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console, transient=False) as progress:
        task = progress.add_task("rendering", total=None)

        def on_event(event: str, **info: Any) -> None:
            if event == "start":
                progress.update(task, total=info["total"])
            elif event == "record":
                rec = info["record"]
                progress.update(task, advance=1, description=f"{rec['scene']} / {rec['renderer']}: "
                                                             f"{rec['status']}")
            elif event == "diagnosis":
                progress.update(task, description=f"diagnosing {info['scene']} / {info['renderer']} "
                                                  f"({', '.join(info['terms'])})")
            else:  # the scheduler's events: a worker compiling (a phase), a dead worker, the watchdog
                text = phase(event, info)
                if text:
                    progress.update(task, description=text)
                line = describe(event, info)
                if line:
                    console.print(f"rtbench compare: {line}", highlight=False, soft_wrap=True)

        return suite_cls(opts, progress=on_event).run(files)


def _build_report(console: Any, outdir: Path) -> None:
    try:
        from harness.report import build_report
    except ImportError:
        console.print("report: harness.report is not available; results.json is written", highlight=False,
                      soft_wrap=True)
        return
    try:
        out = build_report(outdir)
    except Exception as exc:  # noqa: BLE001 - the report is an extra: its failure must not lose the results
        from harness.errors import describe_exception

        console.print(f"[yellow]report: could not build the HTML report: {describe_exception(exc)}[/]")
        return
    index = Path(out) if isinstance(out, str | Path) and str(out).endswith(".html") else outdir / "index.html"
    console.print(f"report: {index}", highlight=False, soft_wrap=True)
