"""The Dask executor on a real loopback cluster: a compare run equals a local run (bit-identical POV-Ray
images), a warm rerun sends no task, records name their worker, a worker killed mid-run loses no cell and
counts none twice, and a scheduler that does not answer is a clear error within seconds (API and CLI).

Two clusters: an in-process ``LocalCluster`` (2 worker processes × 1 thread, 127.0.0.1, no dashboard) and,
for the kill test and the CLI, ``dask scheduler`` + 2 ``dask worker`` subprocesses (the README's commands).
Renders are 32×24; POV-Ray stands in for the reference column where real images are compared (both columns
are then POV-Ray, so the pair passes and no diagnosis renders are queued).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

distributed = pytest.importorskip("distributed")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))  # fake_adapters, dask_fakes (spawned Dask workers inherit sys.path)

from harness.executors import ExecutorSpecError, make_executor  # noqa: E402
from harness.executors_dask import (  # noqa: E402
    DaskExecutor,
    check_executor_spec,
    make_dask_executor,
    run_tagged,
    scheduler_address,
)
from harness.images import read_image  # noqa: E402
from harness.report.model import normalize, records_by_host  # noqa: E402
from harness.suite import CellResult, Suite, SuiteOptions  # noqa: E402

DASK = Path(sys.executable).with_name("dask")
SCENES = [ROOT / "scenes" / f"{n}.toml" for n in ("hard-shadows", "attenuation", "coloured-lights")]
POVRAY_AS_REFERENCE = {"reference": "harness.engines.povray.adapter:PovRayAdapter"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _spec(address: str) -> str:
    return "dask://" + address.removeprefix("tcp://")


@dataclass
class Counting:
    """An executor factory that remembers every executor it made (to count submitted tasks)."""

    made: list[Any]

    def __call__(self, spec: str, jobs: int) -> Any:
        ex = make_executor(spec, jobs)
        self.made.append(ex)
        return ex

    @property
    def submitted(self) -> int:
        return sum(getattr(e, "submitted", 0) for e in self.made)


def _run(outdir: Path, executor: str, factory: Any = None, scenes: list[Path] = SCENES,
         adapters: dict[str, str] | None = None, **kw: Any) -> dict[str, Any]:
    opts = SuiteOptions(outdir=outdir, renderers=["reference", "povray"], repeat=1, jobs=2, size_scale=0.1,
                        timeout_s=60.0, executor=executor, executor_factory=factory,
                        adapters=POVRAY_AS_REFERENCE if adapters is None else adapters, **kw)
    return Suite(opts).run(scenes)


def _by_cell(doc: dict[str, Any]) -> dict[tuple[str, str], dict[str, Any]]:
    cells = [(r["scene"], r["renderer"]) for r in doc["records"]]
    assert len(cells) == len(set(cells)), f"a cell appears twice: {cells}"
    return {(r["scene"], r["renderer"]): r for r in doc["records"]}


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """An in-process LocalCluster: 2 worker processes with 1 thread each on 127.0.0.1, no dashboard."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, protocol="tcp") as c:
        yield c


