"""The Mitsuba render worker process: a persistent server (``--serve``) or a one-shot job (``JOB_DIR``).

Mitsuba runs in a child process because a broken LLVM aborts the whole process (``LLVM ERROR: Cannot select``)
and because the child gives a whole-process start-up cost comparable to POV-Ray's. Importing Mitsuba,
``set_variant`` and registering the lecture plugins cost seconds, so the parent
(:mod:`harness.engines.mitsuba.runner`) keeps **one persistent worker** per process and variant and sends it
many render requests.

Persistent protocol (``python -m harness.engines.mitsuba.worker --serve VARIANT``; ``DRJIT_LIBLLVM_PATH`` set
by the parent). JSON lines: requests on stdin, replies on the *original* stdout (fd 1 is then pointed at
stderr so that anything Mitsuba or Dr.Jit prints cannot corrupt the protocol):

* on start: ``{"event": "ready", "version", "variant", "import_s", "pid"}`` (import + set_variant +
  plugin registration, measured inside the process; the parent measures the whole start-up, interpreter
  included, as ``startup_s``);
* request ``{"id", "op": "render", "dir", "mode": "lecture"|"physical", "threads", "renders": [{"seed",
  "spp"}, ...]}``: ``DIR`` holds ``scene.xml`` (+ PLY files). Replies: ``{"id", "event": "loaded",
  "load_s"}``, then per render ``{"id", "event": "image", "index", "path", "call_s", "compile_s",
  "render_s", "kernels", "cache_hits", "aovs"}`` (the film's RGB, float32, saved as ``DIR/render_<k>.npy``;
  ``aovs`` = each AOV channel summed over the film, e.g. the lecture integrator's ray counts), then
  ``{"id", "event": "done"}``; an exception (e.g. an unknown plugin in the XML) is ``{"id", "event":
  "error", "error", "traceback"}`` and the worker stays up;
* ``{"op": "ping"}`` → ``{"event": "pong"}``; test hooks ``{"op": "sleep", "seconds"}`` (a render that hangs)
  and ``{"op": "abort"}`` (a crash like an LLVM abort);
* EOF on stdin, or the parent process dying (checked every second), ends the worker.

One-shot (``python -m harness.engines.mitsuba.worker JOB_DIR``, for debugging a generated scene by hand):
reads ``JOB_DIR/job.json`` (``{"variant", "mode", "threads", "renders"}``), writes ``render_<k>.npy`` and
``result.json`` (``{"version", "variant", "import_s", "load_s", "renders": [...]}``).

Per-render timing: ``call_s`` is the wall time of ``mi.render`` up to the image in host memory; ``compile_s``
is the JIT compile time drjit reports in its kernel history (code generation + LLVM backend; near zero when a
kernel of the same structure was compiled earlier in this process or drjit's on-disk kernel cache hits), and
``render_s = call_s - compile_s`` (it includes the Python tracing of the integrator, which every call
repeats). The scalar variant compiles nothing (``compile_s = 0``).
"""

from __future__ import annotations

import gc
import json
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any


