"""Notices: what an engine says while it works ("compiling reference kernels …"), carried to the user.

An adapter calls :func:`emit` (``emit("compile", "compiling the reference render kernel (float64) …")``). Where
the line goes is the process's business, decided once by whoever runs the cell:

* by default (a plain ``rtbench render``, a test calling an adapter) it is printed on stderr as
  ``rtbench: <message>``;
* inside a scheduler's worker (local process pool or Dask worker) a sink is installed
  (:func:`install`) that sends ``{"kind", "message", "key", "renderer"}`` to the client, where
  :class:`harness.run.scheduler.Scheduler` turns it into a progress event of the verb that runs the cell.

``key`` and ``renderer`` are the cell being rendered (:func:`cell`, set by :func:`harness.run.cell.render_cell`),
empty outside one. This module imports nothing: engines may use it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

Sink = Callable[[dict[str, Any]], None]

_sink: Sink | None = None
_cell: dict[str, str] = {"key": "", "renderer": ""}


def install(sink: Sink | None) -> Sink | None:
    """Route this process's notices to ``sink`` (None: back to stderr); returns the previous sink."""
    global _sink
    old, _sink = _sink, sink
    return old


def emit(kind: str, message: str) -> None:
    """Tell the user ``message`` (``kind``: ``"compile"``, …) through this process's sink (module doc)."""
    record = {"kind": kind, "message": message, **_cell}
    if _sink is not None:
        try:
            _sink(record)
            return
        except Exception:  # noqa: BLE001 - a lost channel must not fail the render: say it here instead
            pass
    print(f"rtbench: {message}", file=sys.stderr, flush=True)


@contextmanager
def cell(key: str, renderer: str) -> Iterator[None]:
    """Within this block, notices name the cell ``key`` of ``renderer``."""
    old = dict(_cell)
    _cell.update(key=key, renderer=renderer)
    try:
        yield
    finally:
        _cell.update(old)
