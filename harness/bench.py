"""The benchmark runner behind ``rtbench bench``: pytest-benchmark on ``tests/bench``, normalised figures, the
CI gate against a committed baseline, the targets table.

Flow: :func:`run_pytest` runs ``pytest tests/bench -m bench`` in a child process (``RTBENCH_BENCH=1`` un-skips
the benchmarks; ``RTBENCH_BENCH_QUICK=1`` selects the quick CI configuration) and gets pytest-benchmark's
JSON;
:func:`figures` reads each benchmark's ``extra_info``; :func:`compare` checks the gated figure of every
reference-tracer benchmark against the baseline; :func:`targets` evaluates the issue's performance targets.

**What is gated.** Same-run ratios of reference-tracer benchmarks, never absolute times (those swing by 2×
between runs on a shared 2-core machine). Every round of every benchmark times, back to back with the kernel,
the streaming copy of the same bytes (``fraction_of_bound``), a compute yardstick (``ratio_to_compute``) and,
where it exists, Mitsuba on the same rays (``ratio_to_mitsuba``); each figure is the median over the rounds of
the per-round ratio. The quick configuration times process CPU time on one thread (pre-emption by other users'
processes is not charged). Mitsuba's and POV-Ray's own rows are peers: reported, never gated.

**The baseline** (``tests/bench/baseline.json``, written by ``rtbench bench --quick --save-baseline FILE
--runs 10``) holds, per benchmark and per candidate figure, the median over ``runs`` clean quick runs and its
measured run-to-run noise; a candidate's threshold is ``max(K_SIGMA·σ, K_RANGE·worst drop, FLOOR)`` where
σ = 1.4826·MAD/median and "worst drop" = the largest relative fall below the median seen in those runs. The
candidates whose threshold is ≤ :data:`MAX_THRESHOLD` are *gateable* (above it, noise would hide a 2×
regression); a benchmark with none is ``gated: false``. A benchmark fails the gate when every gateable figure
present in the run fell below ``baseline · (1 − threshold)`` (the consensus rule, see :func:`compare`).
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BENCH_DIR = ROOT / "tests" / "bench"
DEFAULT_BASELINE = BENCH_DIR / "baseline.json"

BASELINE_SCHEMA = "rtbench.bench-baseline"
BASELINE_VERSION = 1

#: the normalised figures a benchmark may be gated on, all same-run ratios (see the module docstring); the
#: baseline picks, per benchmark, the one with the least measured run-to-run noise
CANDIDATES: tuple[str, ...] = ("ratio_to_mitsuba", "ratio_to_compute", "fraction_of_bound")
#: the default figure (when a baseline entry names none)
GATED = "fraction_of_bound"
#: threshold = max(K_SIGMA·σ, K_RANGE·worst observed drop, FLOOR), see the module docstring
K_SIGMA = 4.0
K_RANGE = 1.5
FLOOR = 0.10
#: above this, noise hides a 2× slowdown (−50 %): the benchmark is reported but not gated
MAX_THRESHOLD = 0.35

#: targets of the issue: (figure label, benchmark name, extra_info key, comparison, target value, unit)
TARGETS: list[tuple[str, str, str, str, float, str]] = [
    ("ray/sphere f32, 1 sphere: fraction of bound", "test_sphere[robust-float32]", "fraction_of_bound", ">=",
     0.50, ""),
    ("ray/sphere f32, 1 sphere: × Mitsuba", "test_sphere[robust-float32]", "ratio_to_mitsuba", ">=", 3.0,
     "×"),
    ("1 000 spheres: × Mitsuba's BVH", "test_scaling_reference[1000]", "ratio_to_mitsuba", ">=", 1.0, "×"),
    ("whole frame: POV-Ray render_s / reference render_s", "test_frame", "ratio_to_povray", ">=", 1.0, "×"),
]


class BenchError(RuntimeError):
    """pytest-benchmark did not produce figures (crash, collection error); the message carries its output."""


# ---------------------------------------------------------------------------------------------------------
# Running


def run_pytest(*, quick: bool, json_path: Path, select: str | None = None, env: dict[str, str] | None = None,
               timeout_s: float = 1200.0) -> tuple[int, str]:
    """Run the benchmarks; pytest-benchmark writes its JSON to ``json_path``. Returns (exit code, output)."""
    cmd = [sys.executable, "-m", "pytest", str(BENCH_DIR), "-m", "bench", "-q", "-p", "no:cacheprovider",
           f"--benchmark-json={json_path}", "--benchmark-columns=min,median,rounds", "--benchmark-sort=name"]
    if select:
        cmd += ["-k", select]
    child_env = {**os.environ, "RTBENCH_BENCH": "1", "RTBENCH_BENCH_QUICK": "1" if quick else "0",
                 **(env or {})}
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=child_env, timeout=timeout_s)
    return proc.returncode, proc.stdout + proc.stderr


def run_once(*, quick: bool, select: str | None = None, env: dict[str, str] | None = None) -> dict[str, Any]:
    """One benchmark run; returns pytest-benchmark's JSON (raises :class:`BenchError` without figures)."""
    with tempfile.TemporaryDirectory(prefix="rtbench-bench-") as tmp:
        path = Path(tmp) / "bench.json"
        rc, output = run_pytest(quick=quick, json_path=path, select=select, env=env)
        if not path.is_file():
            raise BenchError(f"pytest-benchmark wrote no JSON (exit {rc}):\n{_tail(output)}")
        data = json.loads(path.read_text())
    data["rtbench"] = {"pytest_exit": rc, "quick": quick, "select": select,
                       "reference_source": reference_source_hash(),
                       "pytest_tail": _tail(output, 40) if rc != 0 else ""}
    if rc not in (0, 5) and not data.get("benchmarks"):
        raise BenchError(f"benchmarks failed (exit {rc}):\n{_tail(output)}")
    return data


