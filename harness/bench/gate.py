"""The runner behind ``rtbench bench``: the throughput benchmarks, head against a baseline commit, and the gate.

Flow: :func:`run_pytest` runs pytest-benchmark on this package's benchmark cases (:mod:`harness.bench.cases`,
by path, with :mod:`harness.bench.pytest_plugin` and this package's ``pytest.ini``: no repository, no
``tests/``) in a child process, with the head tree, the materialised base tree (:mod:`harness.bench.ref`) and
the configuration as the plugin's options; every benchmark's ``extra_info`` carries the raw measurement of
:mod:`harness.bench.driver` (per-round head and base seconds, output checks, yardsticks); :func:`rows` turns
those into figures and :func:`gate_failed` into the verdict; :mod:`harness.bench.history` appends the run to
the history.

**What is gated**, per benchmark and thread configuration (one thread on CPU time, all cores on wall clock):
the head/base time ratio of the same work measured in interleaved rounds in the same run, judged by
:func:`harness.bench.stats.ab_verdict` (significance *and* a minimum effect). A benchmark also fails when its
outputs are wrong (the oracle check, or for the frame: its image against the base's, PSNR ≥ 100 dB), when a
frame's rays by kind differ from the base's on the same scene (the same image with twice the rays is a
regression of the work, and a deliberate change of the model moves the ref), or when the head and the base did
not time identical inputs. A benchmark the base cannot run (a kernel its ``bench_entry`` lacks) is ``new, not
gated`` until the ref moves. Yardstick ratios (× DRAM bound, × compute, × the kernel peer) are information and the
absolute targets, never the gate: they move with the CPU.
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
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from harness.bench import stats

#: the directory holding ``harness/`` and ``reference_tracer/``: this checkout, or site-packages of an install
ROOT = Path(__file__).resolve().parents[2]
#: the benchmark cases pytest-benchmark runs, the whole pytest configuration of that run, and the plugins it
#: loads (autoload off): pytest-benchmark and the one that gives the cases their marker, options and fixtures
CASES = Path(__file__).resolve().parent / "cases.py"
PYTEST_INI = Path(__file__).resolve().parent / "pytest.ini"
PLUGINS = ("pytest_benchmark.plugin", "harness.bench.pytest_plugin")
#: what a user's environment could add to the pytest run (options, plugins): removed from its environment
PYTEST_ENV = ("PYTEST_ADDOPTS", "PYTEST_PLUGINS")
#: variables an enclosing pytest run sets for its own processes (pytest-xdist's worker id, the current test):
#: inherited, ``PYTEST_XDIST_WORKER`` makes pytest-benchmark disable every benchmark ("xdist plugin is active")
#: and write no JSON — the bench run is its own pytest session, so every ``PYTEST_*`` of another one is removed
PYTEST_RUN_PREFIXES = ("PYTEST_XDIST_", "PYTEST_CURRENT_TEST")

#: statuses that fail the gate
FAILING = frozenset({"regressed", "improved", "wrong-output", "rays-changed", "inputs-differ", "missing",
                     "error"})

#: targets of the issues: (label, benchmark row, figure key, comparison, target value, unit). Defined on the
#: full configuration with all cores. ``{kernel_peer}`` / ``{frame_peer}`` in a label are the registry's
#: benchmark peers (:func:`peer_names`): ``x_peer`` is the kernel peer's time over the reference's on the same
#: rays, ``x_frame_peer`` the frame peer's frame render_s over the reference's.
TARGETS: list[tuple[str, str, str, str, float, str]] = [
    ("ray/sphere f32, 1 sphere: × DRAM bound", "sphere[robust-float32]@all", "x_bound", ">=", 0.50, ""),
    ("ray/sphere f32, 1 sphere: × {kernel_peer}", "sphere[robust-float32]@all", "x_peer", ">=", 3.0, "×"),
    ("1 000 spheres: × {kernel_peer}'s BVH", "closest-hit[1000]@all", "x_peer", ">=", 1.0, "×"),
    ("whole frame: {frame_peer} render_s / reference render_s", "frame@all", "x_frame_peer", ">=", 1.0, "×"),
]


def peer_names() -> dict[str, str]:
    """``{"kernel_peer", "frame_peer"}``: the registry's benchmark peers (``EngineSpec.bench``), or "peer"."""
    from harness import engines

    return {"kernel_peer": engines.bench_kernel_peer() or "peer", "frame_peer": engines.bench_frame_peer() or "peer"}


