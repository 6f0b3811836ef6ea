"""The reference tracer's cold start: numba compile time on an empty cache, and the warm start of a render.

``rtbench bench --cold-start`` runs, each in a new process:

1. **cold**: a copy of this checkout's ``reference_tracer/`` (no ``__pycache__``) with ``NUMBA_CACHE_DIR``
   pointing at a new empty directory — what a new machine, a fresh CI clone or a new Dask worker meets —
   compiling the stages ``rtbench doctor --warm`` compiles, in its order (render float64, render float32, BVH
   builders, batch float64, batch float32), timed by ``python -m reference_tracer.compile_report``: wall and
   CPU seconds per stage, the compile time per numba function (self time), per compiler pass, in LLVM;
2. **first render**: the same empty-cache set-up, then one ``reference_tracer.render`` of a scene that needs a
   BVH (``whitted-1980``) — import, compile, pack and render, what a user's first render costs (on two or
   more cores the BVH builders compile in a helper process beside the render kernel: ``api._start_bvh_helper``);
3. **warm**: ``rtbench render scenes/hard-shadows.toml -r reference`` in this checkout, twice; the second run's
   wall time is the warm start (its kernels load from the on-disk cache).

The targets (issue 17): first render ≤ 15 s per precision, BVH builders included when the scene needs them;
every kernel of the default suite ≤ 45 s; the warm start no slower than ≈ 1.1 s (the figure before the work).
Wall times on a shared machine depend on its load: the report prints the load average and the CPU seconds.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def _canonical(name: str) -> Path:
    """The canonical scene file ``name`` (the checkout's scenes/, or the installed package data)."""
    from harness.locations import canonical_scene

    path = canonical_scene(name)
    if path is None:
        raise FileNotFoundError(f"the canonical scene {name!r} is not installed (harness.locations)")
    return path
#: Issue 17's targets, in seconds.
FIRST_RENDER_TARGET_S = 15.0
ALL_KERNELS_TARGET_S = 45.0
#: The warm start measured before the work (issue 17: "≈ 1.1 s today"); ×1.25 of it is still "unchanged" on a
#: shared machine whose run-to-run spread of a one-second process is about that.
WARM_BEFORE_S = 1.1
WARM_TOLERANCE = 1.25
FIRST_RENDER_SCENE = "whitted-1980"
WARM_SCENE = "hard-shadows"
COLD_STAGES = ("render:float64", "render:float32", "bvh", "batch:float64", "batch:float32")


class ColdStartError(RuntimeError):
    """A measurement process failed (its stderr tail is in the message)."""


@dataclass
class ColdStart:
    """What ``rtbench bench --cold-start`` measured (module docstring)."""

    stages: list[dict[str, Any]] = field(default_factory=list)
    functions: list[dict[str, Any]] = field(default_factory=list)
    passes: dict[str, float] = field(default_factory=dict)
    llvm_s: float = 0.0
    cold_process_s: float = 0.0
    first_render: dict[str, Any] = field(default_factory=dict)
    warm_render_s: list[float] = field(default_factory=list)
    load_average: list[float] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"stages": self.stages, "functions": self.functions, "passes": self.passes, "llvm_s": self.llvm_s,
                "cold_process_s": self.cold_process_s, "first_render": self.first_render,
                "warm_render_s": self.warm_render_s, "load_average": self.load_average, "targets": targets(self)}


def _fresh_tree(tmp: Path) -> tuple[Path, dict[str, str]]:
    """A copy of this checkout's reference_tracer sources and an environment with an empty numba cache."""
    tree = tmp / "tree"
    shutil.copytree(ROOT / "reference_tracer", tree / "reference_tracer",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(tmp / "numba-cache")}
    return tree, env


def _run(cmd: list[str], env: dict[str, str], cwd: Path, timeout_s: float) -> tuple[str, float]:
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise ColdStartError(f"{' '.join(cmd[:4])}…: no result after {timeout_s:.0f} s") from None
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = "\n".join(proc.stderr.strip().splitlines()[-15:])
        raise ColdStartError(f"{' '.join(cmd[:4])}… exited {proc.returncode}:\n{tail}")
    return proc.stdout, wall


_FIRST_RENDER = """
import json, sys, time
t0 = time.perf_counter()
import reference_tracer
from harness_free_scene import scene
t1 = time.perf_counter()
out = reference_tracer.render(scene)
print(json.dumps({"import_s": t1 - t0, "total_s": time.perf_counter() - t0, **out.timing, "bvh": out.info["bvh"]}))
"""


