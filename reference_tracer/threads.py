"""Run a ``nogil`` kernel on Python threads: one call per thread, the work interleaved by ``(first, step)``.

The kernels whose per-item body is large — :func:`~.whitted.render_rows` (rows) and the BVH builders' parallel
phase (subtrees) — take two last arguments ``first`` and ``step`` and do items ``first, first + step, …``;
:func:`run_interleaved` calls such a kernel once per thread, ``step`` = the thread count. A ``prange`` would do
the same work on numba's threads, but numba's parfor passes over the loop body, and LLVM optimising the body
linked into the parfor's gufunc once more, cost compile time out of proportion (issue 17: a one-line ``prange``
around the render kernel cost ~11 s per precision; the BVH builders' cost 2.8 s of 5.9 s). Interleaving
balances items whose cost varies smoothly (neighbouring rows) or that are sorted largest first (the BVH tasks).

The batch scene queries keep their ``prange``: run this way (with or without the calling thread taking a share),
their all-core throughput in the gate's same-run A/B was ×0.89–0.97 of numba's threads on several rows.

The threads are kept per thread count for the process (a call on a small input takes well under a millisecond,
starting threads each time would show).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

_pools: dict[int, ThreadPoolExecutor] = {}


def pool(n_threads: int) -> ThreadPoolExecutor:
    """The process's pool of ``n_threads`` threads."""
    if n_threads not in _pools:
        _pools[n_threads] = ThreadPoolExecutor(n_threads, thread_name_prefix="rtbench-kernel")
    return _pools[n_threads]


def run_interleaved(kernel: Callable[..., Any], args: tuple[Any, ...], n_threads: int) -> None:
    """``kernel(*args, t, n_threads)`` for ``t = 0 … n_threads − 1``, each on its own thread (on this one when
    ``n_threads ≤ 1``); returns when all have, re-raising the first error. ``kernel`` must release the GIL
    (``nogil=True``), or the threads run one after another."""
    if n_threads <= 1:
        kernel(*args, np.int64(0), np.int64(1))
        return
    step = np.int64(n_threads)
    for f in [pool(n_threads).submit(kernel, *args, np.int64(t), step) for t in range(n_threads)]:
        f.result()
