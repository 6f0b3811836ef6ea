"""Command engines on Dask: ``dask scheduler`` + one ``dask worker`` subprocess started *without* the project
file in its environment; the client's declaration travels to the worker (the registry's worker plugin), so
the cell renders there, and ``rtbench doctor --executor`` checks the program on every worker."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from harness import engines

distributed = pytest.importorskip("distributed")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[3]
DASK = Path(sys.executable).parent / "dask"
TRACER = HERE / "fixtures" / "lecture_tracer.py"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    if not DASK.exists():
        pytest.skip(f"{DASK} not installed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {k: v for k, v in os.environ.items() if k != engines.PROJECT_ENV}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    log = tmp_path_factory.mktemp("dask-logs")
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                              stderr=open(log / "scheduler.log", "w"))]  # noqa: SIM115
    try:
        procs.append(subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                                       "--no-dashboard", "--no-nanny", "--name", "w0"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=open(log / "worker.log", "w")))  # noqa: SIM115
        client = distributed.Client(address, timeout="30s", set_as_default=False)
        client.wait_for_workers(1, timeout=60)
        yield {"address": address, "client": client, "env": env}
        client.shutdown()
    finally:
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)


def test_command_engine_cells_render_on_a_dask_worker(tmp_path: Path, cluster: dict[str, Any]) -> None:
    project = tmp_path / "rtbench.toml"
    project.write_text("[engines.numpy-tracer]\ncommand = " + json.dumps([sys.executable, str(TRACER), "{scene}",
                                                                         "{output}"]) + '\noutput = "pfm"\n'
                       '[engines.gone]\ncommand = ["./no-such-tracer", "{scene}", "{output}"]\n')
    spec = "dask://" + cluster["address"][len("tcp://"):]
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(ROOT / "scenes" / "hard-shadows.toml"),
                        "--engines", str(project), "--renderers", "reference,numpy-tracer", "--executor", spec,
                        "--size-scale", "0.1", "--repeat", "1", "--output", str(out), "--no-report"],
                       capture_output=True, text=True, cwd=ROOT, env=cluster["env"], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    doc = json.loads((out / "results.json").read_text())
    (rec,) = [x for x in doc["records"] if x["renderer"] == "numpy-tracer"]
    workers = set(cluster["client"].scheduler_info(n_workers=-1)["workers"])
    assert rec["status"] == "pass" and rec["worker"] in workers, rec
    r = subprocess.run([sys.executable, "-m", "harness.cli", "doctor", "--engines", str(project), "--executor",
                        spec, "--json"], capture_output=True, text=True, cwd=ROOT, env=cluster["env"],
                       timeout=300)
    items = {i["name"]: i for i in json.loads(r.stdout)["items"]}
    there = [i for n, i in items.items() if n.startswith("numpy-tracer @ tcp://")]
    gone = [i for n, i in items.items() if n.startswith("gone @ tcp://")]
    assert len(there) == 1 and there[0]["found"] and len(gone) == 1 and not gone[0]["found"], items
