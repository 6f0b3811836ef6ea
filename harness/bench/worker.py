"""One process of the throughput gate: it times one tree's kernels (or a peer engine's) on request of the driver.

Run as ``python -m harness.bench.worker --role head|base [--tree DIR]`` or ``--role peer --engine NAME`` (the
registry's kernel peer, :func:`harness.engines.bench_kernel_peer`). ``--tree DIR`` is the directory that
holds the ``reference_tracer`` package to time (the head's working tree, or a baseline commit's tree that the
driver materialised); it is put first on ``sys.path``, and the worker refuses to start when the imported
package does not come from it. Everything else the worker runs (this file, :mod:`~harness.bench.catalogue`,
:mod:`~harness.bench.kit`) is the head's ``harness``, imported before the tree is put on ``sys.path`` (a
submodule of an imported package is found through that package, not ``sys.path``): one driver, two trees.
Nothing this module imports at its top (``harness``, ``harness.bench``: no imports) may import
``reference_tracer``: the tree's must be the first.

Protocol: length-prefixed pickles on stdin/stdout (``stdout`` is reserved for it; prints go to stderr).
Requests are ``(verb, kwargs)``; every reply is ``{"ok": True, ...}`` or ``{"ok": False, "error": text}``.

    hello                                 the tree's entry version and kernels, numba's threading layer
    setup(name, config, threads, clock, frame_scene[, time_build])
                                          build the inputs, prepare the kernel, run it once (compile/warm-up);
                                          replies the input hash, rays per call and the warm-up seconds (and,
                                          with time_build on a mesh closest hit, build_s and packed_bytes)
    time(reps)                            seconds per call of the prepared kernel (``reps`` calls timed together)
    outputs(index)                        the kernel's outputs (arrays at ``index``, or all for a frame)
    yardstick(reps)                       seconds per call of the compute yardstick on the same rays
    bound(dtype, threads)                 DRAM streaming bandwidth in bytes/s (see :func:`harness.bench.kit.dram_bound`)

Clocks: ``cpu`` = process CPU time (one-thread configuration: pre-emption by other users is not charged),
``wall`` = ``perf_counter`` (all-cores configuration: only wall time sees a loss of parallelism).
"""

from __future__ import annotations

import argparse
import os
import pickle
import struct
import sys
import time
import traceback
from pathlib import Path
from typing import Any, BinaryIO


def read_message(stream: BinaryIO) -> Any:
    header = stream.read(8)
    if len(header) < 8:
        raise EOFError("pipe closed")
    (size,) = struct.unpack("<Q", header)
    return pickle.loads(stream.read(size))


def write_message(stream: BinaryIO, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(data)) + data)
    stream.flush()


#: the CPUs this process may use, as it was started
_ALLOWED = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()


def pinned(on: bool) -> None:
    """Pin this process to ``RTBENCH_BENCH_PIN_CPU`` (the one-thread configuration: head and base on the same
    CPU while they are timed, so they share its conditions) or release it to every CPU (while compiling:
    two workers compiling at once must not share one CPU)."""
    pin = os.environ.get("RTBENCH_BENCH_PIN_CPU", "")
    if pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {int(pin)} if on else _ALLOWED)


