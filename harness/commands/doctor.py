"""rtbench doctor — list the engines found, their versions and variants, and what is missing.

Checks every engine of the registry (:func:`harness.engines.names`, third-party ones included) by its adapter's
``probe()`` — version, binary path, variant — plus what the engine's spec hook ``doctor`` adds (the reference:
its numba version; Mitsuba: the LLVM library Dr.Jit loads and why that variant was chosen), and chromium (used
by the browser test of the HTML report). Each missing piece is printed with the command that installs it (the
spec's ``install`` unless the probe or the hook names a better one). Exit status 0 when everything is found, 1
otherwise. ``--json`` prints the same as one JSON object; ``--refresh`` runs the engines' ``refresh`` hooks
first (Mitsuba: its variant probe again instead of its cache).

``--warm`` then compiles every reference kernel the default suite uses (the render kernel in float64 and
float32, the BVH builders, the batch kernels of the stability suite and the benchmarks), so that a CI image or
a Dask worker pays numba's compile time at set-up, not in its first render; it prints each stage and its time
(a stage already in numba's on-disk cache takes well under a second).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from typing import Any

CHROMIUM_CANDIDATES = ("chromium", "chromium-browser", "google-chrome")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument("--refresh", action="store_true",
                        help="re-run the engines' cached probes (e.g. the Mitsuba variant) instead of their caches")
    parser.add_argument("--warm", action="store_true",
                        help="also compile every reference kernel the default suite uses into numba's on-disk "
                             "cache (set-up time for a CI image or a Dask worker)")
    parser.add_argument("--warm-jobs", type=int, default=1, metavar="N",
                        help="with --warm: compile in N processes at once, one precision per process (numba "
                             "compiles on one core; 2 processes on 2 cores take about half the wall time)")
    parser.add_argument("--executor", default="local", metavar="dask://HOST:PORT",
                        help="also check, on every worker of that Dask cluster, that each command engine's "
                             "program is there (the project file's engines)")


def _item(name: str, found: bool, version: str = "", detail: str = "", install: str = "",
          **extra: Any) -> dict[str, Any]:
    return {"name": name, "found": found, "version": version, "detail": detail, "install": install, **extra}


def _engine(name: str) -> dict[str, Any]:
    """One engine's line: its probe (version, binary path, variant), what its spec's ``doctor`` hook adds, and
    its install command (the spec's unless the probe or the hook names a better one)."""
    from harness import engines

    install_hint = engines.spec(name).install
    try:
        adapter = engines.get_adapter(name)
    except ImportError as exc:
        return _item(name, False, detail=f"adapter not available ({exc})", install=install_hint)
    try:
        info = adapter.probe()
    except Exception as exc:  # a broken probe is a finding, not a crash
        return _item(name, False, detail=f"probe failed: {type(exc).__name__}: {exc}", install=install_hint)
    d = dict(info.details or {})
    detail_parts = [f"path {d['path']}"] if d.get("path") else []
    if info.variant:
        detail_parts.append(f"variant {info.variant}")
    notes_of = engines.hook(name, "doctor")
    notes: dict[str, Any] = notes_of(info) if notes_of is not None else {}
    detail_parts += list(notes.get("detail") or [])
    if not info.available:
        detail_parts.insert(0, info.reason)
    install = "" if info.available and not info.install_command else (info.install_command or install_hint)
    return _item(name, info.available, info.version, "; ".join(p for p in detail_parts if p),
                 notes.get("install") or install, engine=info.to_dict())


def _chromium() -> dict[str, Any]:
    for name in CHROMIUM_CANDIDATES:
        path = shutil.which(name)
        if path:
            try:
                out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
                version = out.stdout.strip() or out.stderr.strip()
            except (OSError, subprocess.TimeoutExpired) as exc:
                version = f"(version unknown: {exc})"
            return _item("chromium", True, version, f"path {path} (browser test of the report)")
    return _item("chromium", False, detail="not found on PATH (needed by the browser test of the report)",
                 install="apt-get install chromium")


def collect(refresh: bool = False) -> list[dict[str, Any]]:
    """Every check, in display order: each engine of the registry (its ``refresh`` hooks first, each once,
    with ``refresh``), then chromium."""
    from harness import engines

    if refresh:
        for fn in dict.fromkeys(f for f in (engines.hook(n, "refresh") for n in engines.names()) if f):
            fn()
    return [*(_engine(name) for name in engines.names()), _chromium()]


#: What ``--warm`` compiles, in order: (label, precision, compile_kernels keyword arguments). The BVH builders
#: (float64 whatever the precision; the batch kernels need them) come first: with ``--warm-jobs`` the float64
#: lane has them in numba's on-disk cache (~6 s) long before the float32 lane reaches its batch stage (after
#: its ~35 s render kernel), which then loads them instead of compiling them a second time.
WARM_STAGES: tuple[tuple[str, str, dict[str, bool]], ...] = (
    ("BVH builders", "float64", {"bvh": True}),
    ("render kernel", "float64", {"bvh": False}),
    ("render kernel", "float32", {"bvh": False}),
    ("batch kernels", "float64", {"batch": True}),
    ("batch kernels", "float32", {"batch": True}),
)


def warm(say: Any = print, jobs: int = 1, stderr: bool = False) -> list[dict[str, Any]]:
    """Compile (or load) the kernels of :data:`WARM_STAGES`; returns ``[{stage, precision, seconds}]``.

    ``jobs > 1`` compiles the stages of each precision in their own process (spawned: a fresh interpreter, no
    forked numba state), at most ``jobs`` at a time. numba compiles on one thread, so on a 2-core machine two
    lanes (float64: render, BVH builders, batch; float32: render, batch) take about the time of the longer
    lane instead of the sum. The processes write numba's on-disk cache, which later processes load.
    """
    say("warming the reference kernels (numba's on-disk cache)"
        + (f", {jobs} processes" if jobs > 1 else ""))
    lanes: dict[str, list[int]] = {}
    for i, (_, precision, _) in enumerate(WARM_STAGES):
        lanes.setdefault(precision, []).append(i)
    if jobs <= 1 or len(lanes) == 1:
        return [_warm_stage(i, say) for i in range(len(WARM_STAGES))]
    import concurrent.futures
    import multiprocessing

    done: list[dict[str, Any]] = []
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=min(jobs, len(lanes)), mp_context=ctx) as pool:
        for rows in pool.map(_warm_lane, lanes.values(), [stderr] * len(lanes)):
            done.extend(rows)
    return sorted(done, key=lambda r: r["index"])


