"""Running Mitsuba render jobs in a **persistent** child process (:mod:`harness.engines.mitsuba.worker`).

Each Python process (a suite pool worker, a test session, the CLI) keeps one worker process per Mitsuba variant
(:func:`get_worker`), shared by both Mitsuba adapters: ``python -m harness.engines.mitsuba.worker --serve
VARIANT`` with the probed variant's ``DRJIT_LIBLLVM_PATH``. It imports Mitsuba, sets the variant and registers
the lecture plugins **once**; every job then only loads its scene and renders. Per job the parent writes
``scene.xml`` (+ PLY files) into a temporary directory, sends one JSON-lines request, reads back the images
(``.npy``) and removes the directory.

Failure handling:

* an exception in the worker (bad XML, unknown plugin) is a :class:`~harness.engines.base.RenderError`
  whose ``log`` holds the worker's message and traceback; the worker stays up;
* a crash (including an LLVM abort) or a non-zero exit is a ``RenderError`` carrying the worker's stderr; the
  next job starts a new worker;
* a job that takes longer than ``timeout_s`` kills the worker (``RenderError(timed_out=True)``); the next job
  starts a new worker;
* a missing Mitsuba is :class:`~harness.engines.base.EngineUnavailable`.

Timing (every figure in seconds, per job; see also the adapters)
================================================================

==============  ================================================================================================
``startup_s``   the worker's one-time process cost: from ``Popen`` to its ``ready`` line (interpreter start,
                ``import mitsuba``, ``set_variant``, plugin registration). Reported on **every** job that
                worker serves (it is the process's cost, paid once); ``fresh`` says whether *this* job paid it
``load_s``      ``mi.load_file`` of this job's scene, inside the worker
``wall_s``      the parent's wall time of the job: writing the inputs, the request, scene load, render(s), the
                images back in memory; **plus** ``startup_s`` when the job started the worker (``fresh``).
                So a job in a fresh worker has ``wall_s = startup_s + load + render``, a job in a running
                worker (a warm engine, the normal case in a suite) ``wall_s = load + render``
renders         per render: ``call_s`` (``mi.render`` to image in host memory), ``compile_s`` (JIT compile
                time of kernels not compiled earlier in this worker or found in drjit's disk cache),
                ``render_s = call_s - compile_s``, ``aovs`` (each AOV channel summed over the film: the
                lecture integrator's rays by kind)
==============  ================================================================================================
"""

from __future__ import annotations

import atexit
import collections
import itertools
import json
import queue
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from harness.child_paths import with_search_path_first
from harness.engines.base import EngineInfo, EngineUnavailable, RenderError
from harness.engines.mitsuba.variant import INSTALL_MITSUBA, VariantChoice, choose_variant

#: Seconds a new worker may take to import Mitsuba and set its variant (at least; the job's timeout if larger).
STARTUP_TIMEOUT_S = 120.0
#: stderr lines of a worker kept for error reports.
STDERR_LINES = 400


@dataclass
class WorkerResult:
    """What one job produced: the film images (as rendered) and its timing report."""

    images: list[np.ndarray]
    report: dict[str, Any]
    wall_s: float
    log: str = ""
    variant: VariantChoice | None = field(default=None, repr=False)


def engine_info(name: str, choice: VariantChoice | None = None) -> EngineInfo:
    """``probe()`` for both Mitsuba adapters: version, variant, LLVM library and why."""
    choice = choice or choose_variant()
    details = {"llvm_path": choice.llvm_path or "", "variant_reason": choice.reason,
               "cached_probe": choice.cached,
               "attempts": [{"variant": a.variant, "llvm_path": a.llvm_path, "ok": a.ok, "error": a.error}
                            for a in choice.attempts]}
    if not choice.available:
        return EngineInfo(name, False, choice.mitsuba_version, "", choice.reason,
                          choice.install_command or INSTALL_MITSUBA, details)
    return EngineInfo(name, True, choice.mitsuba_version, choice.variant, "", choice.install_command, details)


class _Dead(Exception):
    """The worker's stdout closed: it exited or crashed."""


class _Timeout(Exception):
    """No reply before the deadline (not ``TimeoutError``: that is an ``OSError``, caught as a dead pipe)."""


