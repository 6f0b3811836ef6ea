"""rtbench sweep — measure the speed–accuracy trade of every engine's own quality knobs on the same scenes.

Per scene and engine a grid of settings (one knob at a time around the engine's defaults, plus its main quality
axis: reference samples, POV-Ray +A threshold, Mitsuba lecture samples, Mitsuba physical spp) is rendered
``--repeat`` times and measured against two ground truths: the lecture truth (reference tracer, samples 16,
float64) and the physical truth (Mitsuba path tracing at up to 4096 spp, chosen to fit the budget). Scenes are
swept at reduced resolution (--size-scale, default 0.25).

Scenes: files, folders, or names of the canonical scenes (`rtbench scenes`); default: every canonical scene.
Writes into --output (default ./reports/latest of the working directory): sweep.json (schema rtbench.sweep
v1), sweep.csv (one row per cell × truth), sweep/<scene>/truth-*.png; registers the sweep in results.json's
"sections" when results.json exists and rebuilds the HTML report (its "Speed–accuracy sweep" section).
Renders and metrics are cached in OUT/.cache, shared with rtbench compare.

--budget-s (default 480) is the whole run's wall-time budget: a calibration measures each engine's cost,
the planner drops the most expensive cells first until the estimate fits, and every cut is listed in the
output and on the page. --budget-s 0 = no budget.

Exit codes: 0 the sweep ran (cells may be cut, skipped or in error: they are reported); 1 no cell could be
measured; 2 bad usage or an invalid scene file.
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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from harness.sweep import DEFAULT_BUDGET_S, DEFAULT_REPEAT, DEFAULT_SIZE_SCALE

    parser.add_argument("scenes", nargs="*", metavar="SCENE|DIR", help=SCENES_HELP)
    parser.add_argument("--renderers", default=",".join(engines.names()),
                        help=f"comma-separated engines to sweep (default: {','.join(engines.names())}); the truths "
                             "(reference, mitsuba-physical) are rendered whenever those engines are installed")
    parser.add_argument("--budget-s", type=float, default=DEFAULT_BUDGET_S, metavar="N",
                        help=f"wall-time budget of the whole sweep in seconds (default {DEFAULT_BUDGET_S:g}); "
                             "the grid is cut to fit, most expensive cells first; 0 = no budget")
    parser.add_argument("--output", "-o", default=None, help=f"results directory (default: {DEFAULT_OUTPUT_HELP})")
    parser.add_argument("--repeat", type=int, default=DEFAULT_REPEAT,
                        help=f"renders per cell; the time is the median (min–max) over them "
                             f"(default {DEFAULT_REPEAT})")
    parser.add_argument("--jobs", "-j", type=int, default=1, help="cells rendered in parallel (default 1)")
    parser.add_argument("--executor", default="local", help="local (process pool) or dask://HOST:PORT")
    parser.add_argument("--size-scale", type=float, default=DEFAULT_SIZE_SCALE, metavar="F",
                        help=f"sweep resolution = F × each scene's (default {DEFAULT_SIZE_SCALE:g})")
    parser.add_argument("--time", dest="time_metric", choices=("render_s", "wall_s"), default="render_s",
                        help="time axis: the engine's render-only time (default) or the whole engine call")
    parser.add_argument("--main-only", action="store_true",
                        help="sweep only each engine's main quality axis (no one-knob-at-a-time cells)")
    parser.add_argument("--physical-spp", type=int, default=None, metavar="SPP",
                        help="fix the physical truth's spp (default: the highest of 4096…256 that fits)")
    parser.add_argument("--timeout", type=float, default=600.0, metavar="S",
                        help="per-render timeout in seconds (default 600)")
    parser.add_argument("--force", action="store_true", help="re-render and re-measure even cached cells")
    parser.add_argument("--no-report", action="store_true", help="do not rebuild the HTML report")
    parser.add_argument("--adapter", action="append", default=[], metavar="RENDERER=MODULE:CLASS",
                        help=argparse.SUPPRESS)  # developer/test hook: replace a renderer's adapter


def _usage(message: str) -> int:
    print(f"rtbench sweep: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from harness.scene import SceneError
    from harness.sweep import Sweep, SweepOptions, load_scenes

    console = Console()
    renderers = [r.strip() for r in args.renderers.split(",") if r.strip()]
    unknown = [r for r in renderers if r not in engines.names()]
    if unknown or not renderers:
        return _usage(f"--renderers: unknown {', '.join(unknown) or '(none)'}; expected some of "
                      f"{', '.join(engines.names())}")
    if args.repeat < 1 or args.jobs < 1:
        return _usage("--repeat and --jobs must be ≥ 1")
    if not (math.isfinite(args.budget_s) and args.budget_s >= 0):
        return _usage("--budget-s must be a number of seconds ≥ 0")
    if not (args.size_scale > 0 and math.isfinite(args.size_scale)):
        return _usage("--size-scale must be a positive number")
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        return _usage("--timeout must be a positive number of seconds")
    if args.physical_spp is not None and args.physical_spp < 4:
        return _usage("--physical-spp must be ≥ 4")
    if args.executor != "local" and not args.executor.startswith("dask://"):
        return _usage(f"--executor: unknown {args.executor!r}; expected local or dask://HOST:PORT")
    from harness.commands.inputs import UsageError, resolve_suite_inputs

    try:
        adapters, files = resolve_suite_inputs(args)
    except UsageError as exc:
        return _usage(str(exc))
    try:
        scenes = load_scenes(files, args.size_scale)
    except SceneError as exc:
        for e in exc.errors:
            print(f"rtbench sweep: {e.file}: {e.field}: {e.message}" if e.field else f"{e.file}: {e.message}",
                  file=sys.stderr)
        return 2
    if args.repeat < 3:
        console.print(f"[yellow]note: --repeat {args.repeat}: timings are not medians of ≥ 3 runs[/]")
    outdir = Path(args.output) if args.output else default_output_dir()
    opts = SweepOptions(outdir=outdir, renderers=renderers, budget_s=args.budget_s or None, repeat=args.repeat,
                        jobs=args.jobs, executor=args.executor, size_scale=args.size_scale,
                        timeout_s=args.timeout, force=args.force, time_metric=args.time_metric,
                        one_at_a_time=not args.main_only, physical_truth_spp=args.physical_spp,
                        command=["rtbench", *sys.argv[1:]], adapters=adapters)
    t0 = time.perf_counter()
    from harness.executors import ExecutorSpecError

    try:
        doc = Sweep(opts, progress=_printer(console)).run(scenes)
    except ExecutorSpecError as exc:  # e.g. a Dask scheduler that does not answer: usage error, no traceback
        return _usage(str(exc))
    wall = time.perf_counter() - t0
    _summary(console, doc, wall)
    console.print(f"sweep: {outdir / 'sweep.json'}, {outdir / 'sweep.csv'}", highlight=False, soft_wrap=True)
    if not args.no_report:
        _report(console, outdir)
    measured = sum(1 for s in doc["scenes"].values() for c in s["cells"] if c["status"] == "ok"
                   and any(c["errors"].values()))
    return 0 if measured else 1


def _printer(console: Any) -> Any:
    counts = {"done": 0}

    def on(event: str, **info: Any) -> None:
        c = info.get("cell")
        if event == "phase":
            console.print(f"[bold]{info['name']}[/]: {info['count']} cell(s)", highlight=False)
        elif event == "plan":
            console.print(f"plan: {info['cells']} grid cells, estimated {info['estimated_s']:.0f} s for "
                          f"{info['left_s']:.0f} s of budget left: about {info['cuts']} will be cut (the most "
                          "expensive first; re-estimated while running)", highlight=False, soft_wrap=True)
        elif event == "cut":
            console.print(f"  cut  {c.scene} / {c.renderer} / {c.label}: {c.reason}", style="dim",
                          highlight=False, soft_wrap=True)
        elif event == "cell" and c is not None:
            counts["done"] += 1
            t = ((c.timing or {}).get("render_s") or {}).get("median")
            what = f"{t * 1000:.1f} ms" if t is not None else c.reason
            mark = " ♻" if c.cached else ""
            console.print(f"  {c.status:7s} {c.scene} / {c.renderer} / {c.label} ({c.role}): {what}{mark}",
                          highlight=False, soft_wrap=True)
        else:  # the scheduler's own events: a worker compiling, a dead worker, the watchdog
            from harness.run.scheduler import describe, phase

            line = describe(event, info) or phase(event, info)
            if line:
                console.print(f"  {line}", style="dim", highlight=False, soft_wrap=True)

    return on


def _summary(console: Any, doc: dict[str, Any], wall: float) -> None:
    from rich.table import Table

    tr = doc["truths"]
    console.print(f"lecture truth: {tr['lecture']['description']}", highlight=False, soft_wrap=True)
    console.print(f"physical truth: {tr['physical']['description']}; {tr['physical']['choice']}",
                  highlight=False, soft_wrap=True)
    console.print(f"grid: {doc['config']['grid']}; {doc['config']['resolution']}", highlight=False,
                  soft_wrap=True)
    for plane in ("lecture", "physical"):
        t = Table(title=f"time ({doc['config']['time_metric']}, median) to reach FLIP ≤ x vs the {plane} truth")
        t.add_column("scene")
        t.add_column("engine")
        for x in doc["config"]["flip_targets"]:
            t.add_column(f"≤ {x:g}")
        rows = 0
        for name, s in doc["scenes"].items():
            for r, row in s["time_to_reach"].get(plane, {}).items():
                cells = []
                for x in doc["config"]["flip_targets"]:
                    v = row.get(f"{x:g}")
                    cells.append("—" if v is None else f"{v['time'] * 1000:.1f} ms ({v['label']})")
                t.add_row(name, r, *cells)
                rows += 1
        if rows:
            console.print(t)
    for plane in ("lecture", "physical"):
        top = doc["front_counts"].get(plane, [])[:8]
        if top:
            console.print(f"on the {plane} FLIP front most often: " + "; ".join(
                f"{d['renderer']} {d['label']} ×{d['count']}" for d in top), highlight=False, soft_wrap=True)
    for name, s in doc["scenes"].items():
        lv = s.get("lecture_vs_path")
        if not lv:
            continue
        lb, beat = lv["lecture_best"], lv["path_beats_it"]
        msg = (f"{name}: best lecture-model FLIP vs physics {lb['flip_mean']:.3f} ({lb['renderer']} {lb['label']}); "
               + (f"path tracing beats it from {beat['label']} at {beat['time'] * 1000:.1f} ms"
                  if beat and beat["time"] is not None else "path tracing does not beat it within the sweep"))
        console.print(msg, highlight=False, soft_wrap=True)
    for name, s in doc["scenes"].items():
        console.print(f"forward vs backward, {name}: {_fvb_line(s.get('forward_vs_backward') or {})}",
                      highlight=False, soft_wrap=True)
    cut = doc["plan"]["cut"]
    n = sum(len(s["cells"]) for s in doc["scenes"].values())
    run = doc["run"]
    console.print(f"{n} cells, {len(cut)} cut by the budget, {run['rendered']} rendered, {run['reused']} reused "
                  f"from the cache; metrics {run['metrics_computed']} computed, {run['metrics_reused']} reused; "
                  f"sweep wall {wall:.1f} s (budget {doc['config']['budget_s'] or '∞'} s)", highlight=False,
                  soft_wrap=True)


def _fvb_line(f: dict[str, Any]) -> str:
    """One line of harness.sweep.forward_vs_backward: the ratio (a bound marked ≥/≤) with its spread, or why
    there is none and the forward plateau."""
    if f.get("status") == "ratio":
        mark = {"lower": "≥ ", "upper": "≤ ", "unbracketed": "≈ "}.get(f.get("bound") or "", "")
        sp = f.get("spread")
        return (f"t_forward / t_backward {mark}×{f['ratio']:.3g}"
                + (f" (spread ×{sp[0]:.3g}–{sp[1]:.3g})" if sp else "") + f" at {f['metric']} {f['target']:.3g}"
                + (f"; {f['note']}" if f.get("note") else ""))
    pl = f.get("plateau")
    if f.get("status") == "no-ratio" and pl:
        a, b = pl["forward_first"], pl["forward_last"]
        state = {True: "flattened", False: "still falling as 1/√spp", None: ""}[pl.get("reached")]
        bb = pl.get("backward_best")
        why = f["reason"].split(":")[0]
        why += ")" * (why.count("(") - why.count(")"))
        return (f"no ratio: {why}; forward {f['metric']} {a['error']:.3g} → {b['error']:.3g} "
                f"(spp {a['spp']} → {b['spp']}){', ' + state if state else ''}"
                + (f"; backward best {bb['error']:.3g} ({bb['label']})" if bb else ""))
    return f"{f.get('status', 'missing')}: {f.get('reason', '')}"


def _report(console: Any, outdir: Path) -> None:
    if not (outdir / "results.json").exists():
        console.print("report: no results.json in the output directory (run rtbench compare there first); "
                      "sweep.json and sweep.csv are written", highlight=False, soft_wrap=True)
        return
    try:
        from harness.report import build_report
    except ImportError:
        console.print("report: harness.report is not available", highlight=False)
        return
    try:
        index = build_report(outdir)
    except Exception as exc:  # noqa: BLE001 - the report is an extra: its failure must not lose the sweep
        from harness.errors import describe_exception

        console.print(f"[yellow]report: could not build the HTML report: {describe_exception(exc)}[/]")
        return
    console.print(f"report: {index}", highlight=False, soft_wrap=True)
