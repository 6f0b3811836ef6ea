"""rtbench report — rebuild the HTML report (index.html, plots, static/) of a results directory.

Reads RESULTS_DIR/results.json only (the file `rtbench compare` writes) and the images and engine inputs it
names (and, for the worst pixels' ray trees, the scene files it names when they are unchanged); writes
RESULTS_DIR/index.html (atomically), the plot SVGs beside it, RESULTS_DIR/static/ and the pixel inspector's
data RESULTS_DIR/pixels/.
Open index.html in any browser; it works offline from file://.

Exit codes: 0 report written; 2 RESULTS_DIR or its results.json missing or unreadable.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``RESULTS_DIR``: the directory holding results.json."""
    parser.add_argument("results_dir", metavar="RESULTS_DIR", type=Path,
                        help="results directory written by `rtbench compare` (holds results.json)")


def run(args: argparse.Namespace) -> int:
    """Build the report; print its path. A bad directory or results.json is a usage error (exit 2)."""
    from harness.report import ReportError, build_report

    results_dir: Path = args.results_dir
    if not results_dir.is_dir():
        print(f"rtbench report: {results_dir}: not a directory", file=sys.stderr)
        return 2
    try:
        index = build_report(results_dir)
    except ReportError as exc:
        print(f"rtbench report: {exc}", file=sys.stderr)
        return 2
    print(f"report: {index}")
    return 0
