"""rtbench doctor — list the engines found, their versions, the Mitsuba variant chosen, and what is missing.

Checks: the reference tracer (numba version), POV-Ray (path and ``povray --version``), Mitsuba 3 (version, the
variant chosen by a child-process probe and why, the LLVM library Dr.Jit loads), and chromium (used by the
browser test of the HTML report). Each missing piece is printed with the command that installs it.
Exit status 0 when everything is found, 1 otherwise. ``--json`` prints the same as one JSON object;
``--refresh`` re-runs the Mitsuba variant probe instead of using its cache.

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
    parser.add_argument("--refresh", action="store_true", help="re-probe the Mitsuba variant (ignore its cache)")
    parser.add_argument("--warm", action="store_true",
                        help="also compile every reference kernel the default suite uses into numba's on-disk "
                             "cache (set-up time for a CI image or a Dask worker)")
    parser.add_argument("--executor", default="local", metavar="dask://HOST:PORT",
                        help="also check, on every worker of that Dask cluster, that each command engine's "
                             "program is there (the project file's engines)")


def _item(name: str, found: bool, version: str = "", detail: str = "", install: str = "",
          **extra: Any) -> dict[str, Any]:
    return {"name": name, "found": found, "version": version, "detail": detail, "install": install, **extra}


def _engine(name: str, install_hint: str) -> dict[str, Any]:
    from harness.engines import get_adapter

    try:
        adapter = get_adapter(name)
    except ImportError as exc:
        return _item(name, False, detail=f"adapter not available ({exc})", install=install_hint)
    try:
        info = adapter.probe()
    except Exception as exc:  # a broken probe is a finding, not a crash
        return _item(name, False, detail=f"probe failed: {type(exc).__name__}: {exc}", install=install_hint)
    detail_parts = []
    d = dict(info.details or {})
    for key in ("path", "binary", "numba"):
        if d.get(key):
            detail_parts.append(f"{key} {d[key]}")
    if info.variant:
        detail_parts.append(f"variant {info.variant}")
    if d.get("llvm_path"):
        detail_parts.append(f"LLVM {d['llvm_path']}")
    if d.get("variant_reason"):
        detail_parts.append(f"why: {d['variant_reason']}")
    if not info.available:
        detail_parts.insert(0, info.reason)
    return _item(name, info.available, info.version, "; ".join(p for p in detail_parts if p),
                 "" if info.available and not info.install_command else (info.install_command or install_hint),
                 engine=info.to_dict())


def _reference() -> dict[str, Any]:
    item = _engine("reference", "pip install -e .")
    try:
        import numba

        numba_version = numba.__version__
    except ImportError:
        return _item("reference", False, detail="numba is not installed", install="pip install numba")
    if "numba" not in item["detail"]:
        item["detail"] = (item["detail"] + "; " if item["detail"] else "") + f"numba {numba_version}"
    if not item["found"]:
        try:  # the tracer itself is there; only its harness adapter is not (yet)
            import reference_tracer  # noqa: F401

            item.update(found=True, install="", detail=f"reference_tracer package found, numba {numba_version} "
                        f"(harness adapter: {item['detail']})")
        except ImportError:
            pass
    return item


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
    """Every check, in display order."""
    if refresh:
        from harness.engines.mitsuba.variant import choose_variant

        choose_variant(refresh=True)
    items = [_reference(), _engine("povray", "apt-get install povray"),
             _engine("mitsuba", "pip install mitsuba drjit"), _engine("mitsuba-physical", "pip install mitsuba drjit")]
    m = items[2]
    if m["found"] and m.get("engine", {}).get("variant") == "scalar_rgb":
        m["install"] = "apt-get install libllvm19  (llvm_ad_rgb is ~10× faster than scalar_rgb)"
    from harness import engines

    for name in engines.project_engines():  # command engines of the project file: the program is there
        items.append(_engine(name, engines.spec(name).install))
    items.append(_chromium())
    return items


#: What ``--warm`` compiles, in order: (label, precision, compile_kernels keyword arguments).
WARM_STAGES: tuple[tuple[str, str, dict[str, bool]], ...] = (
    ("render kernel", "float64", {"bvh": False}),
    ("render kernel", "float32", {"bvh": False}),
    ("BVH builders", "float64", {"bvh": True}),
    ("batch kernels", "float64", {"batch": True}),
    ("batch kernels", "float32", {"batch": True}),
)


def warm(say: Any = print) -> list[dict[str, Any]]:
    """Compile (or load) the kernels of :data:`WARM_STAGES`; returns ``[{stage, precision, seconds}]``."""
    import time

    from harness import engines

    reference = engines.get_adapter(engines.lecture_truth())
    say("warming the reference kernels (numba's on-disk cache)")
    done = []
    for label, precision, kwargs in WARM_STAGES:
        t0 = time.perf_counter()
        reference.warm_up(precision, notify=lambda m: say(f"  {m}"), **kwargs)
        seconds = time.perf_counter() - t0
        say(f"  {label:<14} {precision}: {seconds:6.1f} s")
        done.append({"stage": label, "precision": precision, "seconds": seconds})
    return done


def probe_project_engines() -> dict[str, dict[str, Any]]:
    """Each command engine's probe in this process (run on Dask workers by ``--executor``)."""
    from harness import engines

    out = {}
    for name in engines.project_engines():
        item = _engine(name, engines.spec(name).install)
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
    if getattr(args, "warm", False) and items[0]["found"]:
        warmed = warm(say=(lambda m: print(m, file=sys.stderr)) if getattr(args, "json", False) else print)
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
