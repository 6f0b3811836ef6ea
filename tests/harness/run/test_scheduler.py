"""The one scheduler on a real local process pool (spawned workers, fake engines from tests/harness/fake_adapters.py):
a worker that dies alone is that cell's error and nothing else's, a dead worker's company is re-sent and
finishes, a group is split so only the killing cell is lost, the watchdog stops a cell its worker cannot stop
and names the timeout, worker notices arrive as progress events, and a caller-owned executor is never made
again."""

from __future__ import annotations

import sys
import time
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(HERE.parent))  # fake_adapters (spawned workers inherit sys.path)

from harness.run import scheduler as sched  # noqa: E402
from harness.run.cell import CellJob, CellResult  # noqa: E402
from harness.run.scheduler import DIED, Scheduler, describe, phase  # noqa: E402
from harness.scene import load_scene  # noqa: E402

F = "fake_adapters:"
SCENE = load_scene(ROOT / "scenes" / "hard-shadows.toml").with_camera(width=8, height=6)


def job(name: str, adapter: str, timeout_s: float = 30.0, scene: Any = SCENE) -> CellJob:
    return CellJob(key=name, scene_toml=scene.to_toml(), scene_label=name, renderer="povray",
                   settings={"threads": 1, "timeout_s": timeout_s}, repeat=1, adapter=F + adapter)


def run(jobs: list[CellJob | list[CellJob]], workers: int = 2, **kw: Any) -> tuple[dict[str, CellResult],
                                                                                 list[tuple[str, dict]]]:
    results: dict[str, CellResult] = {}
    events: list[tuple[str, dict]] = []

    def on_result(r: CellResult) -> None:
        assert r.key not in results, f"{r.key} delivered twice"
        results[r.key] = r

    with Scheduler("local", workers, progress=lambda e, **i: events.append((e, i)), **kw) as s:
        for j in jobs:
            s.submit(j, on_result)
        s.run()
    return results, events


@pytest.mark.parametrize("killer", ["FakeCrash", "FakeKill"])
def test_a_dead_worker_costs_only_its_own_cell(killer: str) -> None:
    """os._exit and SIGKILL alike: the killer is an error saying the worker died; the cells that were in flight
    with it (the pool broke under them too) are re-sent and pass."""
    res, events = run([job("ok-1", "FakeExact"), job("killer", killer), job("ok-2", "FakeExact"),
                       job("ok-3", "FakeExact")])
    assert set(res) == {"ok-1", "killer", "ok-2", "ok-3"}
    assert res["killer"].outcome == "error" and res["killer"].message == DIED
    assert all(res[k].outcome == "ok" and res[k].image.shape == (6, 8, 3) for k in ("ok-1", "ok-2", "ok-3"))
    died = [i for e, i in events if e == "died"]
    assert died and died[-1]["keys"] == ["killer"] and died[-1]["action"] == "that cell is an error"
    assert "a worker died" in describe("died", died[-1])


def test_a_group_that_kills_its_worker_is_split_so_only_the_killing_cell_is_lost(monkeypatch) -> None:
    """Stability sends a variant's cases as one task: when one case kills the worker, the scheduler re-sends the
    group's cells one at a time; the others render, only that case is an error."""
    monkeypatch.setenv("RTBENCH_TEST_CRASH_ON", "second")
    monkeypatch.setenv("RTBENCH_TEST_CRASH_HOW", "kill")
    group = [job(n, "FakeCrashOn", scene=_named(n)) for n in ("first", "second", "third")]
    res, events = run([group], workers=1)
    assert [res[k].outcome for k in ("first", "second", "third")] == ["ok", "error", "ok"]
    assert res["second"].message == DIED
    actions = [i["action"] for e, i in events if e == "died"]
    assert actions == ["re-sending each of its cells alone", "that cell is an error"]


def _named(name: str) -> Any:
    from dataclasses import replace

    return replace(SCENE, name=name)


def test_the_watchdog_stops_a_cell_its_worker_cannot_and_names_the_timeout(monkeypatch) -> None:
    """A render that blocks SIGALRM (a hung C call) is stopped by the client's watchdog: an error cell naming the
    timeout, ``timed_out`` set; the cell in flight beside it is re-sent and finishes."""
    monkeypatch.setattr(sched, "WATCHDOG_PER_TASK_S", 1.0)
    monkeypatch.setattr(sched, "WATCHDOG_PER_RUN_S", 0.0)
    t0 = time.perf_counter()
    res, events = run([job("hang", "FakeHang", timeout_s=1.0), job("ok", "FakeExact", timeout_s=30.0)])
    assert time.perf_counter() - t0 < 60
    assert res["hang"].outcome == "error" and res["hang"].timed_out
    assert "timed out (watchdog: no result after 2 s)" == res["hang"].message
    assert res["ok"].outcome == "ok"
    timeouts = [i for e, i in events if e == "timeout"]
    assert [t["key"] for t in timeouts] == ["hang"] and "watchdog" in describe("timeout", timeouts[0])


def test_worker_notices_arrive_as_progress_events() -> None:
    """The reference's "compiling kernels" lines travel from the worker to the client (the pool's notice queue):
    a ``compile`` event naming the cell and its renderer, a phase for the progress bar, the last one a line."""
    res, events = run([job("cell", "FakeCompiling")], workers=1)
    assert res["cell"].outcome == "ok"
    compiles = [i for e, i in events if e == "compile"]
    assert [c["message"] for c in compiles] == ["compiling the fake kernels (first run on this machine)",
                                                "compiled the fake kernels in 0.2 s"]
    assert all(c["key"] == "cell" and c["renderer"] == "povray" for c in compiles)
    assert phase("compile", compiles[0]) == compiles[0]["message"] and describe("compile", compiles[0]) is None
    assert describe("compile", compiles[1]) == "compiled the fake kernels in 0.2 s"


def test_order_limit_and_before_send() -> None:
    """Tasks go in (priority, submission) order, at most ``max_in_flight`` at once; ``before_send`` may withdraw
    one (the sweep's budget cut) — it then gets no result."""
    sent: list[str] = []

    class Recording(Executor):
        def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
            sent.append(args[0].key)
            f: Future = Future()
            f.set_result(fn(*args, **kwargs))
            return f

    got: list[str] = []
    s = Scheduler(Recording(), max_in_flight=1)
    s.submit(job("late", "FakeExact"), lambda r: got.append(r.key), priority=1)
    s.submit(job("cut", "FakeExact"), lambda r: got.append(r.key), before_send=lambda: False)
    s.submit(job("first", "FakeExact"), lambda r: got.append(r.key))
    s.run()
    assert sent == ["first", "late"] and got == ["first", "late"]


def test_a_caller_owned_executor_that_breaks_errors_its_cells() -> None:
    """An executor the caller passed in cannot be made again: a broken one errors the tasks in flight."""
    from concurrent.futures.process import BrokenProcessPool

    class Broken(Executor):
        def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
            f: Future = Future()
            f.set_exception(BrokenProcessPool("gone"))
            return f

    got: dict[str, CellResult] = {}
    s = Scheduler(Broken())
    s.submit([job("a", "FakeExact"), job("b", "FakeExact")], lambda r: got.__setitem__(r.key, r))
    s.run()
    assert {k: (r.outcome, r.message) for k, r in got.items()} == {"a": ("error", DIED), "b": ("error", DIED)}
