"""The Mitsuba render worker: ``python -m harness.adapters.mitsuba_worker JOB_DIR`` (one process per render job).

Mitsuba runs in a child process because a broken LLVM aborts the whole process (``LLVM ERROR: Cannot select``)
and because the child's lifetime gives a whole-process wall time comparable to POV-Ray's. The parent
(:mod:`harness.adapters.mitsuba_common`) sets ``DRJIT_LIBLLVM_PATH`` and writes into ``JOB_DIR``:

* ``job.json``: ``{"variant", "mode": "lecture"|"physical", "threads", "renders": [{"seed", "spp"}, ...]}``
* ``scene.xml`` and the ``polygons_<material>.ply`` files it references.

The worker writes ``render_<k>.exr`` (linear float32, the film as rendered) per render and ``result.json``:
``{"version", "variant", "startup_s", "import_s", "load_s", "renders": [{"call_s", "compile_s",
"render_s", "kernels", "cache_hits"}]}``.

Timing: ``startup_s`` = import + set_variant + plugin registration + scene load. For each render,
``call_s`` is the wall time of ``mi.render`` up to the image in host memory; ``compile_s`` is the JIT
compile time drjit reports in its kernel history (code generation + LLVM backend; near zero when drjit's
on-disk kernel cache hits), and ``render_s = call_s - compile_s`` (it includes the Python tracing of the
integrator, which every call repeats). The scalar variant compiles nothing (``compile_s = 0``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path


def main(argv: list[str]) -> int:
    t0 = time.perf_counter()
    job_dir = Path(argv[0])
    job = json.loads((job_dir / "job.json").read_text())

    import drjit as dr
    import mitsuba as mi

    mi.set_variant(job["variant"])
    t_import = time.perf_counter()
    jit = dr.is_jit_v(mi.Float)
    if job.get("threads"):
        dr.set_thread_count(int(job["threads"]))
    if job["mode"] == "lecture":
        from harness.adapters import mitsuba_whitted

        mitsuba_whitted.register()
    scene = mi.load_file(str(job_dir / "scene.xml"))
    t_loaded = time.perf_counter()

    import numpy as np

    from harness.images import write_exr

    results = []
    for k, spec in enumerate(job["renders"]):
        if jit:
            dr.set_flag(dr.JitFlag.KernelHistory, True)
            dr.kernel_history()  # clear
        t = time.perf_counter()
        img = mi.render(scene, seed=int(spec.get("seed", 0)), spp=int(spec.get("spp", 0)))
        arr = np.array(img, dtype=np.float32)
        call = time.perf_counter() - t
        compile_s, kernels, hits = 0.0, 0, 0
        if jit:
            for entry in dr.kernel_history():
                if entry.get("type") == dr.KernelType.JIT or "codegen_time" in entry:
                    kernels += 1
                    compile_s += (entry.get("codegen_time", 0.0) + entry.get("backend_time", 0.0)) / 1000.0
                    hits += bool(entry.get("cache_hit", False) or entry.get("cache_disk", False))
            dr.set_flag(dr.JitFlag.KernelHistory, False)
        compile_s = min(compile_s, call)
        write_exr(job_dir / f"render_{k}.exr", arr[..., :3])
        results.append({"call_s": call, "compile_s": compile_s, "render_s": call - compile_s,
                        "kernels": kernels, "cache_hits": hits})
    out = {"version": mi.__version__, "variant": mi.variant(), "import_s": t_import - t0,
           "load_s": t_loaded - t_import, "startup_s": t_loaded - t0, "renders": results}
    (job_dir / "result.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: python -m harness.adapters.mitsuba_worker JOB_DIR", file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1:]))
