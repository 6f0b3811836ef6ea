"""Fixtures of the intersection-throughput benchmarks (run by ``rtbench bench``; see ``harness/bench.py``).

The benchmarks are marked ``bench`` and are *skipped* unless ``RTBENCH_BENCH=1`` is set (``rtbench bench``
sets it), so a plain ``pytest tests/`` never spends CI minutes on them.

Every benchmark goes through :func:`measure`, which

* warms the kernel up (numba compilation is never timed);
* lets pytest-benchmark time ``rounds`` calls of the kernel (each call does the work
  ``RTBENCH_BENCH_SLOWDOWN`` times), and inside the untimed ``setup`` of every round times the two calibration
  kernels (the streaming copy = the memory-bandwidth bound, and a compute yardstick) on the same rays and, where
  one exists, the Mitsuba peer on the same rays — so kernel, calibrations and peer share the machine load of
  the same moment;
* writes ``extra_info``: ``mrays_per_s`` (best round), ``bound_mrays_per_s`` (best round),
  ``fraction_of_bound`` (the gated normalised figure: the median over rounds of the back-to-back pair ratio),
  ``bytes_per_ray``, ``ratio_to_compute``, ``mitsuba_mrays_per_s`` and ``ratio_to_mitsuba`` (where the peer
  ran), and what was
  measured (``kernel``, ``engine``, ``objects``, ``rays``, ``dtype``, ``kernel_source``...).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import benchkit as B
import numpy as np
import pytest

HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip this directory's benchmarks unless ``RTBENCH_BENCH=1`` (only items under tests/bench: the hook sees
    the whole session's items)."""
    if os.environ.get("RTBENCH_BENCH") == "1":
        return
    skip = pytest.mark.skip(reason="benchmark: run by `rtbench bench` (RTBENCH_BENCH=1)")
    for item in items:
        if item.get_closest_marker("bench") is not None and HERE in Path(str(item.path)).resolve().parents:
            item.add_marker(skip)


class Peer:
    """The session's Mitsuba peer, or the reason there is none."""

    def __init__(self) -> None:
        self.peer: Any = None
        self.reason = ""
        if os.environ.get("RTBENCH_BENCH_NO_MITSUBA") == "1":
            self.reason = "disabled (RTBENCH_BENCH_NO_MITSUBA=1)"
            return
        import mitsuba_peer

        ok, info = mitsuba_peer.probe()
        if not ok:
            self.reason = info
            return
        try:
            self.peer = mitsuba_peer.MitsubaPeer(threads=B.threads())
        except Exception as exc:  # noqa: BLE001 — the peer is optional; say why it is missing
            self.reason = f"mitsuba: {exc}"

    def query(self, centers: np.ndarray, radii: np.ndarray, o: np.ndarray,
              d: np.ndarray) -> Callable[[], None] | None:
        if self.peer is None:
            return None
        # Mitsuba takes structure-of-arrays: (3, N) float32
        return self.peer.prepare(centers, radii, np.ascontiguousarray(np.asarray(o, np.float32).T),
                                 np.ascontiguousarray(np.asarray(d, np.float32).T))

    @staticmethod
    def _soa(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(a, np.float32).T)

    def query_mesh(self, vertices: np.ndarray, faces: np.ndarray, o: np.ndarray,
                   d: np.ndarray) -> Callable[[], None] | None:
        """Mitsuba's closest hit of the rays with a triangle mesh (the peer of plane/polygon/triangle)."""
        if self.peer is None:
            return None
        return self.peer.prepare_scene(self.peer.mesh_scene(vertices, faces), self._soa(o), self._soa(d))

    def query_shadow(self, centers: np.ndarray, radii: np.ndarray, o: np.ndarray, d: np.ndarray,
                     tmax: np.ndarray) -> Callable[[], None] | None:
        """Mitsuba's any-hit ``scene.ray_test`` of the rays (``maxt = tmax``) against spheres."""
        if self.peer is None:
            return None
        return self.peer.prepare_scene(self.peer.scene(centers, radii), self._soa(o), self._soa(d), tmax=tmax)

    def info(self) -> dict[str, Any]:
        if self.peer is None:
            return {"mitsuba": None, "mitsuba_reason": self.reason}
        return {"mitsuba": f"{self.peer.version} {self.peer.variant}"}


@pytest.fixture(scope="session")
def mitsuba() -> Peer:
    return Peer()


@pytest.fixture(scope="session", autouse=True)
def bench_threads() -> int:
    """Worker threads of numba (and of drjit, for a fair peer): ``RTBENCH_BENCH_THREADS``, 0 = all cores."""
    import numba

    n = B.threads()
    numba.set_num_threads(n)
    return n