class BenchError(RuntimeError):
    """pytest-benchmark did not produce figures (crash, collection error); the message carries its output."""


# ---------------------------------------------------------------------------------------------------------
# Running


@dataclass(frozen=True)
class RunSettings:
    """One ``rtbench bench`` run: ``config`` quick | full; ``head_tree``/``base_tree`` the directories holding
    the ``reference_tracer`` to time (base None: no gate); ``peers`` time the registry's benchmark peers
    (``EngineSpec.bench``: the kernel peer on the same rays, the frame peer's render) as information;
    ``threads`` "1,all" | "1" | "all"; ``select`` a pytest ``-k`` expression."""

    config: str = "quick"
    head_tree: Path = ROOT
    base_tree: Path | None = None
    peers: bool = False
    threads: str = "1,all"
    select: str | None = None


def pytest_command(settings: RunSettings, json_path: Path) -> list[str]:
    """The pytest child's command line (see the module docstring). Every path in it is absolute: the child runs
    in :data:`ROOT`, so that it imports this very ``harness``, not one in the caller's working directory."""
    from harness.bench.ref import numba_cache_root

    cmd = [sys.executable, "-m", "pytest", str(CASES), "-c", str(PYTEST_INI), "--rootdir", str(CASES.parent)]
    for plugin in PLUGINS:
        cmd += ["-p", plugin]
    cmd += ["-m", "bench", "-q", f"--benchmark-json={Path(json_path).absolute()}", "--benchmark-columns=min,rounds",
            "--benchmark-sort=name", f"--rtbench-config={settings.config}",
            f"--rtbench-head-tree={Path(settings.head_tree).absolute()}",
            f"--rtbench-numba-cache={numba_cache_root().absolute()}", f"--rtbench-threads={settings.threads}"]
    if settings.base_tree is not None:
        cmd.append(f"--rtbench-base-tree={Path(settings.base_tree).absolute()}")
    if settings.peers:
        cmd.append("--rtbench-peers")
    if settings.select:
        cmd += ["-k", settings.select]
    return cmd


def pytest_env() -> dict[str, str]:
    """The pytest child's environment: this one without :data:`PYTEST_ENV` and an enclosing pytest run's own
    variables (:data:`PYTEST_RUN_PREFIXES`), plugin autoload off."""
    env = {k: v for k, v in os.environ.items() if k not in PYTEST_ENV and not k.startswith(PYTEST_RUN_PREFIXES)}
    env["PYTEST_DISABLE_PLUGIN_AUTOLOAD"] = "1"
    return env


def run_pytest(settings: RunSettings, json_path: Path, timeout_s: float = 3600.0) -> tuple[int, str]:
    """Run the benchmarks; pytest-benchmark writes its JSON to ``json_path``. Returns (exit code, output)."""
    proc = subprocess.run(pytest_command(settings, json_path), cwd=ROOT, capture_output=True, text=True,
                          env=pytest_env(), timeout=timeout_s)
    return proc.returncode, proc.stdout + proc.stderr


def run_once(settings: RunSettings) -> dict[str, Any]:
    """One benchmark run; returns pytest-benchmark's JSON (raises :class:`BenchError` without figures)."""
    with tempfile.TemporaryDirectory(prefix="rtbench-bench-") as tmp:
        path = Path(tmp) / "bench.json"
        rc, output = run_pytest(settings, path)
        if not path.is_file():
            raise BenchError(f"pytest-benchmark wrote no JSON (exit {rc}):\n{_tail(output)}")
        data = json.loads(path.read_text())
    data["rtbench"] = {"pytest_exit": rc, "config": settings.config, "select": settings.select,
                       "threads": settings.threads, "peers": settings.peers,
                       "pytest_tail": _tail(output, 60) if rc != 0 else ""}
    if rc not in (0, 1, 5) and not data.get("benchmarks"):
        raise BenchError(f"benchmarks failed (exit {rc}):\n{_tail(output)}")
    return data


