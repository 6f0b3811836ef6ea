"""The command engines on Dask workers: a ``distributed`` worker plugin that registers the client's project
engines (:func:`harness.engines.project_payload`) in every worker, present and future, so a task of a command
engine finds its declaration there (no shared filesystem: the declaration travels, the program must be
installed at the same path on every worker — ``rtbench doctor --executor dask://HOST:PORT`` checks it)."""

from __future__ import annotations

from typing import Any

from distributed import WorkerPlugin

#: the plugin's name on the cluster (registering it again replaces it)
NAME = "rtbench-project-engines"


class ProjectEngines(WorkerPlugin):
    """Install one :func:`~harness.engines.project_payload` in the worker process."""

    name = NAME

    def __init__(self, payload: str):
        self.payload = payload

    def setup(self, worker: Any) -> None:
        from harness import engines

        engines.install_payload(self.payload)