class MitsubaWorker:
    """One persistent ``mitsuba_worker --serve`` process (started lazily, restarted after a crash/timeout)."""

    def __init__(self, choice: VariantChoice):
        self.choice = choice
        self.proc: subprocess.Popen[str] | None = None
        self.startup_s = 0.0
        self.hello: dict[str, Any] = {}
        self.jobs_served = 0
        self.starts = 0
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._stderr: collections.deque[str] = collections.deque(maxlen=STDERR_LINES)
        self._stderr_count = 0
        self._lock = threading.Lock()
        self._ids = itertools.count(1)

    # -- process ------------------------------------------------------------------------------------------
    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None and self.proc.poll() is None else None

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    @staticmethod
    def _pump(stream: Any, sink: Any, eof: Any = None) -> None:
        try:
            for line in stream:
                sink(line.rstrip("\n"))
        except (OSError, ValueError):  # the stream was closed under us (kill)
            pass
        if eof is not None:
            eof(None)  # EOF: the worker is gone

    def _err_line(self, line: str) -> None:
        self._stderr.append(line)
        self._stderr_count += 1

    def _stderr_since(self, mark: int) -> str:
        lines = list(self._stderr)
        new = self._stderr_count - mark
        return "\n".join(lines[-new:] if 0 < new <= len(lines) else (lines if new > 0 else []))

    def start(self, timeout_s: float) -> None:
        env = self.choice.env()
        root = Path(__file__).resolve().parents[3]  # harness/engines/mitsuba/runner.py → the imported harness's
        from harness.locations import is_site_directory  # parent: a checkout, a mutant tree or site-packages

        # an installed wheel's site-packages is on the child's sys.path already; the worker may run elsewhere
        with_search_path_first(env, *([] if is_site_directory(root) else [root]))
        env.setdefault("PYTHONUNBUFFERED", "1")
        self._lines = queue.Queue()
        self._stderr.clear()
        self._stderr_count = 0
        t = time.perf_counter()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "harness.engines.mitsuba.worker", "--serve", self.choice.variant],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
            bufsize=1)
        self.starts += 1
        self.jobs_served = 0
        lines = self._lines
        threading.Thread(target=self._pump, args=(self.proc.stdout, lines.put, lines.put), daemon=True).start()
        threading.Thread(target=self._pump, args=(self.proc.stderr, self._err_line), daemon=True).start()
        try:
            msg = self._next(time.perf_counter() + timeout_s)
        except _Dead:
            log = self._finish_dead()
            if "No module named 'mitsuba'" in log or "No module named 'drjit'" in log:
                raise EngineUnavailable("the mitsuba package is not installed", INSTALL_MITSUBA) from None
            raise RenderError(f"Mitsuba ({self.choice.variant}) worker {self._how()} while starting: "
                              f"{_last_line(log)}", log) from None
        except _Timeout:
            self.kill()
            raise RenderError(f"Mitsuba ({self.choice.variant}) worker did not start within {timeout_s:g} s",
                              self._stderr_since(0), timed_out=True) from None
        if msg.get("event") != "ready":
            self.kill()
            raise RenderError(f"Mitsuba worker sent {msg!r} instead of ready", self._stderr_since(0))
        self.startup_s = time.perf_counter() - t
        self.hello = msg

    def _how(self) -> str:
        rc = self.proc.poll() if self.proc is not None else None
        if rc is None:
            return "closed its output"
        return f"was killed by signal {-rc}" if rc < 0 else f"exited with status {rc}"

    def _finish_dead(self) -> str:
        if self.proc is not None:
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        time.sleep(0.05)  # let the stderr pump drain
        return self._stderr_since(0)

    def kill(self) -> None:
        """Stop the worker now (SIGKILL) and reap it."""
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        for s in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            try:
                if s:
                    s.close()
            except OSError:
                pass

    def close(self) -> None:
        """Ask the worker to exit (EOF on stdin); kill it if it does not within a few seconds."""
        if self.proc is None:
            return
        try:
            if self.proc.stdin:
                self.proc.stdin.close()
            self.proc.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            pass
        self.kill()
        self.proc = None

    # -- protocol -----------------------------------------------------------------------------------------
    def _next(self, deadline: float) -> dict[str, Any]:
        while True:
            left = deadline - time.perf_counter()
            if left <= 0:
                raise _Timeout
            try:
                line = self._lines.get(timeout=left)
            except queue.Empty:
                raise _Timeout from None
            if line is None:
                raise _Dead
            line = line.strip()
            if line.startswith("{"):
                return json.loads(line)

    def ensure(self, timeout_s: float) -> bool:
        """Start the worker unless it is running; True when this call started it."""
        with self._lock:
            if self.alive():
                return False
            if self.proc is not None:
                self.kill()
            self.start(max(STARTUP_TIMEOUT_S, timeout_s))
            return True

    def request(self, req: dict[str, Any], timeout_s: float) -> tuple[list[dict[str, Any]], bool, str]:
        """Send ``req``; return (its replies up to ``done``, whether this call started the worker, stderr)."""
        fresh = self.ensure(timeout_s)
        with self._lock:
            rid = next(self._ids)
            mark = self._stderr_count
            replies: list[dict[str, Any]] = []
            deadline = time.perf_counter() + timeout_s
            try:
                assert self.proc is not None and self.proc.stdin is not None
                self.proc.stdin.write(json.dumps({**req, "id": rid}) + "\n")
                self.proc.stdin.flush()
                while True:
                    msg = self._next(deadline)
                    if msg.get("id") != rid:
                        continue
                    msg["t"] = time.perf_counter()
                    replies.append(msg)
                    if msg.get("event") in ("done", "error", "pong"):
                        break
            except (_Dead, BrokenPipeError, OSError):
                log = self._finish_dead()
                raise RenderError(f"Mitsuba ({self.choice.variant}) {self._how()}: {_last_line(log)}",
                                  log) from None
            except _Timeout:
                self.kill()
                raise RenderError(f"Mitsuba ({self.choice.variant}) timed out after {timeout_s:g} s "
                                  f"(worker killed)", self._stderr_since(mark), timed_out=True) from None
            except BaseException:  # e.g. the suite's SIGALRM backstop: the worker's state is unknown
                self.kill()
                raise
            self.jobs_served += 1
            return replies, fresh, self._stderr_since(mark)


