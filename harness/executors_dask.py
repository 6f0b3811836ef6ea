"""The Dask executor: suite cells as tasks on an existing Dask ``distributed`` cluster (``dask://HOST:PORT``).

:func:`make_dask_executor` connects a :class:`distributed.Client` to the scheduler and returns a
:class:`DaskExecutor`, a standard :class:`concurrent.futures.Executor`, so the compare suite, the sweep and the
stability runner use it exactly like the local process pool (through
:func:`harness.executors.make_executor`):

* **one task per submit** — ``submit(fn, *args)`` becomes one Dask task (``retries`` = :data:`RETRIES` for a
  task that raises; a task whose worker dies is rescheduled on another worker by the scheduler itself, up to
  ``distributed.scheduler.allowed-failures`` times, then ``KilledWorker``). Task keys are unique per submit
  (``<fn>-<cell key prefix>-<random>``): de-duplication is the client's job, by cell key;
* **no shared filesystem** — arguments and results travel through Dask (pickle): the suite's ``CellJob``
  carries the scene TOML text and settings, its ``CellResult`` the image, timings and engine inputs;
* **meshes once per worker** — a job with ``meshes`` (the suite's ``CellJob``: {digest: bytes},
  :mod:`harness.scene.mesh_store`) is sent without them; each distinct mesh is scattered once (``client.scatter``,
  kept by digest for the executor's life) and the task gets the futures (keyword :data:`MESHES_KWARG`), so Dask
  moves each mesh to a worker once and :func:`run_tagged` installs it in the worker's mesh store;
* **notices** — inside :func:`run_tagged` a worker's :mod:`harness.notices` (the reference's "compiling
  kernels" lines) are logged as Dask events on :data:`NOTICE_TOPIC`; the executor subscribes to it and puts
  them in ``DaskExecutor.notices``, where the scheduler (:mod:`harness.run.scheduler`) reads them;
* **host tagging** — the task runs inside :func:`run_tagged`, which fills the result's empty ``host`` with
  ``socket.gethostname()`` of the worker and its empty ``worker`` with the Dask worker address
  (``tcp://10.0.0.7:40123``), for a result object with those attributes or a dict with those keys. Timing
  figures from different workers are therefore never mixed in one comparison;
* **clear errors** — a scheduler that does not answer within :data:`CONNECT_TIMEOUT_S` (:func:`probe_scheduler`
  bounds the Dask handshake too: a silent non-Dask service on the port is not a hang), a cluster with no
  worker after :data:`WORKER_WAIT_S` (``RTBENCH_DASK_WORKER_WAIT_S``), or a worker that cannot import rtbench
  raise :class:`~harness.executors.ExecutorSpecError` (the CLI prints it and exits 2);
* **lost scheduler** — a future that Dask reports ``cancelled``/``lost`` without our asking fails with
  ``CommClosedError``, which :func:`harness.executors.is_broken` treats as a broken executor.

:func:`make_dask_executor` ignores ``jobs``: concurrency is the cluster's (its workers' thread count; a verb may
still cap its cells in flight, as the sweep does with ``--jobs``). Start workers with ``--nthreads 1`` (one
cell per worker process; the engines use the cores themselves).
"""

from __future__ import annotations

import os
import queue
import socket
import threading
import uuid
from collections.abc import Callable
from concurrent.futures import Executor, Future, InvalidStateError
from typing import Any

from harness.executors import EXECUTOR_SPECS, ExecutorSpecError

#: seconds to wait for the scheduler's answer when connecting
CONNECT_TIMEOUT_S = 5.0
#: seconds to wait for the first worker when the scheduler has none (override: RTBENCH_DASK_WORKER_WAIT_S)
WORKER_WAIT_S = 30.0
#: Dask task retries for a task that raises (a worker lost mid-task is rescheduled by the scheduler anyway)
RETRIES = 2
#: the Dask event topic the workers' notices (harness.notices) travel on to the client
NOTICE_TOPIC = "rtbench-notices"

PREFIX = "dask://"
#: the keyword argument of :func:`run_tagged` carrying a job's meshes as scattered data (module doc)
MESHES_KWARG = "_rtbench_meshes"


# ---------------------------------------------------------------------------------------------------------
# Specs