def _warm_lane(indices: list[int], stderr: bool) -> list[dict[str, Any]]:
    """One process's share of :func:`warm`: its stages in order, lines printed as they finish."""
    stream = sys.stderr if stderr else sys.stdout
    return [_warm_stage(i, lambda m: print(m, file=stream, flush=True)) for i in indices]


def _warm_stage(index: int, say: Any) -> dict[str, Any]:
    import time

    from harness import engines

    label, precision, kwargs = WARM_STAGES[index]
    reference = engines.get_adapter(engines.lecture_truth())
    t0 = time.perf_counter()
    reference.warm_up(precision, notify=lambda m: say(f"  {m}"), **kwargs)
    seconds = time.perf_counter() - t0
    say(f"  {label:<14} {precision}: {seconds:6.1f} s")
    return {"stage": label, "precision": precision, "seconds": seconds, "index": index}


def probe_project_engines() -> dict[str, dict[str, Any]]:
    """Each command engine's probe in this process (run on Dask workers by ``--executor``)."""
    from harness import engines

    out = {}
    for name in engines.project_engines():
        item = _engine(name)
        out[name] = {"found": item["found"], "version": item["version"], "detail": item["detail"]}
    return out


def on_workers(spec: str) -> list[dict[str, Any]]:
    """One doctor item per (Dask worker, command engine): the program found there or not."""
    from harness.executors_dask import make_dask_executor

    ex = make_dask_executor(spec)  # registers the command engines on every worker
    try:
        found = ex.client.run(probe_project_engines)
    finally:
        ex.shutdown(wait=False)
    return [_item(f"{name} @ {worker}", r["found"], r["version"], r["detail"],
                  "" if r["found"] else "install the program at the same path on that worker")
            for worker, per in sorted(found.items()) for name, r in per.items()]


def run(args: argparse.Namespace) -> int:
    if getattr(args, "warm_jobs", 1) < 1:
        print(f"rtbench doctor: --warm-jobs: expected a whole number >= 1, got {args.warm_jobs}", file=sys.stderr)
        return 2
    from harness import engines

    items = collect(refresh=getattr(args, "refresh", False))
    executor = getattr(args, "executor", "local")
    if executor != "local":
        from harness.executors import ExecutorSpecError

        try:
            items += on_workers(executor)
        except ExecutorSpecError as exc:
            print(f"rtbench doctor: --executor: {exc}", file=sys.stderr)
            return 2
    ok = all(i["found"] for i in items)
    warmed: list[dict[str, Any]] = []
    truth = next((i for i in items if i["name"] == engines.lecture_truth()), None)
    if getattr(args, "warm", False) and truth is not None and truth["found"]:
        as_json = getattr(args, "json", False)
        warmed = warm(say=(lambda m: print(m, file=sys.stderr)) if as_json else print,
                      jobs=getattr(args, "warm_jobs", 1), stderr=as_json)
    if getattr(args, "json", False):
        print(json.dumps({"ok": ok, "items": items, **({"warmed": warmed} if warmed else {})}, indent=1,
                         default=str))
        return 0 if ok else 1
    for i in items:
        mark = "ok     " if i["found"] else "MISSING"
        line = f"{mark} {i['name']:<17} {i['version']}".rstrip()
        print(line)
        if i["detail"]:
            print(f"        {i['detail']}")
        if i["install"]:
            print(f"        install: {i['install']}")
    missing = [i["name"] for i in items if not i["found"]]
    print("everything found" if ok else f"missing: {', '.join(missing)}")
    return 0 if ok else 1