@pytest.fixture(scope="module")
def cli_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """``dask scheduler`` + 2 ``dask worker`` subprocesses on 127.0.0.1 (as the README starts them; without
    nannies, so a killed worker stays dead and its tasks must move to the other one)."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    log = tmp_path_factory.mktemp("dask-logs")
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                              stderr=open(log / "scheduler.log", "w"))]  # noqa: SIM115
    try:
        for i in range(2):
            procs.append(subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--host",
                                           "127.0.0.1", "--no-dashboard", "--no-nanny", "--name", f"w{i}"], env=env,
                                          stdout=subprocess.DEVNULL,
                                          stderr=open(log / f"worker{i}.log", "w")))  # noqa: SIM115
        client = distributed.Client(address, timeout="30s", set_as_default=False)
        client.wait_for_workers(2, timeout=60)
        yield {"address": address, "client": client, "env": env}
        client.shutdown()  # scheduler, nannies and workers exit together (faster than one SIGTERM each)
    finally:
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)


# ---------------------------------------------------------------------------------------------------------
# Spec parsing and tagging (no cluster)


def test_spec_parsing() -> None:
    assert scheduler_address("dask://127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    assert scheduler_address("dask://node-7.lab:8786") == "tcp://node-7.lab:8786"
    assert scheduler_address("dask://[::1]:8786") == "tcp://[::1]:8786"
    assert scheduler_address("dask://tls://node-7:8786") == "tls://node-7:8786"
    for bad in ("dask://nohost", "dask://host:port", "dask://:8786", "dask://h:0", "dask://h:70000"):
        assert check_executor_spec(bad), bad
        with pytest.raises(ExecutorSpecError, match="expected dask://HOST:PORT"):
            make_executor(bad, 1)
    assert check_executor_spec("local") is None and check_executor_spec("dask://h:1") is None
    assert "unknown executor" in (check_executor_spec("carrier-pigeon") or "")


def test_run_tagged_fills_host_and_leaves_worker_empty_outside_dask() -> None:
    r = run_tagged(lambda: CellResult(key="k", renderer="r", outcome="ok"))
    assert r.host == socket.gethostname() and r.worker == ""
    d = run_tagged(lambda: {"host": "", "worker": None, "other": 1})
    assert d == {"host": socket.gethostname(), "worker": "", "other": 1}
    assert run_tagged(lambda x: x * 2, 21) == 42  # results without the fields pass through untouched


def test_duplicate_result_is_counted_once(tmp_path: Path) -> None:
    """The client de-duplicates by cell key: a result delivered twice is stored and counted once."""
    suite = Suite(SuiteOptions(outdir=tmp_path, renderers=["reference"], repeat=1))
    from harness.scene import load_scene

    seen: list[Any] = []
    key = suite.request(load_scene(SCENES[0]), "reference", seen.append)
    img = np.zeros((240, 320, 3), np.float32)
    for _ in range(2):
        suite._finished(CellResult(key=key, renderer="reference", outcome="ok", image=img, host="h",
                                   worker="tcp://127.0.0.1:1"))
    assert suite.stats["rendered"] == 1 and len(seen) == 1


# ---------------------------------------------------------------------------------------------------------
# Unreachable scheduler


def test_unreachable_scheduler_is_a_clear_error_within_seconds() -> None:
    spec = f"dask://127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.perf_counter()
    with pytest.raises(ExecutorSpecError) as err:
        make_executor(spec, 1)
    elapsed = time.perf_counter() - t0
    assert elapsed < 10, elapsed
    assert str(err.value).startswith(f"{spec}: no Dask scheduler answered within 5 s"), str(err.value)


def test_silent_non_dask_service_is_a_clear_error_within_seconds() -> None:
    """A port that accepts TCP but never speaks Dask (Client(timeout=...) alone would hang there)."""
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen()
        spec = f"dask://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.perf_counter()
        with pytest.raises(ExecutorSpecError, match="no Dask scheduler answered within 5 s"):
            make_executor(spec, 1)
        assert time.perf_counter() - t0 < 15


def test_cli_unreachable_scheduler_exits_2_without_traceback(tmp_path: Path) -> None:
    spec = f"dask://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(SCENES[0]), "--executor", spec,
                        "--output", str(tmp_path), "--size-scale", "0.1", "--repeat", "1", "--no-report",
                        "--renderers", "reference,povray"],
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    elapsed = time.perf_counter() - t0
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr + p.stdout
    assert f"rtbench compare: {spec}: no Dask scheduler answered within 5 s" in p.stderr
    assert elapsed < 30, elapsed


def test_scheduler_without_workers_is_a_clear_error() -> None:
    with distributed.LocalCluster(n_workers=0, processes=False, host="127.0.0.1", dashboard_address=None,
                                  protocol="tcp") as c:
        with pytest.raises(ExecutorSpecError, match="has no workers"):
            make_dask_executor(_spec(c.scheduler_address), 1, worker_wait=0.5)


# ---------------------------------------------------------------------------------------------------------
# LocalCluster: same results as a local run, warm rerun sends nothing, records name their worker


def test_dask_run_equals_local_run_and_warm_rerun_submits_nothing(tmp_path: Path, cluster: Any) -> None:
    local = _run(tmp_path / "local", "local")
    count = Counting([])
    t0 = time.perf_counter()
    dask_doc = _run(tmp_path / "dask", _spec(cluster.scheduler_address), count)
    cold_s = time.perf_counter() - t0
    lby, dby = _by_cell(local), _by_cell(dask_doc)
    assert set(lby) == set(dby) and len(dby) == len(SCENES) * 2
    assert count.submitted == len(SCENES) * 2  # one Dask task per cell (pairs pass: no diagnosis cells)
    assert all(isinstance(e, DaskExecutor) for e in count.made)
    workers = set(cluster.scheduler_info["workers"])
    for cell, rec in dby.items():
        expected = "reference" if rec["renderer"] == "reference" else "pass"
        assert rec["status"] == lby[cell]["status"] == expected, (cell, rec["reason"])
        a = read_image(tmp_path / "local" / lby[cell]["images"]["exr"])
        b = read_image(tmp_path / "dask" / rec["images"]["exr"])
        assert a.dtype == b.dtype and np.array_equal(a, b), cell  # bit-identical
        assert rec["engine_inputs"] == lby[cell]["engine_inputs"]
        for name, rel in rec["engine_inputs"].items():  # the worker's POV-Ray input travelled back
            assert (tmp_path / "dask" / rel).read_text() == (tmp_path / "local" / rel).read_text(), name
        assert rec["host"] == socket.gethostname() and rec["worker"] in workers
        assert lby[cell]["worker"] is None
        assert rec["cache"]["reused"] is False
    # the report groups timings by worker
    groups = records_by_host(normalize(json.loads((tmp_path / "dask" / "results.json").read_text()))["records"])
    assert {label for label, _ in groups} <= {f"{socket.gethostname()} ({w})" for w in workers}
    assert sum(len(g) for _, g in groups) == len(dby)

    # warm rerun: every cell comes from the client-side cache; nothing is sent to the cluster
    warm = Counting([])
    t0 = time.perf_counter()
    again = _run(tmp_path / "dask", _spec(cluster.scheduler_address), warm)
    warm_s = time.perf_counter() - t0
    assert warm.submitted == 0 and again["suite"]["stats"]["rendered"] == 0
    assert all(r["cache"]["reused"] for r in again["records"])
    assert {c: r["worker"] for c, r in _by_cell(again).items()} == {c: r["worker"] for c, r in dby.items()}
    print(f"dask cold run {cold_s:.2f} s, warm rerun {warm_s:.2f} s")


def test_mesh_cells_scatter_each_mesh_once(tmp_path: Path, cluster: Any) -> None:
    """A mesh scene on Dask: the cells carry no mesh bytes themselves; each mesh is scattered once and
    reaches the workers' mesh stores (the fake engines fail without it), same images as a local run."""
    mesh_scene = [ROOT / "scenes" / "mirror-mesh.toml"]
    fakes = {"reference": "fake_adapters:FakeMeshReference", "povray": "fake_adapters:FakeMeshExact"}
    local = _by_cell(_run(tmp_path / "local", "local", scenes=mesh_scene, adapters=fakes))
    count = Counting([])
    dby = _by_cell(_run(tmp_path / "dask", _spec(cluster.scheduler_address), count, scenes=mesh_scene,
                        adapters=fakes))
    assert dby["mirror-mesh", "povray"]["status"] == "pass", dby["mirror-mesh", "povray"]["reason"]
    assert count.submitted == 2 and [len(e._meshes) for e in count.made] == [1]
    for cell in dby:
        a = read_image(tmp_path / "local" / local[cell]["images"]["exr"])
        b = read_image(tmp_path / "dask" / dby[cell]["images"]["exr"])
        assert np.array_equal(a, b), cell