def scheduler_address(spec: str) -> str:
    """``"dask://HOST:PORT"`` or ``"HOST:PORT"`` → ``"tcp://HOST:PORT"``; ``ExecutorSpecError`` when malformed.

    ``dask://tls://HOST:PORT`` (any explicit Dask protocol) is passed through unchanged."""
    addr = spec[len(PREFIX):] if spec.startswith(PREFIX) else spec
    shown = PREFIX + addr
    if "://" in addr:
        proto, _, rest = addr.partition("://")
        if not proto or not rest:
            raise ExecutorSpecError(f"{shown}: expected dask://HOST:PORT")
        return addr
    host, sep, port = addr.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host  # [::1]:8786
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ExecutorSpecError(f"{shown}: expected dask://HOST:PORT (e.g. dask://127.0.0.1:8786, the address "
                                "`dask scheduler` prints)")
    return f"tcp://[{host}]:{port}" if ":" in host else f"tcp://{host}:{port}"


def check_executor_spec(spec: str) -> str | None:
    """A usage-error message for a malformed ``--executor`` value (without connecting), or None when valid."""
    if spec == "local":
        return None
    if not spec.startswith(PREFIX):
        return f"unknown executor {spec!r}; expected one of: {', '.join(EXECUTOR_SPECS)}"
    try:
        scheduler_address(spec)
    except ExecutorSpecError as exc:
        return str(exc)
    return None


# ---------------------------------------------------------------------------------------------------------
# Worker side


def worker_identity() -> dict[str, str]:
    """``{"host", "worker", "name"}`` of the process this runs in (``worker``/``name`` empty outside Dask)."""
    ident = {"host": socket.gethostname(), "worker": "", "name": ""}
    try:
        from distributed import get_worker

        w = get_worker()
    except (ImportError, ValueError):  # not inside a Dask worker
        return ident
    ident["worker"] = str(w.address)
    ident["name"] = str(w.name)
    return ident


def worker_info() -> dict[str, Any]:
    """What :func:`make_dask_executor` asks every worker at connect time (also proves rtbench imports)."""
    import platform
    import sys

    from harness.version import version

    return {**worker_identity(), "rtbench_version": version(),
            "python": sys.version.split()[0], "platform": platform.platform(), "pid": os.getpid(),
            "cpus": os.cpu_count()}


def _tag(result: Any, ident: dict[str, str]) -> None:
    for name in ("host", "worker"):
        if isinstance(result, dict):
            if name in result and not result[name]:
                result[name] = ident[name]
        elif hasattr(result, name) and not getattr(result, name):
            try:
                setattr(result, name, ident[name])
            except (AttributeError, TypeError):  # a frozen/slotted result: leave it as it is
                pass


def _worker_notice_sink() -> Callable[[dict[str, Any]], None] | None:
    """A :mod:`harness.notices` sink that logs each notice as a Dask event (:data:`NOTICE_TOPIC`), or None
    outside a Dask worker."""
    try:
        from distributed import get_worker

        w = get_worker()
    except (ImportError, ValueError):
        return None
    return lambda record: w.log_event(NOTICE_TOPIC, record)


