"""rtbench selftest — plant known engine-port bugs in copies of the harness and check that the verdicts catch them.

Each mutant of harness/mutations/catalogue.py (a light off by a factor, the specular exponent off by one, a
missing 1 − kt compensation, kt instead of kt² in a shadow, a handedness flip, the fov treated as horizontal, a
NaN pixel, TIR weighted kr, a polygon normal flipped, …) is applied to a copy of harness/ that the whole
`rtbench compare` run imports (CLI, spawned workers, Mitsuba subprocess), on the smallest canonical scene that
exercises its term, at 1/4 size. The clean copy runs the same cells first and must pass them. A mutant is
caught when its cell is `fail`; `pass`, `warn` and `expected-deviation` are escapes. The table and the
mutation score (caught / planted) are printed and written to OUTPUT/selftest.json, which the HTML report shows
as its "Self-test" section (results.json in OUTPUT gets "sections": {"selftest": "selftest.json"}).

    rtbench selftest --quick          # the CI subset (under 3 minutes on 2 cores)
    rtbench selftest                  # every mutant
    rtbench selftest --mutant NAME    # one mutant (repeatable); --list shows them

Exit codes: 0 the clean cells pass and every mutant is caught; 1 a mutant escaped (or errored) or a clean cell
did not pass; 2 bad usage (an unknown mutant, a patch that no longer applies to this tree).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from harness.locations import DEFAULT_OUTPUT_HELP, default_output_dir


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="only the quick subset (what CI runs)")
    parser.add_argument("--mutant", action="append", default=[], metavar="NAME",
                        help="run only this mutant (repeatable; see --list)")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument("--output", "-o", default=None,
                        help=f"directory for selftest.json and the runs (default {DEFAULT_OUTPUT_HELP}); when it "
                             "holds a results.json the report gets the selftest section")
    parser.add_argument("--jobs", "-j", type=int, default=1,
                        help="compare runs at a time (default 1: each run uses every core for its render)")
    parser.add_argument("--timeout", type=float, default=300.0, metavar="S",
                        help="per-render timeout of every cell in seconds (default 300)")
    parser.add_argument("--no-report", action="store_true", help="do not rebuild the HTML report")


def _usage(message: str) -> int:
    print(f"rtbench selftest: {message}", file=sys.stderr)
    return 2


def table(doc: dict[str, Any]) -> Any:
    """The rich table: one row per mutant with the status it got and whether it was caught."""
    from rich.table import Table

    t = Table(title="rtbench selftest — planted bugs (each must make its cell fail)")
    for col in ("mutant", "engine", "scene", "status", "caught"):
        t.add_column(col)
    for r in doc["mutants"]:
        if r["caught"]:
            caught = "[green]yes[/]"
        elif r.get("escaped_by_known_hole"):
            caught = "[yellow]no (known hole)[/]"
        else:
            caught = "[bold red]NO[/]"
        t.add_row(r["name"], r["engine"], r["scene"], r["status"], caught)
    return t


def score_line(doc: dict[str, Any]) -> str:
    """``mutation score: 19/21 caught (90 %)`` plus the clean-tree verdict."""
    sc = doc["score"]
    frac = f" ({100 * sc['fraction']:.0f} %)" if sc["fraction"] is not None else ""
    clean = "clean tree passes its cells" if doc["clean_ok"] else "CLEAN TREE DOES NOT PASS its cells"
    return f"mutation score: {sc['caught']}/{sc['planted']} caught{frac}; {clean}"


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from harness.mutations.catalogue import MUTANTS, select
    from harness.mutations.tree import PatchError

    console = Console(width=None if sys.stdout.isatty() else 160)  # a log keeps whole mutant names
    if args.list:
        for m in MUTANTS:
            flags = " [quick]" if m.quick else ""
            console.print(f"{m.name}{flags}: {m.engine} on {m.scene} — {m.kind}", highlight=False, markup=False)
        return 0
    if args.jobs < 1:
        return _usage("--jobs must be ≥ 1")
    if not args.timeout > 0:
        return _usage("--timeout must be a positive number of seconds")
    if args.quick and args.mutant:
        return _usage("--quick and --mutant are exclusive: --quick selects the CI subset")
    try:
        mutants = select(args.mutant, quick=args.quick)
    except KeyError as exc:
        return _usage(str(exc.args[0]))
    outdir = Path(args.output) if args.output else default_output_dir()

    from harness.mutations.runner import run_selftest, write_selftest

    t0 = time.perf_counter()
    try:
        doc = run_selftest(mutants, outdir, quick=args.quick, jobs=args.jobs, timeout_s=args.timeout,
                           progress=lambda msg: console.print(msg, highlight=False, markup=False))
    except PatchError as exc:
        return _usage(f"a mutant no longer applies to this tree: {exc}")
    console.print(table(doc))
    for c in doc["clean"]:
        if not c["ok"]:
            console.print(f"clean tree: {c['scene']} / {c['engine']}: {c['status']} (expected "
                          f"{' or '.join(c['expected'])}) — {c['reason']}", highlight=False, markup=False)
    for r in doc["mutants"]:
        if not r["caught"]:
            why = f"; known hole: {r['known_hole']}" if r.get("escaped_by_known_hole") else ""
            console.print(f"escaped: {r['name']} ({r['kind']}): {r['status']} — {r['reason']}{why}",
                          highlight=False, markup=False, soft_wrap=True)
            console.print(f"  reproduce: {r['reproduce']}", highlight=False, markup=False, soft_wrap=True)
    console.print(score_line(doc) + f"  |  {time.perf_counter() - t0:.0f} s", highlight=False)
    path = write_selftest(outdir, doc)
    console.print(f"selftest: {path}", highlight=False)
    from harness.results import register_section

    if register_section(outdir, "selftest", path.name) and not args.no_report:
        try:
            from harness.report import build_report

            console.print(f"report: {build_report(outdir)}", highlight=False)
        except Exception as exc:  # noqa: BLE001 - the report is an extra: selftest.json is written
            from harness.errors import describe_exception

            console.print(f"[yellow]report: could not build the HTML report: {describe_exception(exc)}[/]")
    return 0 if doc["ok"] else 1