def test_worker_notices_reach_the_client_as_progress(tmp_path: Path, cluster: Any) -> None:
    """A Dask worker's notices ("compiling kernels", harness.notices) travel as Dask events to the client, where
    the scheduler makes them ``compile`` progress events naming the cell's renderer, as on the local pool."""
    events: list[tuple[str, dict[str, Any]]] = []
    opts = SuiteOptions(outdir=tmp_path, renderers=["reference", "povray"], repeat=1, jobs=2, size_scale=0.1,
                        executor=_spec(cluster.scheduler_address),
                        adapters={"reference": "fake_adapters:FakeCompiling", "povray": "fake_adapters:FakeExact"})
    doc = Suite(opts, progress=lambda e, **i: events.append((e, i))).run(SCENES[:1])
    assert {r["status"] for r in doc["records"]} == {"reference", "pass"}
    compiles = [i for e, i in events if e == "compile"]
    assert compiles and compiles[0]["message"] == "compiling the fake kernels (first run on this machine)"
    assert all(c["renderer"] == "reference" and c["key"] for c in compiles)


# ---------------------------------------------------------------------------------------------------------
# dask scheduler + dask worker subprocesses: the CLI, and a worker killed mid-run


def test_cli_compare_on_dask_workers(tmp_path: Path, cli_cluster: dict[str, Any]) -> None:
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(SCENES[0]), "--executor",
                        _spec(cli_cluster["address"]), "--output", str(out), "--size-scale", "0.1",
                        "--repeat", "1", "--no-report", "--renderers", "reference,povray",
                        "--adapter=reference=fake_adapters:FakeReference",
                        "--adapter=povray=fake_adapters:FakeExact"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120, env=cli_cluster["env"])
    assert p.returncode == 0, p.stdout + p.stderr
    doc = json.loads((out / "results.json").read_text())
    workers = set(cli_cluster["client"].scheduler_info(n_workers=-1)["workers"])
    assert len(doc["records"]) == 2 and all(r["worker"] in workers for r in doc["records"])
    assert doc["provenance"]["executor"] == _spec(cli_cluster["address"])