def _tail(text: str, n: int = 30) -> str:
    return "\n".join(text.strip().splitlines()[-n:])


# ---------------------------------------------------------------------------------------------------------
# Figures


def _num(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


@dataclass(frozen=True)
class Row:
    """One benchmark in one thread configuration: figures (median and interquartile range over rounds) and the
    verdict. ``x_base`` is the head's speed relative to the base (base time / head time: > 1 faster)."""

    name: str  # "<benchmark>@<thread config>"
    benchmark: str
    thread_config: str
    threads: int | None
    clock: str
    kernel: str
    dtype: str
    objects: int | None
    rays: int | None
    mrays: dict[str, float]
    x_bound: dict[str, float] | None
    x_compute: float | None
    x_peer: float | None
    x_peer_spread: dict[str, float] | None
    x_base: dict[str, float] | None
    x_frame_peer: float | None
    verdict: dict[str, Any] | None
    status: str
    reason: str
    check: dict[str, Any] = field(default_factory=dict)
    bound_note: str = ""
    frame_rays: dict[str, Any] | None = None
    input_hash: str = ""
    #: the benchmark peers these figures are of (``x_peer``: the kernel peer, ``x_frame_peer``: the frame peer)
    peer: str = ""
    frame_peer: str = ""
    x_embreex: dict[str, float] | None = None  # embreex's time / the head's per round (mesh benchmarks)
    embreex_note: str = ""
    #: mesh closest hit: the head's build of the mesh (pack + BVH, wall seconds, once) and the packed bytes
    build_s: float | None = None
    packed_bytes: int | None = None

    @property
    def failed(self) -> bool:
        return self.status in FAILING


def _row(b: dict[str, Any]) -> Row:
    e = b.get("extra_info") or {}
    name = f"{e.get('benchmark', b.get('name'))}@{e.get('thread_config', '?')}"
    rays = int(e["rays"]) if _num(e.get("rays")) is not None else None
    head_s = [float(x) for x in e.get("head_s") or []]
    base_s = [float(x) for x in e.get("base_s") or []]
    mrays = stats.spread([rays / s / 1e6 for s in head_s if s > 0]) if rays else stats.spread([])
    x_bound = None
    note = ""
    bound = e.get("bound") if isinstance(e.get("bound"), dict) else None
    bpr = _num(e.get("bytes_per_ray"))
    if bound and bpr and rays:
        bound_mrays = float(bound["bytes_per_s"]) / bpr / 1e6
        x_bound = {k: v / bound_mrays for k, v in mrays.items()}
        x_bound["bound_mrays"] = bound_mrays
        ws = rays * bpr
        if x_bound["median"] > 1.0:
            note = (f"measurement error: {x_bound['median']:.2f}× the DRAM bound — its working set "
                    f"({ws / 2**20:.1f} MiB) {'fits' if ws < bound['llc_bytes'] else 'does not fit'} the "
                    f"{bound['llc_bytes'] / 2**20:.1f} MiB last-level cache, so it did not stream from DRAM")
        elif ws < bound["llc_bytes"]:
            note = f"working set {ws / 2**20:.1f} MiB < LLC {bound['llc_bytes'] / 2**20:.1f} MiB: cache, not DRAM"
    compute = _num(e.get("compute_s"))
    x_compute = compute / statistics.median(head_s) if compute and head_s else None
    peer = [float(x) for x in e.get("peer_s") or []]
    x_peer_spread = (stats.spread([p / h for p, h in zip(peer, head_s, strict=False)])
                     if peer and head_s else None)
    x_peer = x_peer_spread["median"] if x_peer_spread else None
    frame = _num(e.get("frame_peer_render_s"))
    x_frame_peer = frame / min(head_s) if frame and head_s else None
    emb = [float(x) for x in e.get("embreex_s") or []]
    x_embreex = stats.spread([p / h for p, h in zip(emb, head_s, strict=False)]) if emb and head_s else None
    check = e.get("check") if isinstance(e.get("check"), dict) else {}
    verdict = None
    x_base = None
    frame_rays = None
    if check and "head_rays" in check:
        frame_rays = {"head": check.get("head_rays"), "base": check.get("base_rays")}
    if not head_s:
        status, reason = "error", "no timing (the benchmark did not run to the end)"
    elif e.get("base_input_hash") and e.get("base_input_hash") != e.get("input_hash"):
        status, reason = "inputs-differ", "head and base timed different inputs"
    elif not check.get("ok", False):
        if frame_rays and check.get("rays_equal") is False:
            status, reason = "rays-changed", f"rays by kind {frame_rays['head']} ≠ the base's {frame_rays['base']}"
        else:
            status, reason = "wrong-output", _check_reason(check)
    elif not base_s:
        status, reason = "new", f"not gated: {e.get('base_reason', 'no base')}"
    else:
        v = stats.ab_verdict(head_s, base_s)
        verdict = v.as_dict()
        x_base = stats.spread(list(1.0 / stats.paired_ratios(head_s, base_s)))
        attempts = [a for a in e.get("attempts") or [] if a.get("head_s") and a.get("base_s")]
        votes = [stats.ab_verdict(a["head_s"], a["base_s"]).status for a in attempts] or [v.status]
        status = stats.majority(votes)
        verdict["attempts"] = votes
        confirm = f" — confirmed by {votes.count(status)} of {len(votes)} measurements" if len(votes) > 1 else ""
        load = e.get("load_average")
        load_note = f"; load average {load[0]:.1f} on {os.cpu_count()} cores" if load else ""
        reason = {"ok": "" if len(votes) == 1 else f"an alarm ({votes[0]}) not confirmed: {votes}{load_note}",
                  "regressed": f"slower than the base: time ×{v.ratio:.2f} (p = {v.p:.2g}){confirm}",
                  "improved": f"improved by ×{1 / v.ratio:.2f} (p = {v.p:.2g}){confirm}: move the ref to HEAD "
                              "(harness/bench/baseline.toml)"}[status]
    return Row(name=name, benchmark=str(e.get("benchmark", b.get("name"))),
               thread_config=str(e.get("thread_config", "")), threads=e.get("threads"),
               clock=str(e.get("clock", "")), kernel=str(e.get("kernel", "")), dtype=str(e.get("dtype", "")),
               objects=e.get("objects"), rays=rays, mrays=mrays, x_bound=x_bound, x_compute=x_compute,
               x_peer=x_peer, x_peer_spread=x_peer_spread, x_base=x_base, x_frame_peer=x_frame_peer,
               verdict=verdict, status=status,
               reason=reason, check=check, bound_note=note, frame_rays=frame_rays,
               input_hash=str(e.get("input_hash", "")), peer=str(e.get("peer") or "") if x_peer else "",
               frame_peer=str(e.get("frame_peer") or "") if x_frame_peer else "", x_embreex=x_embreex,
               embreex_note=str(e.get("embreex_reason", "")), build_s=_num(e.get("head_build_s")),
               packed_bytes=int(e["head_packed_bytes"]) if _num(e.get("head_packed_bytes")) else None)


def _check_reason(check: dict[str, Any]) -> str:
    if "psnr_db_vs_base" in check or "head_finite" in check:
        if not check.get("head_finite", True):
            return "the frame has non-finite pixels"
        return (f"the frame differs from the base's: {check.get('psnr_db_vs_base', float('nan')):.1f} dB < "
                f"{check.get('psnr_floor_db')} dB")
    head = check.get("head") or {}
    parts = [f"{k.replace('_', ' ')} {head[k]}" for k in ("hit_mismatch", "t_over_bound", "obj_mismatch",
                                                          "occlusion_mismatch") if head.get(k)]
    first = head.get("first_bad")
    where = f"; first at ray {first['ray']}: kernel {first['kernel']}, oracle {first['oracle']}" if first else ""
    return f"outputs disagree with the oracle on {head.get('checked', '?')} checked rays: {', '.join(parts)}{where}"


def rows(data: dict[str, Any]) -> list[Row]:
    """One :class:`Row` per benchmark and thread configuration in pytest-benchmark's JSON ``data``."""
    return [_row(b) for b in data.get("benchmarks", []) if isinstance(b, dict) and b.get("extra_info")]


def gate_failed(table: list[Row]) -> bool:
    return any(r.failed for r in table)


def missing_rows(table: list[Row], expected: list[str]) -> list[Row]:
    """Rows for benchmarks that should have run and did not (a crash inside pytest)."""
    have = {r.name for r in table}
    return [Row(name=n, benchmark=n.split("@")[0], thread_config=n.split("@")[1], threads=None, clock="",
                kernel="", dtype="", objects=None, rays=None, mrays=stats.spread([]), x_bound=None,
                x_compute=None, x_peer=None, x_peer_spread=None, x_base=None, x_frame_peer=None, verdict=None,
                status="missing",
                reason="did not run (see the pytest output)") for n in expected if n not in have]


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


def targets(table: list[Row], config: str) -> list[Target]:
    """The issues' performance targets on this run's figures (the bar is the figure, not a test)."""
    by_name = {r.name: r for r in table}
    out = []
    peers = peer_names()
    for template, bench, key, op, goal, unit in TARGETS:
        label = template.format(**peers)
        r = by_name.get(bench)
        raw = getattr(r, key) if r is not None else None
        value = raw.get("median") if isinstance(raw, dict) else raw
        note = "quick config (targets are defined on the full one)" if config == "quick" else ""
        if value is None or (isinstance(value, float) and math.isnan(value)):
            why = "not run" if r is None else f"no {key} (run with --peers for the peer figures)"
            out.append(Target(label, bench, None, f"{op} {goal:g}{unit}", None, why))
            continue
        met = value >= goal if op == ">=" else value <= goal
        out.append(Target(label, bench, float(value), f"{op} {goal:g}{unit}", met, note))
    return out


# ---------------------------------------------------------------------------------------------------------
# Output


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def summary(data: dict[str, Any], table: list[Row], base: dict[str, Any] | None) -> dict[str, Any]:
    """The ``rtbench`` block stored in bench.json beside pytest-benchmark's own keys."""
    block = dict(data.get("rtbench") or {})
    block.update(cpu=cpu_model(), cores=os.cpu_count(), base=base, rows=[asdict(r) for r in table],
                 failed=gate_failed(table), min_effect=stats.MIN_EFFECT, alpha=stats.ALPHA,
                 targets=[asdict(t) for t in targets(table, str(block.get("config", "quick")))])
    return block


def _f(value: Any, digits: int) -> str:
    if not isinstance(value, int | float) or isinstance(value, bool) or math.isnan(value):
        return "—"
    return f"{value:,.{digits}f}"


def _spread(s: dict[str, float] | None, digits: int) -> str:
    if not s or math.isnan(s.get("median", math.nan)):
        return "—"
    return f"{_f(s['median'], digits)} [{_f(s['q25'], digits)}–{_f(s['q75'], digits)}]"


COLOURS = {"ok": "green", "improved": "red", "regressed": "red", "wrong-output": "red", "rays-changed": "red",
           "inputs-differ": "red", "missing": "red", "error": "red", "new": "yellow"}


def print_tables(table: list[Row], block: dict[str, Any], console: Any = None) -> None:
    """The figures-and-gate table and the targets table, with rich."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = console or Console()
    base = block.get("base") or {}
    title = (f"Throughput, head against base {base.get('commit', '')[:12]} (tree {base.get('tree_id', '')}) on "
             f"{block.get('cpu')} ×{block.get('cores')} — {block.get('config')} configuration")
    t = Table(title=escape(title), show_lines=False)
    for col in ("benchmark", "threads", "Mrays/s [IQR] (info)", "× DRAM bound [IQR] (info)", "× compute (info)",
                f"× {peer_names()['kernel_peer']} [IQR] (info)", "× base [IQR] (GATED)", "p", "status"):
        t.add_column(col, justify="left" if col in ("benchmark", "status") else "right")
    for r in table:
        p = (r.verdict or {}).get("p")
        t.add_row(escape(r.benchmark), f"{r.thread_config} ({r.clock})", _spread(r.mrays, 1),
                  _spread(r.x_bound, 2) + (" ⚠" if r.bound_note.startswith("measurement") else ""),
                  _f(r.x_compute, 2), _spread(r.x_peer_spread, 2), _spread(r.x_base, 3),
                  _f(p, 4) if p is not None else "",
                  f"[{COLOURS.get(r.status, 'white')}]{r.status}[/]" + (f" {escape(r.reason)}" if r.reason else ""))
    console.print(t)
    mesh_rows = [r for r in table if r.kernel.startswith("mesh-")]
    if mesh_rows:
        peer = next((r.peer for r in mesh_rows if r.peer), "") or "peer"
        tm = Table(title=f"Meshes: the reference against {peer} (the kernel peer) and embreex (Embree 4, its "
                         "serial Python run), same rays, same rounds")
        for col in ("benchmark", "threads", "triangles", "Mrays/s [IQR]", f"× {peer} [IQR]", "× embreex [IQR]",
                    "build s (B/tri)", "oracle: edge rays / lost / worst ulp"):
            tm.add_column(col, justify="left" if col == "benchmark" else "right")
        for r in mesh_rows:
            head = r.check.get("head") or {}
            tm.add_row(escape(r.benchmark), f"{r.thread_config} ({r.clock})", _f(r.objects, 0), _spread(r.mrays, 1),
                       _spread(r.x_peer_spread, 2),
                       _spread(r.x_embreex, 2) if r.x_embreex else escape(r.embreex_note or "—"),
                       f"{r.build_s:.3f} ({r.packed_bytes / r.objects:.0f})" if r.build_s is not None
                       and r.packed_bytes and isinstance(r.objects, int) and r.objects else "—",
                       f"{head.get('edge_rays', '—')} / {head.get('edge_lost', '—')} / "
                       f"{_f(head.get('worst_ulp'), 1)}")
        console.print(tm)
    for r in table:
        if r.bound_note.startswith("measurement"):
            console.print(f"  ⚠ {escape(r.name)}: {escape(r.bound_note)}")
        if r.frame_rays:
            console.print(f"  {escape(r.name)}: rays by kind head {r.frame_rays['head']}, base {r.frame_rays['base']}")
    tt = Table(title="Targets (full configuration, all cores)")
    for col in ("figure", "value", "target", "met", "note"):
        tt.add_column(col)
    for tg in targets(table, str(block.get("config"))):
        met = "n/a" if tg.met is None else ("[green]met[/]" if tg.met else "[red]not met[/]")
        tt.add_row(escape(tg.figure), _f(tg.value, 3), tg.target, met, escape(tg.note))
    console.print(tt)
    n_fail = sum(r.failed for r in table)
    gated = sum(r.verdict is not None for r in table)
    if base:
        verdict = "[red]FAILED[/]" if n_fail else "[green]passed[/]"
        console.print(f"gate {verdict}: {n_fail} failing of {len(table)} ({gated} gated on × base; "
                      f"regression = time ratio ≥ {1 + stats.MIN_EFFECT:.2f} with signed-rank p ≤ "
                      f"{stats.ALPHA}, improvement likewise) against {escape(base.get('ref', ''))} = "
                      f"{base.get('commit', '')[:12]} «{escape(base.get('subject', ''))}» on "
                      f"{escape(str(block.get('cpu')))}")