def _last_line(log: str) -> str:
    last = next((ln for ln in reversed(log.splitlines()) if ln.strip()), "no output")
    return last.strip()[:300]


_WORKERS: dict[tuple[str, str | None], MitsubaWorker] = {}
_WORKERS_LOCK = threading.Lock()


def get_worker(choice: VariantChoice) -> MitsubaWorker:
    """This process's persistent worker for ``choice`` (created on first use; started by the first job)."""
    key = (choice.variant, choice.llvm_path)
    with _WORKERS_LOCK:
        w = _WORKERS.get(key)
        if w is None:
            w = _WORKERS[key] = MitsubaWorker(choice)
        return w


@atexit.register
def shutdown_workers() -> None:
    """Stop every worker of this process (also registered with ``atexit``)."""
    with _WORKERS_LOCK:
        workers = list(_WORKERS.values())
        _WORKERS.clear()
    for w in workers:
        w.close()


def worker_extra(report: dict[str, Any]) -> dict[str, Any]:
    """The worker facts an adapter keeps in ``RenderOutput.extra["worker"]``."""
    return {"pid": report.get("pid"), "fresh": bool(report.get("fresh")), "jobs_served": report.get("jobs_served"),
            "starts": report.get("worker_starts"), "import_s": report.get("import_s")}


def run_job(engine_inputs: dict[str, str], mode: str, renders: list[dict[str, Any]], threads: int = 0,
            timeout_s: float = 600.0, choice: VariantChoice | None = None) -> WorkerResult:
    """Render ``engine_inputs`` (``scene.xml`` + files) once per entry of ``renders`` (one scene load) in this
    process's persistent worker. ``report``: ``version``, ``variant``, ``startup_s``, ``import_s``,
    ``load_s``, ``fresh``, ``pid``, ``jobs_served``, ``renders`` (see the module docstring)."""
    choice = choice or choose_variant()
    if not choice.available:
        raise EngineUnavailable(f"Mitsuba is not usable: {choice.reason}", choice.install_command or INSTALL_MITSUBA)
    worker = get_worker(choice)
    fresh = worker.ensure(timeout_s)  # its start-up is added to wall_s below (not timed twice)
    with tempfile.TemporaryDirectory(prefix="rtbench-mitsuba-") as tmp:
        job_dir = Path(tmp)
        t = time.perf_counter()
        for name, text in engine_inputs.items():
            (job_dir / name).write_text(text)
        replies, restarted, log = worker.request({"op": "render", "dir": str(job_dir), "mode": mode,
                                              "threads": threads, "renders": renders}, timeout_s)
        last = replies[-1]
        if last.get("event") == "error":
            raise RenderError(f"Mitsuba ({choice.variant}): {str(last.get('error', ''))[:300]}",
                              (log + "\n" + str(last.get("traceback", ""))).strip())
        images = []
        try:
            for r in replies:
                if r.get("event") == "image":
                    images.append(np.load(r["path"]))
        except (OSError, ValueError) as exc:
            raise RenderError(f"Mitsuba worker output unreadable: {exc}", log) from None
        wall = time.perf_counter() - t
    if restarted:  # it died between ensure() and the request: this job paid a start-up inside ``wall``
        fresh, wall = True, wall - worker.startup_s
    if len(images) != len(renders):
        raise RenderError(f"Mitsuba worker returned {len(images)} of {len(renders)} images", log)
    load = next((r["load_s"] for r in replies if r.get("event") == "loaded"), 0.0)
    keys = ("call_s", "compile_s", "render_s", "kernels", "cache_hits")
    report = {"version": worker.hello.get("version", ""), "variant": worker.hello.get("variant", choice.variant),
              "startup_s": worker.startup_s, "import_s": worker.hello.get("import_s", 0.0), "load_s": load,
              "fresh": fresh, "pid": worker.hello.get("pid"), "jobs_served": worker.jobs_served,
              "worker_starts": worker.starts,
              "renders": [{**{k: r[k] for k in keys}, "aovs": r.get("aovs") or {}}
                          for r in replies if r.get("event") == "image"]}
    if fresh:
        wall += worker.startup_s
    return WorkerResult(images, report, wall, log, choice)
