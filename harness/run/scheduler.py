"""The scheduler: every render of ``rtbench compare``, ``sweep`` and ``stability`` goes through :class:`Scheduler`.

A verb hands it cells (:class:`~harness.run.cell.CellJob`) and gets one :class:`~harness.run.cell.CellResult` per
cell back through the callback it gave, whatever happened on the way; the scheduler is the one place that
decides what a dead worker, a hung cell or a worker's notice means:

* **tasks** — one cell per task (compare, sweep), or a *group* of cells one worker renders in order
  (stability sends a variant's cases together, so a worker compiles the variant's kernels once). A task is
  ``render_cell(job)`` or ``render_cells(jobs)`` on the executor (:func:`harness.executors.make_executor`:
  the local process pool or Dask), made when the first task is sent and again after it broke;
* **order and concurrency** — tasks are sent in (``priority``, submission) order (compare sends the lecture
  truth's renders first); ``max_in_flight`` caps the tasks sent at once (the sweep: ``--jobs``; None = all,
  the executor queues them). A task's ``before_send()`` runs just before it is sent and may withdraw it (the
  sweep's budget guard cuts a cell there, with the measurements of everything finished before);
* **dead workers** — an executor whose worker died (:func:`harness.executors.is_broken`: ``BrokenProcessPool``,
  Dask's ``KilledWorker``/``CommClosedError``) breaks every task in flight: the executor is shut down and made
  again, and those tasks become *suspects*, re-sent one at a time with nothing else in flight. A single-cell
  task that breaks the executor alone is that cell's ``error`` (:data:`DIED`); a group that does is split into
  its cells, each a suspect, so only the cell that kills the worker is lost. Nothing else is retried: a cell
  that raised in the engine already came back as an ``error`` result (:func:`~harness.run.cell.render_cell`
  never raises), and Dask reschedules a task whose worker vanished by itself;
* **timeouts** — the adapters enforce ``timeout_s`` themselves, with a SIGALRM backstop in the worker
  (``timed out after … s``); the scheduler's watchdog stops a task still running after
  :meth:`Task.watchdog_s` (per cell ``repeat·(timeout_s + 10 s)``, plus 30 s a task): its cells are ``error``
  (``timed out (watchdog: …)``, ``timed_out``), the executor is made again and the other tasks in flight are
  sent again (they were not at fault);
* **progress** — the scheduler's own events go to ``progress(event, **info)``: ``"died"`` (keys, renderers,
  what it does next), ``"timeout"`` (key, renderer, limit_s), and every *notice* a worker sends while it
  renders (:mod:`harness.notices`; ``"compile"`` with ``message``, ``key``, ``renderer``: the reference's
  "compiling kernels" phase) — the executors carry notices from the workers (``executor.notices``, a queue),
  the scheduler reads them between results. :func:`describe` is the one wording of these events for the CLI.

The verbs keep what is theirs: the cache, the files, metrics and verdicts, their own progress events
(records, cells, phases). Results are delivered in the order they finish; a group's in its order.
"""

from __future__ import annotations

import itertools
import queue as queue_mod
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from typing import Any

from harness.run.cell import CellJob, CellResult, render_cell, render_cells

#: the message of a cell whose task broke the executor with nothing else in flight
DIED = "worker process died while rendering (crash or killed); the pool was recreated"
#: watchdog: seconds added per render of a cell to its ``timeout_s`` (start-up, file transfer)
WATCHDOG_PER_RUN_S = 10.0
#: watchdog: seconds added per task (process start, imports)
WATCHDOG_PER_TASK_S = 30.0
#: seconds the scheduler waits for a result before it looks at notices and the watchdog again
POLL_S = 1.0

OnResult = Callable[[CellResult], None]


@dataclass(eq=False)
class Task:
    """Cells sent together to one worker (one cell, or a stability variant's cases); module doc."""

    jobs: tuple[CellJob, ...]
    on_result: OnResult
    before_send: Callable[[], bool] | None = None
    priority: int = 0
    seq: int = 0
    #: set by the scheduler: a suspect re-sent alone after the executor broke
    suspect: bool = field(default=False, repr=False)

    def watchdog_s(self) -> float:
        """How long the task may run before the watchdog stops it (module doc)."""
        return WATCHDOG_PER_TASK_S + sum(
            max(1, j.repeat) * (float(j.settings.get("timeout_s", 600.0)) + WATCHDOG_PER_RUN_S) for j in self.jobs)

    def call(self) -> tuple[Callable[..., Any], Any]:
        """The top-level function and its one argument that the executor runs."""
        return (render_cell, self.jobs[0]) if len(self.jobs) == 1 else (render_cells, list(self.jobs))