def run_tagged(fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Any:
    """Run ``fn(*args, **kwargs)`` on a worker and tag its result (or each result of a list) with the worker's
    host and address, after installing the meshes Dask delivered in :data:`MESHES_KWARG`; the notices it emits
    meanwhile go to the client (:data:`NOTICE_TOPIC`)."""
    from harness import notices

    meshes = kwargs.pop(MESHES_KWARG, None)
    if meshes:
        from harness.scene import mesh_store

        mesh_store.install(meshes)
    sink = _worker_notice_sink()
    old = notices.install(sink) if sink is not None else None
    try:
        result = fn(*args, **kwargs)
    finally:
        if sink is not None:
            notices.install(old)
    ident = worker_identity()
    for item in result if isinstance(result, list) else [result]:
        _tag(item, ident)
    return result


# ---------------------------------------------------------------------------------------------------------
# Client side


class DaskExecutor(Executor):
    """A :class:`concurrent.futures.Executor` over a connected :class:`distributed.Client` (module doc).

    ``submitted`` counts the tasks sent to the scheduler (a warm rerun of a cached suite sends none);
    ``workers`` is what each worker reported at connect time (address → :func:`worker_info`)."""

    def __init__(self, client: Any, spec: str, retries: int = RETRIES,
                 workers: dict[str, dict[str, Any]] | None = None):
        self.client = client
        self.spec = spec
        self.retries = retries
        self.workers = dict(workers or {})
        self.submitted = 0
        self._inflight: dict[Future[Any], Any] = {}
        self._cancelling = False
        self._lock = threading.Lock()
        self._shutdown = False
        self._meshes: dict[str, Any] = {}  # digest → the scattered mesh's Dask future
        #: the workers' notices (harness.notices dicts), read by harness.run.scheduler
        self.notices: queue.Queue[dict[str, Any]] = queue.Queue()
        try:
            client.subscribe_topic(NOTICE_TOPIC, self._on_notice)
        except Exception:  # noqa: BLE001 - a client without events (a test double): no notices, cells still run
            pass

    def _on_notice(self, event: Any) -> None:
        """A worker's notice arrived (``(timestamp, record)``, on the client's event loop)."""
        record = event[1] if isinstance(event, tuple) and len(event) == 2 else event
        if isinstance(record, dict):
            self.notices.put(record)

    def __repr__(self) -> str:
        return f"DaskExecutor({self.spec!r}, workers={len(self.workers)}, submitted={self.submitted})"

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        """One Dask task ``run_tagged(fn, *args, **kwargs)``; its result or exception arrives in the Future."""
        with self._lock:
            if self._shutdown:
                raise RuntimeError("cannot schedule new futures after shutdown")
            meshes = getattr(args[0], "meshes", None) if args else None
            if meshes:  # each mesh travels once per worker, as scattered data (module doc)
                import dataclasses

                for digest, blob in meshes.items():
                    if digest not in self._meshes:
                        self._meshes[digest] = self.client.scatter(blob, hash=False)
                args = (dataclasses.replace(args[0], meshes={}), *args[1:])
                kwargs = {**kwargs, MESHES_KWARG: {d: self._meshes[d] for d in meshes}}
            cell = getattr(args[0], "key", None) if args else None
            label = f"{getattr(fn, '__name__', 'task')}-{str(cell)[:16] + '-' if isinstance(cell, str) else ''}"
            dfut = self.client.submit(run_tagged, fn, *args, key=label + uuid.uuid4().hex[:12], pure=False,
                                      retries=self.retries, **kwargs)
            cff: Future[Any] = Future()
            self._inflight[cff] = dfut
            self.submitted += 1
        cff.add_done_callback(self._on_cf_done)
        dfut.add_done_callback(lambda d, c=cff: self._relay(d, c))
        return cff

    def _on_cf_done(self, cff: Future[Any]) -> None:
        """The caller cancelled the Future: cancel the Dask task too."""
        dfut = self._inflight.pop(cff, None)
        if cff.cancelled() and dfut is not None and not self._shutdown:
            try:
                dfut.cancel()
            except Exception:  # noqa: BLE001 - the client may be closing; the task is abandoned either way
                pass

    def _relay(self, dfut: Any, cff: Future[Any]) -> None:
        """Copy a finished Dask future's outcome into the concurrent.futures Future (a Dask callback thread)."""
        if cff.done():
            return
        try:
            status = dfut.status
            if status == "finished":
                cff.set_result(dfut.result())
            elif status in ("cancelled", "lost"):
                if self._cancelling:
                    if cff.cancel():
                        cff.set_running_or_notify_cancel()
                else:
                    from distributed.comm.core import CommClosedError

                    cff.set_exception(CommClosedError(f"{self.spec}: the task was {status} by the Dask "
                                                      "scheduler (scheduler restarted or connection lost)"))
            else:
                cff.set_exception(dfut.exception())
        except InvalidStateError:  # cancelled by the caller in the meantime
            pass
        except BaseException as exc:  # noqa: BLE001 - fetching the result failed (e.g. the client closed)
            try:
                cff.set_exception(exc)
            except InvalidStateError:
                pass

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Close the client; ``wait`` first waits for every task in flight, ``cancel_futures`` cancels them."""
        with self._lock:
            if self._shutdown:
                return
            self._shutdown = True
            pending = dict(self._inflight)
        try:
            if cancel_futures or not wait:
                self._cancelling = True
                for cff, dfut in pending.items():
                    if cff.cancel():
                        cff.set_running_or_notify_cancel()  # wakes concurrent.futures.wait()
                    try:
                        dfut.cancel()
                    except Exception:  # noqa: BLE001 - the scheduler may be gone already
                        pass
            elif wait:
                from concurrent.futures import wait as cf_wait

                cf_wait(list(pending))
        finally:
            try:
                self.client.close(timeout=CONNECT_TIMEOUT_S)
            except Exception:  # noqa: BLE001 - closing a client whose scheduler is gone must not raise
                pass


def probe_scheduler(address: str, timeout: float = CONNECT_TIMEOUT_S) -> dict[str, Any]:
    """Ask the Dask scheduler at ``address`` (``tcp://HOST:PORT``) who it is, within ``timeout`` s overall.

    Returns its ``identity`` reply; raises ``TimeoutError``/``OSError`` when nothing answers in time (also a
    non-Dask service that accepts the connection and never completes Dask's handshake, where
    ``distributed.Client(timeout=…)`` alone would wait forever) and ``ValueError`` for a non-scheduler."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor
    from concurrent.futures import TimeoutError as FutureTimeout

    from distributed.comm import connect

    async def ask() -> Any:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    pool = ThreadPoolExecutor(1, thread_name_prefix="rtbench-dask-probe")  # own event loop, any caller
    try:
        reply = pool.submit(asyncio.run, ask()).result(timeout=2 * timeout + 1)
    except FutureTimeout:
        raise TimeoutError("connect or Dask handshake timed out") from None
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise ValueError(f"the service there is not a Dask scheduler (it answered {str(reply)[:80]!r})")
    return reply


def _worker_wait_s() -> float:
    try:
        return max(0.0, float(os.environ.get("RTBENCH_DASK_WORKER_WAIT_S", WORKER_WAIT_S)))
    except ValueError:
        return WORKER_WAIT_S


def make_dask_executor(spec: str, jobs: int = 1, *, connect_timeout: float = CONNECT_TIMEOUT_S,
                       worker_wait: float | None = None, retries: int = RETRIES) -> DaskExecutor:
    """Connect to the Dask scheduler of ``spec`` (``dask://HOST:PORT`` or ``HOST:PORT``) and check its workers.

    Raises :class:`ExecutorSpecError` with a one-line message for a malformed spec, a scheduler that does
    not answer within ``connect_timeout`` s, no worker within ``worker_wait`` s, or a worker that cannot run
    rtbench. ``jobs`` is accepted for the common executor signature; the cluster sets the concurrency."""
    del jobs
    shown = spec if spec.startswith(PREFIX) else PREFIX + spec
    address = scheduler_address(spec)
    try:
        from distributed import Client
    except ImportError as exc:
        raise ExecutorSpecError(f"{shown}: the Dask executor needs the 'distributed' package "
                                f"(pip install 'dask[distributed]'): {exc}") from None
    try:
        probe_scheduler(address, connect_timeout)
        client = Client(address, timeout=f"{connect_timeout}s", set_as_default=False, name="rtbench")
    except (OSError, TimeoutError) as exc:
        raise ExecutorSpecError(f"{shown}: no Dask scheduler answered within {connect_timeout:g} s "
                                f"({exc})") from None
    except Exception as exc:  # noqa: BLE001 - e.g. a non-Dask service on that port: still a usage error
        raise ExecutorSpecError(f"{shown}: could not connect to a Dask scheduler: "
                                f"{type(exc).__name__}: {exc}") from None
    try:
        wait_s = _worker_wait_s() if worker_wait is None else worker_wait
        if not client.scheduler_info(n_workers=-1).get("workers"):
            try:
                client.wait_for_workers(1, timeout=wait_s)
            except (OSError, TimeoutError):
                raise ExecutorSpecError(f"{shown}: the Dask scheduler has no workers (waited {wait_s:g} s); "
                                        f"start some with `dask worker {address} --nthreads 1`") from None
        try:
            infos = client.run(worker_info)
        except Exception as exc:  # noqa: BLE001 - a worker without rtbench fails to unpickle worker_info
            raise ExecutorSpecError(f"{shown}: a Dask worker cannot run rtbench ({type(exc).__name__}: {exc}); "
                                    "every worker needs the same rtbench installed (run `rtbench doctor` "
                                    "on it)") from None
        from harness.version import version

        mine = version()
        odd = {a: i.get("rtbench_version") for a, i in infos.items() if i.get("rtbench_version") != mine}
        if odd:
            addr, ver = next(iter(odd.items()))
            raise ExecutorSpecError(f"{shown}: worker {addr} runs rtbench {ver}, this client {mine}; "
                                    "install the same rtbench on every worker")
        from harness import engines

        plugin = engines.worker_plugin()  # command engines: their declarations travel to every worker
        if plugin is not None:
            client.register_plugin(plugin)
    except BaseException:
        client.close(timeout=connect_timeout)
        raise
    return DaskExecutor(client, shown, retries=retries, workers=infos)


__all__ = ["CONNECT_TIMEOUT_S", "RETRIES", "WORKER_WAIT_S", "DaskExecutor", "check_executor_spec",
           "make_dask_executor", "probe_scheduler", "run_tagged", "scheduler_address", "worker_identity",
           "worker_info"]