def reference_source_hash() -> str:
    """SHA-256 (first 16 hex digits) over ``reference_tracer/*.py``: the code a baseline's figures belong to."""
    import hashlib

    h = hashlib.sha256()
    for path in sorted((ROOT / "reference_tracer").glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _tail(text: str, n: int = 30) -> str:
    return "\n".join(text.strip().splitlines()[-n:])


# ---------------------------------------------------------------------------------------------------------
# Figures


def figures(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Benchmark name → its ``extra_info`` (plus ``min_s``/``median_s``) from pytest-benchmark's JSON."""
    out: dict[str, dict[str, Any]] = {}
    for b in data.get("benchmarks", []):
        info = dict(b.get("extra_info") or {})
        stats = b.get("stats") or {}
        info["min_s"] = stats.get("min")
        info["median_s"] = stats.get("median")
        out[b["name"]] = info
    return out


def _num(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def is_gated_kind(info: dict[str, Any]) -> bool:
    """Only the reference tracer's own benchmarks are gated; peers (Mitsuba, POV-Ray) are reported."""
    return info.get("engine") == "reference" and any(_num(info.get(c)) is not None for c in CANDIDATES)


# ---------------------------------------------------------------------------------------------------------
# Baseline and noise


def noise_stats(values: list[float]) -> dict[str, float]:
    """Median, robust σ (1.4826·MAD, relative), worst relative drop below the median, relative range."""
    med = statistics.median(values)
    mad = statistics.median(abs(v - med) for v in values)
    return {"median": med, "sigma_rel": 1.4826 * mad / med if med else math.inf,
            "worst_drop_rel": max((med - v) / med for v in values) if med else math.inf,
            "range_rel": (max(values) - min(values)) / med if med else math.inf, "runs": len(values)}


def threshold_for(stats: dict[str, float]) -> float:
    """``max(K_SIGMA·σ, K_RANGE·worst drop, FLOOR)``."""
    return max(K_SIGMA * stats["sigma_rel"], K_RANGE * stats["worst_drop_rel"], FLOOR)


def make_baseline(runs: list[dict[str, Any]], *, quick: bool, command: str = "") -> dict[str, Any]:
    """The baseline of ``runs`` (pytest-benchmark JSONs of clean runs of one commit). Per reference benchmark
    and per candidate figure: the median over the runs, the noise and the threshold derived from it; the
    benchmark is gated on the candidate with the smallest threshold (if that is ≤ :data:`MAX_THRESHOLD`)."""
    per_run = [figures(r) for r in runs]
    names = sorted({n for f in per_run for n, info in f.items() if is_gated_kind(info)})
    benchmarks: dict[str, Any] = {}
    for name in names:
        cands: dict[str, Any] = {}
        for fig in CANDIDATES:
            values = [v for f in per_run if name in f and (v := _num(f[name].get(fig))) is not None]
            if len(values) < max(3, (len(runs) + 1) // 2):
                continue
            st = noise_stats(values)
            cands[fig] = {"value": st["median"], "threshold": round(threshold_for(st), 4),
                          "noise": {k: round(v, 5) for k, v in st.items()}, "values": [round(v, 5) for v in values]}
        if not cands:
            continue
        best = min(cands, key=lambda c: cands[c]["threshold"])
        first = next(f[name] for f in per_run if name in f)
        benchmarks[name] = {"figure": best, "value": cands[best]["value"], "threshold": cands[best]["threshold"],
                            "gated": cands[best]["threshold"] <= MAX_THRESHOLD, "figures": cands,
                            "kernel": first.get("kernel"), "objects": first.get("objects"),
                            "threads": first.get("threads"), "timer": first.get("timer")}
    return {
        "schema": BASELINE_SCHEMA, "schema_version": BASELINE_VERSION, "config": "quick" if quick else "full",
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": command, "host": platform.node(),
        "cpu": _cpu(), "runs": len(runs),
        "reference_source": (runs[-1].get("rtbench") or {}).get("reference_source") or reference_source_hash(),
        "method": (f"{len(runs)} consecutive clean runs of one commit; per benchmark and candidate figure "
                   f"({', '.join(CANDIDATES)}): value = median over the runs, threshold = max({K_SIGMA}·σ, "
                   f"{K_RANGE}·worst drop below the median, {FLOOR}) with σ = 1.4826·MAD/median; the benchmark is "
                   f"gated on the candidate with the smallest threshold, and not gated when that exceeds "
                   f"{MAX_THRESHOLD}"),
        "benchmarks": benchmarks,
    }


def merge_noise(baseline: dict[str, Any], other: dict[str, Any], label: str = "") -> dict[str, Any]:
    """``baseline`` with every candidate's threshold widened to ``other``'s for the same benchmark and figure
    (the relative noise of an earlier series, e.g. one measured under heavier load): values stay
    ``baseline``'s, thresholds become the larger of the two, and the gated figure is re-chosen."""
    out = json.loads(json.dumps(baseline))
    for name, entry in out["benchmarks"].items():
        theirs = (other.get("benchmarks", {}).get(name) or {}).get("figures") or {}
        for fig, cand in entry["figures"].items():
            if fig in theirs:
                cand["threshold_own"] = cand["threshold"]
                cand["threshold"] = max(float(cand["threshold"]), float(theirs[fig]["threshold"]))
                cand["noise_other"] = theirs[fig].get("noise")
        best = min(entry["figures"], key=lambda c: entry["figures"][c]["threshold"])
        entry.update(figure=best, value=entry["figures"][best]["value"],
                     threshold=entry["figures"][best]["threshold"],
                     gated=entry["figures"][best]["threshold"] <= MAX_THRESHOLD)
    out["noise_merged_from"] = {"label": label, "created": other.get("created"), "runs": other.get("runs"),
                                "reference_source": other.get("reference_source")}
    out["method"] += (f"; thresholds widened to the larger of this series and the {other.get('runs')}-run "
                      f"series {label or other.get('created')} (threshold_own keeps this series' own)")
    return out


def load_baseline(path: Path) -> dict[str, Any]:
    """Read and check a baseline file (ValueError with ``file: field: message`` on a bad one)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"{path}: baseline not found (make one with --save-baseline)") from exc
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: line {exc.lineno}: not valid JSON: {exc.msg}") from exc
    if data.get("schema") != BASELINE_SCHEMA or data.get("schema_version") != BASELINE_VERSION:
        raise ValueError(f"{path}: schema: expected {BASELINE_SCHEMA!r} v{BASELINE_VERSION}, got "
                         f"{data.get('schema')!r} v{data.get('schema_version')!r}")
    if not isinstance(data.get("benchmarks"), dict):
        raise ValueError(f"{path}: benchmarks: expected an object")
    for name, entry in data["benchmarks"].items():
        for key in ("value", "threshold"):
            if _num(entry.get(key) if isinstance(entry, dict) else None) is None:
                raise ValueError(f"{path}: benchmarks.{name}.{key}: expected a number")
    return data


# ---------------------------------------------------------------------------------------------------------
# The gate


@dataclass(frozen=True)
class Comparison:
    """One benchmark against the baseline. ``status``: ok | regressed | improved | missing | skipped | new |
    ungated. ``figure``/``baseline``/``current``/``change``/``threshold`` describe the benchmark's primary (least
    noisy) figure present in this run; ``confirmations`` maps every gateable figure compared to its change."""

    name: str
    baseline: float | None
    current: float | None
    change: float | None  # current / baseline − 1
    threshold: float | None
    status: str
    figure: str = GATED
    confirmations: dict[str, float] = field(default_factory=dict)

    @property
    def failed(self) -> bool:
        return self.status in ("regressed", "missing")


def _choices(entry: dict[str, Any]) -> list[tuple[str, float, float]]:
    """(figure, baseline value, threshold): the entry's chosen figure first, then the other candidates by
    threshold."""
    first = (str(entry.get("figure") or GATED), float(entry["value"]), float(entry["threshold"]))
    rest = sorted(((f, float(c["value"]), float(c["threshold"])) for f, c in (entry.get("figures") or {}).items()
                   if f != first[0]), key=lambda x: x[2])
    return [first, *rest]


def compare(current: dict[str, Any], baseline: dict[str, Any], *, partial: bool = False) -> list[Comparison]:
    """Compare a run (pytest-benchmark JSON) with a baseline. ``partial`` (a ``-k`` subset ran): a gated
    baseline benchmark that did not run is ``skipped``, otherwise ``missing`` (a failure).

    **Consensus rule.** A benchmark is ``regressed`` only when *every* gateable figure of it present in the run
    (threshold ≤ :data:`MAX_THRESHOLD`) fell by more than its own threshold. A real slowdown of the kernel is the
    common factor of all its same-run ratios and moves them all alike (2× slower ⇒ all −50 %, beyond every
    gateable threshold); a hiccup of one yardstick (the copy slowed by memory traffic, Mitsuba's threads
    delayed) moves only its own ratio, and the others veto the false alarm."""
    figs = figures(current)
    out: list[Comparison] = []
    for name, entry in sorted(baseline["benchmarks"].items()):
        info = figs.get(name) or {}
        present = [(f, v, t) for f, v, t in _choices(entry) if _num(info.get(f)) is not None]
        if not present:
            first = _choices(entry)[0]
            status = "skipped" if partial or not entry.get("gated", True) else "missing"
            out.append(Comparison(name, first[1], None, None, first[2], status, first[0]))
            continue
        gateable = [(f, v, t) for f, v, t in present if t <= MAX_THRESHOLD] if entry.get("gated", True) else []
        changes = {f: float(info[f]) / v - 1.0 if v else math.inf for f, v, _ in present}
        fig, base, thr = gateable[0] if gateable else present[0]
        if not gateable:
            status = "ungated"
        elif all(changes[f] < -t for f, _, t in gateable):
            status = "regressed"
        elif all(changes[f] > t for f, _, t in gateable):
            status = "improved"
        else:
            status = "ok"
        out.append(Comparison(name, base, float(info[fig]), changes[fig], thr, status, fig,
                              {f: round(changes[f], 4) for f, _, _ in gateable}))
    for name, info in sorted(figs.items()):
        if name not in baseline["benchmarks"] and is_gated_kind(info):
            fig = next(c for c in CANDIDATES if _num(info.get(c)) is not None)
            out.append(Comparison(name, None, float(info[fig]), None, None, "new", fig))
    return out


def gate_failed(comparisons: list[Comparison]) -> bool:
    return any(c.failed for c in comparisons)


# ---------------------------------------------------------------------------------------------------------
# Targets


@dataclass(frozen=True)
class Target:
    figure: str
    benchmark: str
    value: float | None
    target: str
    met: bool | None  # None: not measured in this run
    note: str = ""


def targets(data: dict[str, Any]) -> list[Target]:
    """The issue's performance targets evaluated on this run's figures (the bar is the figure, not a test)."""
    figs = figures(data)
    out = []
    for label, bench, key, op, goal, unit in TARGETS:
        info = figs.get(bench, {})
        value = info.get(key)
        note = ""
        if info.get("config") == "quick":
            note = "quick config (targets are defined on the full one)"
        if not isinstance(value, int | float):
            why = info.get("povray") or info.get("mitsuba_reason") or ("not run" if not info else f"no {key}")
            out.append(Target(label, bench, None, f"{op} {goal:g}{unit}", None, str(why)))
            continue
        met = value >= goal if op == ">=" else value <= goal
        out.append(Target(label, bench, float(value), f"{op} {goal:g}{unit}", met, note))
    return out


# ---------------------------------------------------------------------------------------------------------
# Output


def summary(data: dict[str, Any], comparisons: list[Comparison] | None,
            baseline_path: str | None) -> dict[str, Any]:
    """The ``rtbench`` block stored in bench.json beside pytest-benchmark's own keys."""
    block = dict(data.get("rtbench") or {})
    block["targets"] = [asdict(t) for t in targets(data)]
    if comparisons is not None:
        block["comparison"] = {"baseline": baseline_path, "failed": gate_failed(comparisons),
                               "rows": [asdict(c) for c in comparisons]}
    return block


def print_tables(data: dict[str, Any], comparisons: list[Comparison] | None, console: Any = None) -> None:
    """The figures table, the targets table and (with a baseline) the comparison, with rich."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = console or Console()
    figs = figures(data)
    t = Table(title="Intersection throughput (same-run ratios)", show_lines=False)
    for col in ("benchmark", "engine", "source", "objects", "rays", "Mrays/s", "bound Mrays/s", "× bound",
                "× Mitsuba", "Mitsuba Mrays/s"):
        t.add_column(col, justify="left" if col in ("benchmark", "engine", "source") else "right")
    for name, info in figs.items():
        t.add_row(escape(name), str(info.get("engine", "")), escape(str(info.get("kernel_source", ""))),
                  str(info.get("objects", "")), str(info.get("rays", "")), _f(info.get("mrays_per_s"), 1),
                  _f(info.get("bound_mrays_per_s"), 0), _f(info.get("fraction_of_bound"), 3),
                  _f(info.get("ratio_to_mitsuba"), 2), _f(info.get("mitsuba_mrays_per_s"), 1))
    console.print(t)
    frame = figs.get("test_frame")
    if frame:
        console.print(f"frame {frame.get('width')}×{frame.get('height')}: reference render_s "
                      f"{_f(frame.get('render_s'), 3)}; POV-Ray render_s "
                      f"{_f(frame.get('povray_render_s'), 3)} ({frame.get('povray', '')}); "
                      f"ratio POV-Ray/reference {_f(frame.get('ratio_to_povray'), 2)}")
    tt = Table(title="Targets")
    for col in ("figure", "value", "target", "met", "note"):
        tt.add_column(col)
    for tg in targets(data):
        met = "n/a" if tg.met is None else ("[green]met[/]" if tg.met else "[red]not met[/]")
        tt.add_row(escape(tg.figure), _f(tg.value, 3), tg.target, met, escape(tg.note))
    console.print(tt)
    if comparisons is not None:
        ct = Table(title="CI gate: normalised figures against the baseline")
        for col in ("benchmark", "figure", "baseline", "current", "change", "threshold", "all gateable figures",
                    "status"):
            ct.add_column(col, justify="left" if col in ("benchmark", "status") else "right")
        colours = {"ok": "green", "improved": "cyan", "regressed": "red", "missing": "red", "new": "yellow",
                   "ungated": "dim", "skipped": "dim"}
        for c in comparisons:
            ct.add_row(escape(c.name), c.figure, _f(c.baseline, 4), _f(c.current, 4),
                       "" if c.change is None else f"{c.change:+.1%}",
                       "" if c.threshold is None else f"−{c.threshold:.0%}",
                       " ".join(f"{k.removeprefix('ratio_to_').removeprefix('fraction_of_')}:{v:+.0%}"
                                for k, v in c.confirmations.items()),
                       f"[{colours.get(c.status, 'white')}]{c.status}[/]")
        console.print(ct)
        verdict = "[red]FAILED[/]" if gate_failed(comparisons) else "[green]passed[/]"
        console.print(f"gate {verdict}: {sum(c.failed for c in comparisons)} regression(s)")


def _f(value: Any, digits: int) -> str:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return "—"
    return f"{value:,.{digits}f}"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip() + f" ×{os.cpu_count()}"
    except OSError:
        pass
    return platform.processor() or "unknown"


def register_section(output_dir: Path, filename: str = "bench.json") -> bool:
    """Add ``"bench": filename`` to ``results.json`` "sections" when results.json exists; True if it did."""
    results = Path(output_dir) / "results.json"
    if not results.is_file():
        return False
    data = json.loads(results.read_text(encoding="utf-8"))
    sections = data.get("sections")
    if not isinstance(sections, dict):
        sections = {}
    sections["bench"] = filename
    data["sections"] = sections
    tmp = results.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2), encoding="utf-8")
    tmp.replace(results)
    return True