def measure(timeout_s: float = 1800.0) -> ColdStart:
    """Run the three measurements (module docstring); raises :class:`ColdStartError` when one fails."""
    from harness.scene import load_scene

    result = ColdStart(load_average=list(os.getloadavg()) if hasattr(os, "getloadavg") else [])
    with tempfile.TemporaryDirectory(prefix="rtbench-cold-") as tmp_name:
        tmp = Path(tmp_name)
        tree, env = _fresh_tree(tmp / "cold")
        out, wall = _run([sys.executable, "-m", "reference_tracer.compile_report", *COLD_STAGES], env, tree,
                         timeout_s)
        report = json.loads(out)
        result.stages = report["stages"]
        result.functions = report["functions"]
        result.passes = report["passes"]
        result.llvm_s = report["llvm_s"]
        result.cold_process_s = wall

        tree, env = _fresh_tree(tmp / "first")
        scene = load_scene(_canonical(FIRST_RENDER_SCENE)).to_dict()
        (tree / "harness_free_scene.py").write_text(f"scene = {scene!r}\n")
        out, wall = _run([sys.executable, "-c", _FIRST_RENDER], env, tree, timeout_s)
        result.first_render = {"scene": FIRST_RENDER_SCENE, "process_s": wall, **json.loads(out)}

    # the scene by absolute path: the render runs with cwd = ROOT, which is site-packages in a wheel
    cmd = [sys.executable, "-m", "harness.cli", "render", str(_canonical(WARM_SCENE)), "-r", "reference",
           "--output", "OUT"]
    with tempfile.TemporaryDirectory(prefix="rtbench-warm-") as out_dir:
        cmd[-1] = str(Path(out_dir) / "render.exr")
        for _ in range(3):  # the first run may compile (a changed tree); the later ones are the warm start
            _out, wall = _run(cmd, dict(os.environ), ROOT, timeout_s)
            result.warm_render_s.append(wall)
    return result


def targets(r: ColdStart) -> list[dict[str, Any]]:
    """The issue's targets against what was measured: ``[{figure, value_s, target_s, met}]``."""
    by = {s["stage"]: s for s in r.stages}
    rows = []
    first = r.first_render.get("process_s")
    if first is not None:
        rows.append({"figure": f"first render, empty cache ({FIRST_RENDER_SCENE}: float64 + BVH builders)",
                     "value_s": first, "target_s": FIRST_RENDER_TARGET_S, "met": first <= FIRST_RENDER_TARGET_S})
    for precision in ("float64", "float32"):
        s = by.get(f"render:{precision}")
        if s is not None:
            rows.append({"figure": f"render kernel {precision}, empty cache", "value_s": s["wall_s"],
                         "target_s": FIRST_RENDER_TARGET_S, "met": s["wall_s"] <= FIRST_RENDER_TARGET_S})
    if r.stages:
        total = sum(s["wall_s"] for s in r.stages)
        rows.append({"figure": "every kernel of the default suite (rtbench doctor --warm)", "value_s": total,
                     "target_s": ALL_KERNELS_TARGET_S, "met": total <= ALL_KERNELS_TARGET_S})
    if len(r.warm_render_s) > 1:
        warm = min(r.warm_render_s[1:])
        rows.append({"figure": f"warm start: rtbench render {WARM_SCENE} -r reference", "value_s": warm,
                     "target_s": WARM_BEFORE_S * WARM_TOLERANCE, "met": warm <= WARM_BEFORE_S * WARM_TOLERANCE})
    return rows


def print_report(r: ColdStart, console: Any, top: int = 12) -> None:
    """The stage table, the slowest functions and passes, and the targets."""
    from rich.table import Table

    t = Table(title="Reference kernels on an empty numba cache (one process, stages in order)")
    for col in ("stage", "wall s", "CPU s"):
        t.add_column(col, justify="right" if col != "stage" else "left")
    for s in r.stages:
        t.add_row(s["stage"], f"{s['wall_s']:.1f}", f"{s['cpu_s']:.1f}")
    t.add_row("all", f"{sum(s['wall_s'] for s in r.stages):.1f}", f"{sum(s['cpu_s'] for s in r.stages):.1f}")
    console.print(t)
    f = Table(title=f"Compile time by numba function (self time; the top {top})")
    for col in ("function", "module", "compiles", "self s"):
        f.add_column(col, justify="right" if col in ("compiles", "self s") else "left")
    for row in r.functions[:top]:
        f.add_row(row["name"], row["module"], str(row["compiles"]), f"{row['self_s']:.1f}")
    console.print(f)
    passes = ", ".join(f"{k} {v:.1f}" for k, v in list(r.passes.items())[:8])
    console.print(f"compiler passes (s, nested compiles counted in each caller too): {passes}; "
                  f"holding the LLVM lock: {r.llvm_s:.1f} s", highlight=False, soft_wrap=True)
    fr = r.first_render
    if fr:
        console.print(f"first render ({fr['scene']}, empty cache): process {fr['process_s']:.1f} s = import "
                      f"{fr['import_s']:.1f} + compile {fr['compile_s']:.1f} + pack {fr['pack_s']:.2f} + render "
                      f"{fr['render_s']:.2f} (+ interpreter start)", highlight=False, soft_wrap=True)
    if r.warm_render_s:
        console.print("rtbench render (warm) runs: " + ", ".join(f"{w:.2f} s" for w in r.warm_render_s),
                      highlight=False)
    g = Table(title="Targets (issue 17)")
    for col in ("figure", "value s", "target s", "met"):
        g.add_column(col, justify="left" if col == "figure" else "right")
    for row in targets(r):
        g.add_row(row["figure"], f"{row['value_s']:.1f}", f"≤ {row['target_s']:.1f}", "yes" if row["met"] else "NO")
    console.print(g)
    if r.load_average:
        console.print(f"load average at the start: {', '.join(f'{x:.1f}' for x in r.load_average)} on "
                      f"{os.cpu_count()} cores (wall times grow with it; the CPU column much less)",
                      highlight=False)