def test_worker_killed_mid_run_loses_no_cell(tmp_path: Path, cli_cluster: dict[str, Any]) -> None:
    client = cli_cluster["client"]
    client.wait_for_workers(2, timeout=60)
    pids: dict[str, int] = client.run(os.getpid)
    scenes = [ROOT / "scenes" / f"{n}.toml" for n in ("hard-shadows", "attenuation", "coloured-lights",
                                                      "ambient-diffuse")]
    slow = {"sleep_s": 1.5}
    count = Counting([])
    box: dict[str, Any] = {}

    def go() -> None:
        try:
            box["doc"] = _run(tmp_path, _spec(cli_cluster["address"]), count, scenes=scenes,
                              adapters={"reference": "dask_fakes:SlowReference", "povray": "dask_fakes:SlowExact"},
                              render_options={"reference": slow, "povray": slow})
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test thread
            box["error"] = exc

    runner = threading.Thread(target=go, daemon=True)
    runner.start()
    victim, victim_key = None, None
    deadline = time.monotonic() + 60
    while victim is None and time.monotonic() < deadline:
        for addr, keys in client.processing().items():
            cells = [k for k in keys if str(k).startswith("render_cell-")]
            if cells and addr in pids:
                victim, victim_key = addr, str(cells[0])
                break
        time.sleep(0.05)
    assert victim is not None, "no task was ever processing"
    time.sleep(0.3)  # the task is sleeping inside the engine now
    os.kill(pids[victim], signal.SIGKILL)
    runner.join(timeout=120)
    assert not runner.is_alive(), "the run did not finish after a worker was killed"
    if "error" in box:
        raise box["error"]
    doc = box["doc"]
    by = _by_cell(doc)
    assert len(by) == len(scenes) * 2
    assert all(r["status"] == ("reference" if r["renderer"] == "reference" else "pass") for r in by.values()), [
        (c, r["reason"]) for c, r in by.items()]
    assert doc["suite"]["stats"]["rendered"] == len(scenes) * 2  # none lost, none counted twice
    assert count.submitted == len(scenes) * 2  # Dask rescheduled the lost task; the suite resent nothing
    prefix = victim_key.split("-")[1]
    rerun = [r for r in by.values() if r["cache"]["key"].startswith(prefix)]
    assert rerun and all(r["worker"] != victim for r in rerun), (victim, [r["worker"] for r in rerun])