class KernelWorker:
    """Times a ``reference_tracer`` tree's kernels through its ``bench_entry``."""

    def __init__(self, tree: Path) -> None:
        sys.path.insert(0, str(tree))
        import reference_tracer

        origin = Path(reference_tracer.__file__).resolve()
        if tree.resolve() not in origin.parents:
            raise RuntimeError(f"reference_tracer was imported from {origin}, not from the tree {tree}")
        self.tree = tree
        try:
            from reference_tracer import bench_entry
        except ImportError as exc:
            raise RuntimeError(f"{tree}: this reference_tracer has no bench_entry module ({exc})") from exc
        self.entry = bench_entry
        self.fn: Any = None
        self.inputs: dict[str, Any] = {}
        self.clock = time.process_time

    def hello(self) -> dict[str, Any]:
        import numba

        return {"entry_version": int(self.entry.ENTRY_VERSION), "kernels": list(self.entry.KERNELS),
                "tree": str(self.tree), "numba": numba.__version__,
                "threading_layer": os.environ.get("NUMBA_THREADING_LAYER", "default")}

    def setup(self, name: str, config: str, threads: int, clock: str,
              frame_scene: dict[str, Any] | None = None, time_build: bool = False) -> dict[str, Any]:
        import numba

        from harness.bench import catalogue

        bench = catalogue.BY_NAME[name]
        if bench.kernel not in self.entry.KERNELS:
            return {"supported": False, "reason": f"kernel {bench.kernel!r} is not in this tree's bench_entry"}
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        self.clock = time.process_time if clock == "cpu" else time.perf_counter
        self.inputs = catalogue.make_inputs(name, config, frame_scene=frame_scene, threads=threads)
        pinned(False)
        self.fn = self.entry.prepare(bench.kernel, self.inputs)
        t0 = time.perf_counter()
        self.fn()  # compile (or load numba's disk cache) and warm up: never timed
        warm_s = time.perf_counter() - t0
        build: dict[str, Any] = {}
        if time_build and bench.kernel == "mesh-closest" and "mesh-build" in self.entry.KERNELS:
            # the mesh's build (pack + BVH, wall clock, after the warm-up compiled the builders), asked of the
            # head only: the figure the report's mesh scaling plot draws beside the throughput
            make = self.entry.prepare("mesh-build", {**self.inputs, "precision": bench.dtype})
            t0 = time.perf_counter()
            size = make()
            build = {"build_s": time.perf_counter() - t0, "packed_bytes": int(size["bytes"])}
        pinned(True)
        return {"supported": True, "input_hash": catalogue.input_hash(self.inputs),
                "rays": catalogue.n_rays(name, self.inputs), "warmup_s": warm_s,
                "threads": numba.get_num_threads(), **build}

    def time(self, reps: int) -> dict[str, Any]:
        fn, clock = self.fn, self.clock
        t0 = clock()
        for _ in range(reps):
            fn()
        return {"s": (clock() - t0) / reps}

    def outputs(self, index: Any = None) -> dict[str, Any]:
        out = self.fn()
        if index is None:
            return {"outputs": {k: (v.copy() if hasattr(v, "copy") else v) for k, v in out.items()}}
        return {"outputs": {k: v[index] for k, v in out.items()}}

    def yardstick(self, reps: int) -> dict[str, Any]:
        import numpy as np

        from harness.bench import kit as B

        o, d = self.inputs["origins"], self.inputs["dirs"]
        out = np.empty(o.shape[0], o.dtype)
        B.compute_bound(o, d, out)
        t0 = self.clock()
        for _ in range(reps):
            B.compute_bound(o, d, out)
        return {"s": (self.clock() - t0) / reps}

    def bound(self, dtype: str, threads: int) -> dict[str, Any]:
        import numba

        from harness.bench import kit as B

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        return B.dram_bound(dtype)


class PeerWorker:
    """Times a benchmark peer engine on the same rays: the registry's kernel peer
    (``EngineSpec.bench.kernel_peer``, e.g. ``harness/engines/mitsuba/bench_peer.py``)."""

    def __init__(self, engine: str) -> None:
        import importlib

        from harness import engines  # the head's harness (this module's own package): the registry

        target = engines.spec(engine).bench.kernel_peer
        if not target:
            raise RuntimeError(f"{engine} times no kernel (its spec's bench.kernel_peer is unset)")
        module, cls = target.split(":")
        self.cls = getattr(importlib.import_module(module), cls)
        self.engine = engine
        self.peer: Any = None
        self.threads = -1
        self.fn: Any = None
        self.clock = time.process_time

    def hello(self) -> dict[str, Any]:
        return {"peer": self.engine}

    def setup(self, name: str, config: str, threads: int, clock: str,
              frame_scene: dict[str, Any] | None = None) -> dict[str, Any]:
        from harness.bench import catalogue

        bench = catalogue.BY_NAME[name]
        if bench.peer is None:
            return {"supported": False, "reason": f"{self.engine} has no counterpart of this benchmark"}
        if self.peer is None or threads != self.threads:
            self.peer = self.cls(threads)
            self.threads = threads
        self.clock = time.process_time if clock == "cpu" else time.perf_counter
        inputs = catalogue.make_inputs(name, config)
        self.fn = self.peer.prepare(bench.peer, inputs)
        if self.fn is None:
            return {"supported": False, "reason": f"{self.engine} has no counterpart of {bench.peer!r}"}
        self.fn()
        pinned(True)
        return {"supported": True, "input_hash": catalogue.input_hash(inputs), "rays": catalogue.n_rays(name, inputs)}

    def time(self, reps: int) -> dict[str, Any]:
        t0 = self.clock()
        for _ in range(reps):
            self.fn()
        return {"s": (self.clock() - t0) / reps}