def paired_ratio(kernel_times: list[float], other_times: list[float], n_kernel: int, n_other: int) -> float:
    """Median over rounds of (kernel rays/s) / (other rays/s), each round's pair timed back to back.

    Pairing cancels the load other users put on the machine at that moment; the median drops the rounds in
    which one of the pair was pre-empted. (The best-of figures are kept as ``*_best`` for reference.)
    """
    others = other_times[-len(kernel_times):]
    pairs = [(n_kernel / tk) / (n_other / to) for tk, to in zip(kernel_times, others, strict=True)]
    return float(np.median(pairs))


def measure(benchmark: Any, *, kernel: str, engine: str, work: Callable[[], Any], n_rays: int,
            bound_rays: tuple[np.ndarray, np.ndarray], rounds: int, source: str = "",
            peer: Callable[[], None] | None = None, peer_info: dict[str, Any] | None = None,
            work_per_call: int | None = None, **info: Any) -> dict[str, Any]:
    """Time ``work`` (one call = ``n_rays`` rays) with interleaved bound/peer timing and fill ``extra_info``.

    ``bound_rays`` are the ``(N, 3)`` origin and direction arrays whose streaming copy is the bound; the
    bound's throughput is scaled to ``n_rays``-equivalents by rays/s, so ``fraction_of_bound = kernel rays/s /
    bound rays/s``. ``work_per_call`` (default: the slowdown factor) says how many times ``work`` runs per
    timed call.
    """
    k = B.slowdown() if work_per_call is None else work_per_call
    o, d = bound_rays
    out = np.empty(o.shape[0], o.dtype)

    reps = {"bound": 1, "compute": 1}

    def bound() -> None:
        for _ in range(reps["bound"]):
            B.copy_bound(o, d, out)

    def compute() -> None:
        for _ in range(reps["compute"]):
            B.compute_bound(o, d, out)

    def timed() -> None:
        for _ in range(k):
            work()

    work()  # compile / warm up: never timed
    bound()
    compute()
    # duration matching: a calibration call lasts about as long as a timed kernel call, so both see the same
    # mix of other users' load (a 0.2 ms copy next to a 20 ms kernel would not)
    t_kernel = min(B.time_once(timed) for _ in range(2))
    for name, fn in (("bound", bound), ("compute", compute)):
        reps[name] = max(1, min(64, round(t_kernel / max(min(B.time_once(fn) for _ in range(2)), 1e-7))))
    companions: dict[str, Callable[[], Any]] = {"bound": bound, "compute": compute}
    if peer is not None:
        companions["mitsuba"] = peer
    inter = B.Interleaved(companions)
    benchmark._timer = B.clock()  # the same clock as the interleaved companions (see benchkit.timer_name)
    benchmark.pedantic(timed, setup=inter.setup, rounds=rounds, iterations=1, warmup_rounds=1)
    best = float(benchmark.stats.stats.min)
    kernel_times = list(benchmark.stats.stats.data)[-rounds:]
    mrays = n_rays / best / 1e6
    n_bound = o.shape[0] * reps["bound"]
    n_compute = o.shape[0] * reps["compute"]
    bound_mrays = n_bound / inter.best("bound") / 1e6
    extra: dict[str, Any] = {
        "kernel": kernel, "engine": engine, "rays": n_rays, "config": B.config_name(), "slowdown": k,
        "kernel_source": source, "threads": B.threads(), "rounds": rounds, "timer": B.timer_name(),
        "mrays_per_s": mrays, "bound_mrays_per_s": bound_mrays,
        "fraction_of_bound": paired_ratio(kernel_times, inter.times["bound"], n_rays, n_bound),
        "fraction_of_bound_best": mrays / bound_mrays, "bytes_per_ray": B.bytes_per_ray(o.dtype),
        "compute_mrays_per_s": n_compute / inter.best("compute") / 1e6,
        "ratio_to_compute": paired_ratio(kernel_times, inter.times["compute"], n_rays, n_compute),
        "calibration_reps": dict(reps),
        "bound_dtype": str(o.dtype),
    }
    if peer is not None:
        extra["mitsuba_mrays_per_s"] = n_rays / inter.best("mitsuba") / 1e6
        extra["ratio_to_mitsuba"] = paired_ratio(kernel_times, inter.times["mitsuba"], n_rays, n_rays)
    extra.update(peer_info or {})
    extra.update(info)
    benchmark.extra_info.update(extra)
    return benchmark.extra_info  # the live dict: later additions by the benchmark land in the JSON