class Engine:
    """Mitsuba imported and its variant set once; renders scenes on request."""

    def __init__(self, variant: str):
        t0 = time.perf_counter()
        import drjit as dr
        import mitsuba as mi

        mi.set_variant(variant)
        from harness.engines.mitsuba import whitted as mitsuba_whitted

        mitsuba_whitted.register()  # cheap; physical scenes simply do not use the plugins
        self.dr, self.mi = dr, mi
        self.jit = dr.is_jit_v(mi.Float)
        self.default_threads = dr.thread_count() if hasattr(dr, "thread_count") else 0
        self.import_s = time.perf_counter() - t0

    def hello(self) -> dict[str, Any]:
        return {"version": self.mi.__version__, "variant": self.mi.variant(), "import_s": self.import_s,
                "pid": os.getpid()}

    def render(self, job_dir: Path, threads: int, renders: list[dict[str, Any]],
               emit: Callable[[dict[str, Any]], None]) -> None:
        import numpy as np

        dr, mi = self.dr, self.mi
        want = int(threads) if threads else self.default_threads
        if want and hasattr(dr, "set_thread_count"):
            dr.set_thread_count(want)
        t = time.perf_counter()
        scene = mi.load_file(str(job_dir / "scene.xml"))
        emit({"event": "loaded", "load_s": time.perf_counter() - t})
        for k, spec in enumerate(renders):
            if self.jit:
                dr.set_flag(dr.JitFlag.KernelHistory, True)
                dr.kernel_history()  # clear
            t = time.perf_counter()
            img = mi.render(scene, seed=int(spec.get("seed", 0)), spp=int(spec.get("spp", 0)))
            arr = np.array(img, dtype=np.float32)
            call = time.perf_counter() - t
            compile_s, kernels, hits = 0.0, 0, 0
            if self.jit:
                for entry in dr.kernel_history():
                    if entry.get("type") == dr.KernelType.JIT or "codegen_time" in entry:
                        kernels += 1
                        compile_s += (entry.get("codegen_time", 0.0) + entry.get("backend_time", 0.0)) / 1000.0
                        hits += bool(entry.get("cache_hit", False) or entry.get("cache_disk", False))
                dr.set_flag(dr.JitFlag.KernelHistory, False)
            compile_s = min(compile_s, call)
            path = job_dir / f"render_{k}.npy"
            np.save(path, np.ascontiguousarray(arr[..., :3]))
            # AOV channels after RGB (the lecture integrator's ray counts per film pixel): summed exactly
            names = list(scene.integrator().aov_names()) if arr.shape[-1] > 3 else []
            sums = arr[..., 3:3 + len(names)].astype(np.float64).sum(axis=(0, 1)) if names else []
            emit({"event": "image", "index": k, "path": str(path), "call_s": call, "compile_s": compile_s,
                  "render_s": call - compile_s, "kernels": kernels, "cache_hits": hits,
                  "aovs": {n: float(v) for n, v in zip(names, sums, strict=True)}})
        del scene
        gc.collect()


def _watch_parent(parent: int) -> None:
    """End this process when the parent dies (its pipe may stay open in a grandchild; a render may block)."""
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os._exit(3)


def serve(variant: str) -> int:
    # The protocol gets a private copy of stdout; fd 1 (and sys.stdout) now go to stderr.
    proto = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()

    def send(msg: dict[str, Any]) -> None:
        proto.write(json.dumps(msg) + "\n")
        proto.flush()

    engine = Engine(variant)
    send({"event": "ready", **engine.hello()})
    for line in sys.stdin:
        if not line.strip():
            continue
        req = json.loads(line)
        rid, op = req.get("id"), req.get("op")
        if op == "ping":
            send({"id": rid, "event": "pong"})
        elif op == "sleep":  # test hook: a render that hangs
            time.sleep(float(req.get("seconds", 60)))
            send({"id": rid, "event": "done"})
        elif op == "abort":  # test hook: a crash like LLVM's abort()
            print("rtbench worker: abort requested", file=sys.stderr, flush=True)
            os.abort()
        elif op == "render":
            try:
                engine.render(Path(req["dir"]), int(req.get("threads") or 0), req["renders"],
                              lambda m, rid=rid: send({"id": rid, **m}))
                send({"id": rid, "event": "done"})
            except Exception as exc:  # noqa: BLE001 - a bad scene is this request's error, not the worker's
                tb = traceback.format_exc()
                print(tb, file=sys.stderr, flush=True)
                send({"id": rid, "event": "error", "error": f"{type(exc).__name__}: {exc}", "traceback": tb})
        else:
            send({"id": rid, "event": "error", "error": f"unknown op {op!r}", "traceback": ""})
    return 0


def one_shot(job_dir: Path) -> int:
    job = json.loads((job_dir / "job.json").read_text())
    engine = Engine(job["variant"])
    out: dict[str, Any] = {**engine.hello(), "renders": []}

    def collect(m: dict[str, Any]) -> None:
        if m["event"] == "loaded":
            out["load_s"] = m["load_s"]
        else:
            out["renders"].append({k: v for k, v in m.items() if k != "event"})

    engine.render(job_dir, int(job.get("threads") or 0), job["renders"], collect)
    (job_dir / "result.json").write_text(json.dumps(out, indent=1))
    return 0


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "--serve":
        return serve(argv[1])
    if len(argv) == 1 and not argv[0].startswith("-"):
        return one_shot(Path(argv[0]))
    print("usage: python -m harness.engines.mitsuba.worker (--serve VARIANT | JOB_DIR)", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
