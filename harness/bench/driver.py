"""The driver of the throughput gate: head and base trees timed side by side, in interleaved rounds.

Processes: one :mod:`~harness.bench.worker` for the head tree and one for the base tree (``--rtbench-base-tree``:
a baseline commit's ``reference_tracer`` materialised by ``rtbench bench``), and optionally one for the Mitsuba
peer and one for embreex (mesh benchmarks; skipped with its reason when not installed) — per thread
configuration (see :meth:`ABSession.worker`). Each benchmark, in each thread configuration:

1. every worker builds the same inputs from the same seeds and reports their hash (they must agree);
2. each worker runs the kernel once (compile or load numba's cache, warm up: never timed);
3. the head's time of one call sets ``reps``, the calls per timed sample (≥ ``TARGET_SAMPLE_S``); base and
   head use the same ``reps``;
4. ``rounds`` rounds; in each, ``SUBSAMPLES`` samples per side alternating A B, B A, … and the round's figure
   of each side is the minimum of its samples (interference only adds time); the peer is sampled in the same
   round. Rounds (11 quick, see ``ROUNDS``): a 1.3× change shows in every round, signed-rank p = 2/2¹¹ ≈ 10⁻³,
   and still p < 0.01 with a round or two reversed by a burst of load; same-commit rounds stay within ±6 %
   (:mod:`harness.bench.stats`);
5. the outputs are checked: the head's and the base's kernels against the oracle (:mod:`~harness.bench.oracle`)
   on a sample of the timed rays; a frame's image and rays by kind against the base's.

Clocks (see :mod:`~harness.bench.worker`): one thread → process CPU time; all cores → wall clock.
Everything is returned raw (per-round seconds, checks, hashes); the statistics and the verdict are
:mod:`harness.bench.gate`'s.

The workers run ``python -m harness.bench.worker`` in :data:`ROOT` (the directory holding the driver's own
``harness``) with ``PYTHONPATH`` removed: each worker imports this very ``harness`` (the head's driver code,
one driver for both trees) and puts the tree it times first on ``sys.path`` before it imports
``reference_tracer`` (:class:`~harness.bench.worker.KernelWorker`).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from harness.bench import catalogue, oracle
from harness.bench.worker import read_message, write_message

#: the directory holding the driver's ``harness`` (and the head's ``reference_tracer``): the workers' cwd
ROOT = Path(__file__).resolve().parents[2]

#: seconds one timed sample should last at least (quick, full): long against the clock's resolution (1 µs) and
#: the kernels' own call overhead (~20 µs), short enough that most samples see no interruption by other users
TARGET_SAMPLE_S = {"quick": 0.003, "full": 0.01}
#: samples per side and round, alternating A B A B …; the round's figure for each side is the minimum of its
#: samples. Interference from other users (pre-emption, a busy sibling core, cache pollution) only ever adds
#: time, so the minimum of a few short samples is the undisturbed time; the rounds then give its spread
SUBSAMPLES = 5
#: the all-cores configuration (wall clock) sees every other process on the machine: 7 samples per side and round
SUBSAMPLES_WALL = 7
#: samples longer than this (a 512² frame: ~1 s) take 3 per side and round: the minimum of 3 is enough for them
LONG_SAMPLE_S = 0.2
LONG_SUBSAMPLES = 3
#: the kernel peer's samples per round (information, not gated)
PEER_SUBSAMPLES = 3
#: rounds per benchmark and thread configuration (see step 4 of the module docstring). The two-sided exact
#: signed-rank test over n paired rounds has its smallest p at 2/2ⁿ: 7 rounds can never reach p ≤ 0.01, 9 reach
#: it only when at most the round of rank 1 is reversed (W ≤ 1), 11 allow reversed rounds of rank sum W ≤ 5 (of
#: 66). 11 rounds: one or two rounds spoilt by a burst of load do not hide a 1.3× slowdown. Full: 15 (W ≤ 25).
ROUNDS = {"quick": 11, "full": 15}
#: frames are long (~30 ms quick, ~1 s full at 512²): 9 rounds, the fewest that can reach p ≤ 0.01
FRAME_ROUNDS = {"quick": 9, "full": 9}
#: PSNR (peak 1) of the head's frame against the base's that counts as the same image: the lecture-mode gate
#: of Mitsuba against the reference (100 dB), i.e. the level at which two implementations of the same model agree
FRAME_PSNR_DB = 100.0


class WorkerError(RuntimeError):
    pass


class Worker:
    """One :mod:`~harness.bench.worker` process, talked to over its stdin/stdout."""

    def __init__(self, role: str, tree: Path | None = None, env: dict[str, str] | None = None,
                 engine: str | None = None) -> None:
        self.role = role
        cmd = [sys.executable, "-m", "harness.bench.worker", "--role", role]
        if tree is not None:
            cmd += ["--tree", str(tree)]
        if engine is not None:
            cmd += ["--engine", engine]
        child_env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        child_env.update(env or {})
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=None,
                                     env=child_env, cwd=str(ROOT))
        hello = read_message(self.proc.stdout)  # type: ignore[arg-type]
        if not hello.get("ok"):
            self.close()
            raise WorkerError(f"{role} worker did not start: {hello.get('error')}")
        self.hello = hello

    def call(self, verb: str, **kwargs: Any) -> dict[str, Any]:
        self.send(verb, **kwargs)
        return self.receive(verb)

    def send(self, verb: str, **kwargs: Any) -> None:
        """Send a request without waiting for its reply (:meth:`receive` it later): two workers can compile
        at the same time, one per core."""
        write_message(self.proc.stdin, (verb, kwargs))  # type: ignore[arg-type]

    def receive(self, verb: str) -> dict[str, Any]:
        try:
            reply = read_message(self.proc.stdout)  # type: ignore[arg-type]
        except EOFError as exc:
            raise WorkerError(f"{self.role} worker died during {verb} (exit {self.proc.poll()})") from exc
        if not reply.get("ok"):
            raise WorkerError(f"{self.role} worker: {verb}: {reply.get('error')}\n{reply.get('traceback', '')}")
        return reply

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                write_message(self.proc.stdin, ("quit", {}))  # type: ignore[arg-type]
                self.proc.wait(timeout=10)
        except Exception:  # noqa: BLE001 — best effort; kill below
            pass
        if self.proc.poll() is None:
            self.proc.kill()


def tree_env(tree: Path, numba_cache: Path | None = None) -> dict[str, str]:
    """``NUMBA_CACHE_DIR`` for a materialised tree, outside any clone (``numba_cache/<tree id>``; ``rtbench
    bench`` passes ``<rtbench cache>/numba``); nothing for the working tree (its own ``__pycache__``)."""
    if numba_cache is None or tree.resolve() == ROOT.resolve():
        return {}
    return {"NUMBA_CACHE_DIR": str(Path(numba_cache).absolute() / tree.resolve().name)}


class ABSession:
    """The workers of one ``rtbench bench`` run and the measurement of one benchmark (:meth:`measure`)."""

    def __init__(self, config: str, head_tree: Path, base_tree: Path | None, peers: bool,
                 numba_cache: Path | None = None) -> None:
        self.config = config
        self.head_tree = head_tree
        self.base_tree = base_tree
        self.peers = peers
        self.numba_cache = numba_cache
        self.base_reason = "no base tree (rtbench bench --no-base)"
        self.peer_reason = "not requested (rtbench bench --peers)"
        from harness import engines

        #: the registry's kernel peer (EngineSpec.bench.kernel_peer): timed on the same rays, as information
        self.peer_engine = engines.bench_kernel_peer()
        self.embreex_reason = "not requested (rtbench bench --peers)"
        self._workers: dict[tuple[str, int], Worker | None] = {}
        self._bounds: dict[tuple[str, int], dict[str, Any]] = {}

    def worker(self, role: str, threads: int) -> Worker | None:
        """The ``role`` worker for ``threads`` threads, started on first use. Each thread configuration has its
        own processes, started with ``NUMBA_NUM_THREADS = threads``: a one-thread process then has no idle pool
        threads whose spin-waiting (OpenMP's) the CPU-time clock would charge. One-thread workers are all pinned
        to the same CPU: on a shared machine two CPUs can differ by tens of per cent at a given moment (another
        user's load on a sibling, cache pollution), and a head and a base on different CPUs would measure that."""
        key = (role, threads)
        if key not in self._workers:
            # OMP_WAIT_POLICY=passive: a worker that waits must not spin its OpenMP threads on the cores the
            # other worker is being timed on (libgomp spins for up to ~ms after each parallel region by default)
            env = {"NUMBA_NUM_THREADS": str(threads), "OMP_WAIT_POLICY": "passive"}
            if threads == 1 and hasattr(os, "sched_getaffinity"):
                env["RTBENCH_BENCH_PIN_CPU"] = str(max(os.sched_getaffinity(0)))
            if role == "head":
                self._workers[key] = Worker("head", self.head_tree,
                                            {**env, **tree_env(self.head_tree, self.numba_cache)})
            elif role == "base":
                if self.base_tree is None:
                    self._workers[key] = None
                else:
                    base = Worker("base", self.base_tree, {**env, **tree_env(self.base_tree, self.numba_cache)})
                    head = self.worker("head", threads)
                    if base.hello["entry_version"] != head.hello["entry_version"]:  # type: ignore[union-attr]
                        base.close()
                        raise WorkerError(f"the base tree has bench_entry version {base.hello['entry_version']}; "
                                          f"the head's driver speaks {head.hello['entry_version']}")  # type: ignore[union-attr]
                    self._workers[key] = base
            elif not self.peers:
                self._workers[key] = None
            elif role == "embreex":
                try:
                    self._workers[key] = Worker("embreex", None, env)
                except WorkerError as exc:
                    self.embreex_reason = f"embreex skipped: {exc} (pip install embreex)"
                    self._workers[key] = None
            elif self.peer_engine is None:
                self.peer_reason = "no benchmark peer times kernels (EngineSpec.bench.kernel_peer)"
                self._workers[key] = None
            else:
                try:
                    self._workers[key] = Worker("peer", None, env, engine=self.peer_engine)
                except WorkerError as exc:
                    self.peer_reason = str(exc)
                    self._workers[key] = None
        return self._workers[key]

    def close(self) -> None:
        for w in self._workers.values():
            if w is not None:
                w.close()

    def bound(self, dtype: str, threads: int) -> dict[str, Any]:
        key = (dtype, threads)
        if key not in self._bounds:
            self._bounds[key] = self.worker("head", threads).call("bound", dtype=dtype, threads=threads)  # type: ignore[union-attr]
        return self._bounds[key]

    def measure(self, name: str, threads: int, clock: str, frame_scene: dict[str, Any] | None = None,
                round_hook: Any = None) -> dict[str, Any]:
        """Everything about benchmark ``name`` at ``threads`` threads, raw (see the module docstring)."""
        bench = catalogue.BY_NAME[name]
        cfg = self.config
        setup = {"name": name, "config": cfg, "threads": threads, "clock": clock, "frame_scene": frame_scene}
        inputs = catalogue.make_inputs(name, cfg, frame_scene=frame_scene, threads=threads)
        info: dict[str, Any] = {"benchmark": name, "kernel": bench.kernel, "dtype": bench.dtype,
                                "objects": bench.objects, "threads": threads, "clock": clock, "config": cfg,
                                "engine": "reference", "description": bench.description,
                                "input_hash": catalogue.input_hash(inputs), "rays": catalogue.n_rays(name, inputs),
                                "bytes_per_ray": catalogue.bytes_per_ray(name)}
        head_w = self.worker("head", threads)
        base_w = self.worker("base", threads)
        peer_w = self.worker("peer", threads) if bench.peer is not None else None
        emb_w = self.worker("embreex", threads) if bench.kernel.startswith("mesh-") else None
        assert head_w is not None
        # head and base set up (compile on a cold cache) at the same time, each on its own core
        t0 = time.perf_counter()
        head_w.send("setup", **setup, time_build=True)
        if base_w is not None:
            base_w.send("setup", **setup)
        head = head_w.receive("setup")
        info["head_warmup_s"] = head["warmup_s"]
        for key in ("build_s", "packed_bytes"):  # mesh closest hit: the build, timed once (worker.KernelWorker.setup)
            if key in head:
                info[f"head_{key}"] = head[key]
        info["head_input_hash"] = head["input_hash"]
        base_ok = False
        if base_w is not None:
            base = base_w.receive("setup")
            info["base_setup_s"] = time.perf_counter() - t0
            base_ok = bool(base["supported"])
            if base_ok:
                info["base_input_hash"] = base["input_hash"]
            else:
                info["base_reason"] = base["reason"]
        else:
            info["base_reason"] = self.base_reason
        peer_ok = False
        if peer_w is not None:
            try:
                p = peer_w.call("setup", **{**setup, "frame_scene": None})
                peer_ok = bool(p["supported"])
                if peer_ok:
                    info["peer_input_hash"] = p["input_hash"]
            except WorkerError as exc:
                info["peer_reason"] = str(exc)
        else:
            info["peer_reason"] = (f"{self.peer_engine} has no counterpart" if bench.peer is None
                                   else self.peer_reason)

        emb_ok = False
        if emb_w is not None:
            try:
                e = emb_w.call("setup", **{**setup, "frame_scene": None})
                emb_ok = bool(e["supported"])
                if emb_ok:
                    info["embreex_input_hash"] = e["input_hash"]
            except WorkerError as exc:
                info["embreex_reason"] = str(exc)
        elif bench.kernel.startswith("mesh-"):
            info["embreex_reason"] = self.embreex_reason

        probe = min(head_w.call("time", reps=1)["s"] for _ in range(2))
        reps = max(1, math.ceil(TARGET_SAMPLE_S[cfg] / max(probe, 1e-7)))
        rounds = (FRAME_ROUNDS if bench.kernel == "frame" else ROUNDS)[cfg]
        subsamples = (SUBSAMPLES_WALL if clock == "wall" else SUBSAMPLES) if probe * reps < LONG_SAMPLE_S \
            else LONG_SUBSAMPLES
        p_reps = 0
        if peer_ok:
            p_probe = peer_w.call("time", reps=1)["s"]  # type: ignore[union-attr]
            p_reps = max(1, math.ceil(TARGET_SAMPLE_S[cfg] / max(p_probe, 1e-7)))
        e_reps = 0
        if emb_ok:
            e_probe = emb_w.call("time", reps=1)["s"]  # type: ignore[union-attr]
            e_reps = max(1, math.ceil(TARGET_SAMPLE_S[cfg] / max(e_probe, 1e-7)))
        head_s: list[float] = []
        base_s: list[float] = []
        peer_s: list[float] = []
        emb_s: list[float] = []
        for _ in range(rounds):
            head_sub: list[float] = []
            base_sub: list[float] = []
            for j in range(subsamples):
                order = ("head", "base") if j % 2 == 0 else ("base", "head")
                for side in order:
                    if side == "head":
                        head_sub.append(head_w.call("time", reps=reps)["s"])
                    elif base_w is not None and base_ok:
                        base_sub.append(base_w.call("time", reps=reps)["s"])
            head_s.append(min(head_sub))
            if base_sub:
                base_s.append(min(base_sub))
            if peer_ok:  # the peer in the same round, so × Mitsuba has a per-round spread too
                peer_s.append(min(peer_w.call("time", reps=p_reps)["s"]  # type: ignore[union-attr]
                                  for _ in range(PEER_SUBSAMPLES)))
            if emb_ok:
                emb_s.append(min(emb_w.call("time", reps=e_reps)["s"]  # type: ignore[union-attr]
                                 for _ in range(PEER_SUBSAMPLES)))
            if round_hook is not None:
                round_hook()
        info.update(reps=reps, rounds=rounds, subsamples=subsamples, head_s=head_s, base_s=base_s)
        if peer_ok:
            info.update(peer_s=peer_s, peer_reps=p_reps, peer=self.peer_engine)
        if emb_ok:
            info.update(embreex_s=emb_s, embreex_reps=e_reps)
        if bench.kernel != "frame":
            info["compute_s"] = min(head_w.call("yardstick", reps=reps)["s"] for _ in range(3))
            info["bound"] = self.bound(bench.dtype, threads)
        info["check"] = self.check(name, inputs, head_w, base_w if base_ok else None)
        return info

    def check(self, name: str, inputs: dict[str, Any], head_w: Worker, base_w: Worker | None) -> dict[str, Any]:
        """The output check (see the module docstring): ``{"head": report, "base": report or None, "ok"}``."""
        bench = catalogue.BY_NAME[name]
        if bench.kernel == "frame":
            head = head_w.call("outputs", index=None)["outputs"]
            out: dict[str, Any] = {"head_rays": head["rays"], "head_finite": bool(np.isfinite(head["image"]).all())}
            ok = out["head_finite"]
            if base_w is not None:
                base = base_w.call("outputs", index=None)["outputs"]
                out["base_rays"] = base["rays"]
                out["rays_equal"] = head["rays"] == base["rays"]
                mse = float(np.mean((np.asarray(head["image"], np.float64) - base["image"]) ** 2))
                out["psnr_db_vs_base"] = math.inf if mse == 0 else 10 * math.log10(1.0 / mse)
                out["psnr_floor_db"] = FRAME_PSNR_DB
                ok = ok and out["rays_equal"] and out["psnr_db_vs_base"] >= FRAME_PSNR_DB
            out["ok"] = bool(ok)
            return out
        n = catalogue.n_rays(name, inputs)
        index = oracle.mesh_sample(n, len(inputs["triangles"])) if "triangles" in inputs else oracle.sample_index(n)
        head_out = head_w.call("outputs", index=index)["outputs"]
        result: dict[str, Any] = {"head": oracle.check(bench.kernel, inputs, index, head_out, bench.dtype)}
        if base_w is not None:
            base_out = base_w.call("outputs", index=index)["outputs"]
            result["base"] = oracle.check(bench.kernel, inputs, index, base_out, bench.dtype)
        result["ok"] = bool(result["head"]["ok"])
        return result