class EmbreexWorker:
    """Times embreex (the Embree 4 binding trimesh uses: ``EmbreeScene.run``, a serial loop over the rays in
    Cython) on the same mesh and rays: ``INTERSECT`` (closest hit, triangle ids) or ``OCCLUDED`` up to tmax.
    An optional benchmark dependency (``pip install embreex``)."""

    def __init__(self) -> None:
        from embreex import rtcore_scene  # noqa: F401 — ImportError: the peer is skipped with this message

        self.fn: Any = None
        self.clock = time.process_time

    def hello(self) -> dict[str, Any]:
        import embreex

        return {"peer": "embreex", "version": getattr(embreex, "__version__", "?")}

    def setup(self, name: str, config: str, threads: int, clock: str,
              frame_scene: dict[str, Any] | None = None) -> dict[str, Any]:
        import numpy as np
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        from harness.bench import catalogue

        bench = catalogue.BY_NAME[name]
        if bench.peer not in ("mesh-closest", "mesh-any-hit"):
            return {"supported": False, "reason": "embreex: meshes only"}
        self.clock = time.process_time if clock == "cpu" else time.perf_counter
        inputs = catalogue.make_inputs(name, config)
        scene = rtcore_scene.EmbreeScene()
        self.mesh = TriangleMesh(scene, np.asarray(inputs["vertices"], np.float32),
                                 np.asarray(inputs["triangles"], np.int32))
        o = np.ascontiguousarray(inputs["origins"], np.float32)
        d = np.ascontiguousarray(inputs["dirs"], np.float32)
        tmax = np.ascontiguousarray(inputs["tmax"], np.float32) if "tmax" in inputs else None
        query = "OCCLUDED" if bench.peer == "mesh-any-hit" else "INTERSECT"
        self.fn = lambda: scene.run(o, d, dists=tmax, query=query)
        self.fn()
        pinned(True)
        return {"supported": True, "input_hash": catalogue.input_hash(inputs), "rays": catalogue.n_rays(name, inputs)}

    def time(self, reps: int) -> dict[str, Any]:
        t0 = self.clock()
        for _ in range(reps):
            self.fn()
        return {"s": (self.clock() - t0) / reps}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--role", choices=("head", "base", "peer", "embreex"), required=True)
    parser.add_argument("--tree", type=Path)
    parser.add_argument("--engine", help="the peer engine (--role peer): a benchmark peer of the registry")
    args = parser.parse_args()
    channel_in = sys.stdin.buffer
    channel_out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # stray prints (numba, drjit) must not corrupt the pipe
    sys.stdout = sys.stderr
    try:
        worker: Any = (PeerWorker(args.engine) if args.role == "peer" else EmbreexWorker() if args.role == "embreex"
                       else KernelWorker(args.tree))
        write_message(channel_out, {"ok": True, **worker.hello()})
    except Exception as exc:  # noqa: BLE001 — reported to the driver, which says what failed
        write_message(channel_out, {"ok": False, "error": f"{type(exc).__name__}: {exc}"})
        return 1
    while True:
        try:
            verb, kwargs = read_message(channel_in)
        except EOFError:
            return 0
        if verb == "quit":
            return 0
        try:
            reply = getattr(worker, verb)(**kwargs)
            write_message(channel_out, {"ok": True, **reply})
        except Exception as exc:  # noqa: BLE001 — reported to the driver
            write_message(channel_out, {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                                        "traceback": traceback.format_exc(limit=8)})


if __name__ == "__main__":
    sys.exit(main())