def _error(job: CellJob, message: str, timed_out: bool = False) -> CellResult:
    return CellResult(key=job.key, renderer=job.renderer, outcome="error", message=message, timed_out=timed_out)


class Scheduler:
    """Runs cells on an executor (module doc). ``executor`` is a spec for ``factory`` (default
    :func:`harness.executors.make_executor`) or an :class:`~concurrent.futures.Executor` the caller owns (it is
    never shut down here, and cannot be made again: a worker dying in it errors the tasks in flight)."""

    def __init__(self, executor: str | Executor = "local", jobs: int = 1, *,
                 factory: Callable[[str, int], Executor] | None = None,
                 progress: Callable[..., None] | None = None, max_in_flight: int | None = None):
        self.spec = executor if isinstance(executor, str) else ""
        self.given = None if isinstance(executor, str) else executor
        self.jobs = max(1, int(jobs))
        self.factory = factory
        self.progress = progress or (lambda *a, **k: None)
        self.max_in_flight = max_in_flight
        self.executor: Executor | None = self.given
        self.queue: list[Task] = []
        self.suspects: list[Task] = []
        self.pending: dict[Future[Any], Task] = {}
        self.running_since: dict[Future[Any], float] = {}
        self.sent = 0
        self._seq = itertools.count()

    # -- the caller's side ----------------------------------------------------------------------------------
    def submit(self, jobs: CellJob | Sequence[CellJob], on_result: OnResult, *,
               before_send: Callable[[], bool] | None = None, priority: int = 0) -> Task:
        """Queue one cell or a group of cells; ``on_result`` gets one result per cell (module doc)."""
        group = (jobs,) if isinstance(jobs, CellJob) else tuple(jobs)
        if not group:
            raise ValueError("a task needs at least one cell")
        task = Task(group, on_result, before_send, priority, next(self._seq))
        self.queue.append(task)
        return task

    @property
    def busy(self) -> bool:
        """True while a task is queued, in flight or waiting to be re-sent."""
        return bool(self.queue or self.pending or self.suspects)

    def run(self) -> None:
        """Send and collect until nothing is left (callbacks may submit more meanwhile)."""
        while self.busy:
            self.pump()
            self.step()

    def pump(self) -> None:
        """Send what may be sent now: one suspect alone, else queued tasks up to ``max_in_flight``."""
        if self.suspects:
            if not self.pending:
                self._send(self.suspects.pop(0))
            return
        self.queue.sort(key=lambda t: (t.priority, t.seq))
        while self.queue and (self.max_in_flight is None or len(self.pending) < self.max_in_flight):
            task = self.queue.pop(0)
            if task.before_send is not None:
                if not task.before_send():
                    continue
                task.before_send = None  # admitted once: a task sent again is not judged again
            if not self._send(task):
                return

    def step(self, timeout: float = POLL_S) -> None:
        """Wait up to ``timeout`` s for results; deliver them, relay notices, watch for dead or hung workers."""
        from harness.executors import is_broken

        done: set[Future[Any]] = set()
        if self.pending:
            done, _ = wait(list(self.pending), timeout=timeout, return_when=FIRST_COMPLETED)
        self._relay_notices()
        now = time.perf_counter()
        for f in self.pending:
            if f not in self.running_since and f.running():
                self.running_since[f] = now
        broken: list[Task] = []
        for f in done:
            task = self.pending.pop(f)
            self.running_since.pop(f, None)
            try:
                out = f.result()
            except BaseException as exc:  # noqa: BLE001 - every outcome of a task becomes its cells' results
                if is_broken(exc) or isinstance(exc, Exception) and "terminated abruptly" in str(exc):
                    broken.append(task)
                    continue
                self._fail(task, f"executor error: {type(exc).__name__}: {exc}")
                continue
            self._deliver(task, out)
        self._relay_notices()
        overdue = [f for f, t0 in self.running_since.items() if now - t0 > self.pending[f].watchdog_s()]
        if broken or overdue:
            self._recover(broken, overdue)

    def close(self) -> None:
        """Shut the executor down: at once when tasks are still in flight (Ctrl-C, an error), else cleanly."""
        from harness.executors import shutdown_now

        self._relay_notices()  # the last ones (Dask events travel apart from the results)
        ex, self.executor = self.executor, None
        if ex is None or ex is self.given:
            return
        if self.pending:
            shutdown_now(ex)
        else:
            ex.shutdown(wait=True)
        self.pending.clear()
        self.running_since.clear()

    def __enter__(self) -> Scheduler:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- inside -----------------------------------------------------------------------------------------------
    def _executor(self) -> Executor:
        if self.executor is None:
            from harness.executors import make_executor

            self.executor = (self.factory or make_executor)(self.spec, self.jobs)
        return self.executor

    def _send(self, task: Task) -> bool:
        """Send ``task``; False when the executor turned out broken (a worker died since the last step): the
        task goes back to the front, and the broken futures in flight say what happened at the next step."""
        from harness.executors import is_broken, shutdown_now

        fn, arg = task.call()
        try:
            future = self._executor().submit(fn, arg)
        except Exception as exc:
            if not is_broken(exc):
                raise
            if self.given is not None:
                self._fail(task, DIED)
                return False
            (self.suspects if task.suspect else self.queue).insert(0, task)
            if not self.pending:  # nothing in flight will report it: make the executor again now
                shutdown_now(self.executor)  # type: ignore[arg-type]
                self.executor = None
            return False
        self.pending[future] = task
        self.sent += 1
        return True

    def _deliver(self, task: Task, out: Any) -> None:
        results = out if isinstance(out, list) else [out]
        by_key = {r.key: r for r in results if isinstance(r, CellResult)}
        for job in task.jobs:
            r = by_key.get(job.key)
            task.on_result(r if r is not None else _error(job, "the worker returned no result for this cell"))

    def _fail(self, task: Task, message: str, timed_out: bool = False) -> None:
        for job in task.jobs:
            task.on_result(_error(job, message, timed_out))

    def _relay_notices(self) -> None:
        notices = getattr(self.executor, "notices", None)
        while notices is not None:
            try:
                rec = notices.get_nowait()
            except (queue_mod.Empty, OSError, EOFError, ValueError):
                return
            if isinstance(rec, dict) and rec.get("kind"):
                self.progress(str(rec["kind"]), message=str(rec.get("message", "")), key=rec.get("key", ""),
                              renderer=rec.get("renderer", ""))

    def _recover(self, broken: list[Task], overdue: list[Future[Any]]) -> None:
        """The executor lost a worker or a task hangs: decide per task (module doc), then make a new executor."""
        from harness.executors import shutdown_now

        alone = len(broken) + len(self.pending) == 1 and not overdue
        victims = [t for f, t in self.pending.items() if f not in overdue]
        for f in overdue:
            task = self.pending[f]
            limit = task.watchdog_s()
            for job in task.jobs:
                self.progress("timeout", key=job.key, renderer=job.renderer, limit_s=limit)
            self._fail(task, f"timed out (watchdog: no result after {limit:.0f} s)", timed_out=True)
        if self.executor is not None and self.executor is not self.given:
            shutdown_now(self.executor)
        self.executor = self.given
        self.pending.clear()
        self.running_since.clear()
        if self.given is not None and broken:  # the caller's executor cannot be made again
            for task in broken + victims:
                self._fail(task, DIED)
            return
        if alone and broken:
            task = broken[0]
            if len(task.jobs) > 1:
                self._died(task.jobs, "re-sending each of its cells alone")
                self.suspects[:0] = [Task((j,), task.on_result, None, task.priority, task.seq, True)
                                     for j in task.jobs]
            else:
                self._died(task.jobs, "that cell is an error")
                self._fail(task, DIED)
        elif overdue:
            self.queue[:0] = victims + broken
        else:
            self._died([j for t in broken + victims for j in t.jobs],
                       "re-sending the tasks in flight one at a time")
            for t in broken + victims:
                t.suspect = True
            self.suspects.extend(broken + victims)

    def _died(self, jobs: Sequence[CellJob], action: str) -> None:
        self.progress("died", keys=[j.key for j in jobs], renderers=sorted({j.renderer for j in jobs}),
                      cells=len(jobs), action=action)


def describe(event: str, info: dict[str, Any]) -> str | None:
    """The CLI's line for a scheduler event (module doc), or None for an event that is not the scheduler's
    (or a ``compile`` notice still in progress: those update the progress bar, :func:`phase`)."""
    if event == "died":
        return (f"a worker died with {info.get('cells', 0)} cell(s) in flight "
                f"({', '.join(info.get('renderers') or [])}): {info.get('action', '')}")
    if event == "timeout":
        return (f"{info.get('renderer', '')}: no result after {float(info.get('limit_s', 0)):.0f} s "
                "(watchdog); the cell is an error, the pool was recreated")
    if event == "compile" and str(info.get("message", "")).startswith("compiled "):
        return str(info["message"])
    return None


def phase(event: str, info: dict[str, Any]) -> str | None:
    """The progress bar's description while a scheduler event is the current phase (a worker compiling)."""
    if event == "compile":
        return str(info.get("message", ""))
    return None


__all__ = ["DIED", "Scheduler", "Task", "describe", "phase"]
