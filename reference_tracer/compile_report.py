"""Where the JIT compile time of the reference kernels goes: ``python -m reference_tracer.compile_report``.

Run it in a process whose numba cache is empty (``NUMBA_CACHE_DIR`` pointing at a new directory, or a fresh
copy of the package) to measure a cold start; ``rtbench bench --cold-start`` does exactly that. It compiles
the requested stages one after another and prints one JSON object:

    stages      [{stage, wall_s, cpu_s}]: "render:<precision>", "bvh", "batch:<precision>"
    functions   [{name, module, compiles, self_s}]: numba's ``numba:compile`` events per dispatcher, each
                compile's time *minus* the compiles nested in it (a caller's type inference compiles its
                callees), so the column sums to the compile time
    passes      {pass: seconds} summed over every compiled overload (numba's ``pipeline_times`` metadata;
                nested compiles are counted in their own overload and in the caller's pass that triggered
                them, so this column does not sum to the total)
    llvm_s      time spent holding numba's LLVM lock (LLVM optimisation and machine-code emission)

Stages: ``render:<p>`` renders the 2×2 warm-up scene (every code path, no BVH); ``bvh`` packs it with a BVH;
``batch:<p>`` runs :func:`~reference_tracer.batch.warm_up`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from typing import Any

STAGES = ("render:float64", "render:float32", "bvh", "batch:float64", "batch:float32")


def _run_stage(stage: str) -> None:
    from reference_tracer import api

    kind, _, precision = stage.partition(":")
    if kind == "render":
        api.compile_kernels(precision)
    elif kind == "bvh":
        api.compile_kernels("float64", bvh=True)
    elif kind == "batch":
        api.compile_kernels(precision, batch=True)
    else:
        raise ValueError(f"unknown stage {stage!r}; stages are {STAGES}")


def profile(stages: list[str]) -> dict[str, Any]:
    """Compile ``stages`` in this process and return the report (module docstring)."""
    from reference_tracer.numba_start import import_numba

    import_numba()
    from numba.core import event

    import reference_tracer  # noqa: F401  (the package import checks the cache stamps)

    out: dict[str, Any] = {"stages": []}
    with event.install_recorder("numba:compile") as compiles, event.install_recorder("numba:llvm_lock") as llvm:
        for stage in stages:
            t1, c1 = time.perf_counter(), time.process_time()
            _run_stage(stage)
            out["stages"].append({"stage": stage, "wall_s": time.perf_counter() - t1,
                                  "cpu_s": time.process_time() - c1})
    self_s: Counter[tuple[str, str]] = Counter()
    count: Counter[tuple[str, str]] = Counter()
    passes: Counter[str] = Counter()
    stack: list[list[Any]] = []
    dispatchers: dict[int, Any] = {}
    for ts, ev in compiles.buffer:
        if ev.is_start:
            stack.append([ev.data["dispatcher"], ts, 0.0])
            continue
        disp, start, nested = stack.pop()
        dur = ts - start
        key = (disp.py_func.__qualname__, disp.py_func.__module__)
        self_s[key] += dur - nested
        count[key] += 1
        if stack:
            stack[-1][2] += dur
        dispatchers[id(disp)] = disp
    for disp in dispatchers.values():
        for cres in disp.overloads.values():
            for timings in (cres.metadata or {}).get("pipeline_times", {}).values():
                for name, t in timings.items():
                    passes[name.split("_", 1)[-1]] += t.run
    held = 0.0
    start_lock = 0.0
    for ts, ev in llvm.buffer:
        if ev.is_start:
            start_lock = ts
        else:
            held += ts - start_lock
    out["functions"] = [{"name": n, "module": m, "compiles": count[(n, m)], "self_s": s}
                        for (n, m), s in self_s.most_common()]
    out["passes"] = dict(passes.most_common())
    out["llvm_s"] = held
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reference_tracer.compile_report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("stages", nargs="*", default=list(STAGES), help=f"stages to compile (default: {STAGES})")
    args = parser.parse_args(argv)
    bad = [s for s in args.stages if s not in STAGES]
    if bad:
        parser.error(f"unknown stage(s) {bad}; stages are {STAGES}")
    json.dump(profile(args.stages), sys.stdout)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
