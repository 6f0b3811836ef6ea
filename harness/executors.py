"""Executors that run suite cells: anything implementing :class:`concurrent.futures.Executor`.

The suite submits a top-level, picklable cell function with plain-data arguments (scene TOML text, renderer
name, settings dict) and gets back the image and timings, so a cell can run in another process or on another
machine with no shared filesystem. Specs for :func:`make_executor`:

* ``"local"`` — a :class:`~concurrent.futures.ProcessPoolExecutor` of ``jobs`` worker processes started
  with ``spawn`` (a fresh interpreter: no state inherited from the client, like a remote worker; safe with
  Mitsuba's and numba's threads). Workers persist across cells, so JIT compilation is paid once per worker.
* ``"dask://HOST:PORT"`` — the Dask executor (:mod:`harness.executors_dask`): one Dask task per cell on an
  existing ``distributed`` cluster; a scheduler that does not answer raises :class:`ExecutorSpecError`.

:func:`is_broken` tells the scheduler (:mod:`harness.run.scheduler`) that an executor lost a worker
(``BrokenProcessPool`` locally); what follows is decided there.

Both executors carry the workers' notices (:mod:`harness.notices`: "compiling reference kernels …") to the
client while cells run: ``executor.notices`` is a queue of notice dicts the scheduler reads (``get_nowait``).
Locally it is a ``multiprocessing`` queue handed to every worker by the pool's initializer
(:func:`install_notice_queue`); on Dask the worker logs an event and the client subscribes to its topic.
"""

from __future__ import annotations

import multiprocessing
import queue
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

EXECUTOR_SPECS = ("local", "dask://HOST:PORT")


class ExecutorSpecError(ValueError):
    """An executor spec that names no known executor (a usage error: exit code 2)."""


class LocalPool(ProcessPoolExecutor):
    """The local process pool (``spawn``) with ``notices``: the queue its workers' notices arrive in."""

    def __init__(self, jobs: int):
        ctx = multiprocessing.get_context("spawn")
        self._notice_pipe: Any = ctx.SimpleQueue()  # put() writes at once: a notice is never behind its result
        self.notices = _Notices(self._notice_pipe)
        super().__init__(max_workers=jobs, mp_context=ctx, initializer=install_notice_queue,
                         initargs=(self._notice_pipe,))


class _Notices:
    """``get_nowait()`` over a :class:`multiprocessing.SimpleQueue` (``queue.Empty`` when nothing is there)."""

    def __init__(self, pipe: Any):
        self.pipe = pipe

    def get_nowait(self) -> Any:
        if self.pipe.empty():
            raise queue.Empty
        return self.pipe.get()


def install_notice_queue(notices: Any) -> None:
    """Pool initializer (in each worker): send this process's notices to the client's queue."""
    from harness import notices as channel

    channel.install(notices.put)


def make_executor(spec: str, jobs: int) -> Executor:
    """An executor for ``spec`` (``"local"`` or ``"dask://HOST:PORT"``) running ``jobs`` cells at once."""
    jobs = max(1, int(jobs))
    if spec == "local":
        return LocalPool(jobs)
    if spec.startswith("dask://"):
        return _dask_executor(spec[len("dask://"):], jobs)
    raise ExecutorSpecError(f"unknown executor {spec!r}; expected one of: {', '.join(EXECUTOR_SPECS)}")


def _dask_executor(address: str, jobs: int) -> Executor:
    """The Dask executor (:func:`harness.executors_dask.make_dask_executor`): connects to the scheduler."""
    from harness.executors_dask import make_dask_executor

    return make_dask_executor(f"dask://{address}", jobs)


def is_broken(exc: BaseException) -> bool:
    """True when ``exc`` from ``future.result()`` means the worker died (not an error of the cell itself)."""
    if isinstance(exc, BrokenProcessPool):
        return True
    return type(exc).__name__ in {"KilledWorker", "CommClosedError"}  # distributed's equivalents


def shutdown_now(executor: Executor) -> None:
    """Stop an executor without waiting for running cells (Ctrl-C, or a broken pool): cancel queued cells and
    terminate local worker processes."""
    procs = []
    if isinstance(executor, ProcessPoolExecutor):
        procs = list((getattr(executor, "_processes", None) or {}).values())
    try:
        executor.shutdown(wait=False, cancel_futures=True)
    except Exception:  # noqa: BLE001 - a broken pool may raise while shutting down; we only want it gone
        pass
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)
