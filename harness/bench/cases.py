"""Intersection throughput of the reference tracer, head against base, in two thread configurations.

One test per benchmark of :mod:`~harness.bench.catalogue` and thread configuration: ``1`` (one thread, process
CPU time) and ``all`` (every core, wall clock — only this one sees a kernel that lost its parallelism).
pytest-benchmark records the run (machine and commit info, one round = the whole interleaved A/B measurement of
:meth:`harness.bench.driver.ABSession.measure`); the per-round head and base times, the output checks and the
yardsticks are in each benchmark's ``extra_info``, from which :mod:`harness.bench.gate` computes the figures and
the verdict. ``rtbench bench`` runs this file with :mod:`harness.bench.pytest_plugin` (the marker, the ``ab``
fixture); it is not under ``tests/``: the benchmark's cases ship with rtbench.

A benchmark whose outputs fail the check (oracle or base image) fails here too: a fast wrong kernel is not a
figure.
"""

from __future__ import annotations

import os
from typing import Any

import pytest

from harness.bench import catalogue
from harness.bench import kit as B
from harness.bench.pytest_plugin import Settings, settings

pytestmark = pytest.mark.bench


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """One case per benchmark of the run's configuration × thread configuration (the plugin's options)."""
    if {"name", "threads"} <= set(metafunc.fixturenames):
        s = settings(metafunc.config)
        metafunc.parametrize("name", [b.name for b in catalogue.benchmarks(s.config)])
        metafunc.parametrize("threads", list(s.threads))


def _frame_scene(config: str) -> dict[str, Any]:
    from harness.scene import scene_from_dict

    return scene_from_dict(B.frame_scene(catalogue.frame_size(config)), label="<bench frame>").to_dict()


def _frame_peer_render_s(config: str, threads: int, repeats: int = 3) -> tuple[float | None, str, str]:
    """The frame peer's (:func:`harness.engines.bench_frame_peer`) best own render time for the frame scene
    (information), its name and its version — or (None, name, why not)."""
    from harness import engines

    name = engines.bench_frame_peer()
    if name is None:
        return None, "", "no benchmark peer renders the frame (EngineSpec.bench.frame)"
    try:
        from harness.engines.base import RenderSettings
        from harness.scene import scene_from_dict

        adapter = engines.get_adapter(name)
        info = adapter.probe()
        if not info.available:
            return None, name, f"{name} not available: {info.reason}"
        scene = scene_from_dict(B.frame_scene(catalogue.frame_size(config)), label="<bench frame>")
        times = [float(adapter.render(scene, RenderSettings(threads=threads)).timing["render_s"])
                 for _ in range(repeats)]
        return min(times), name, f"{name} {info.version}"
    except Exception as exc:  # noqa: BLE001 — a failing peer must not fail the benchmark
        return None, name, f"{name} failed: {type(exc).__name__}: {exc}"


#: measurements of one benchmark at most: an alarm (regressed or improved) on the first is re-measured, and the
#: verdict is the majority of up to three (see :func:`measure_confirmed`)
MAX_ATTEMPTS = 3


def measure_confirmed(ab: Any, name: str, threads: int, clock: str,
                      frame_scene: dict[str, Any] | None) -> dict[str, Any]:
    """:meth:`harness.bench.driver.ABSession.measure`, re-measured when its verdict is an alarm.

    On a shared machine another user's burst can slow one side for seconds — longer than a round — and the
    all-cores wall clock sees every such burst. A real regression persists; a burst does not come back on the
    same side in a fresh measurement. So an alarm is confirmed by measuring again (up to ``MAX_ATTEMPTS`` in
    all, stopping once a majority agrees), and :mod:`harness.bench.gate` takes the majority verdict. The first
    attempt's times are the row's figures; every attempt's times are kept in ``attempts``.
    """
    from harness.bench.stats import ab_verdict

    info = ab.measure(name, threads, clock, frame_scene)
    info["load_average"] = list(os.getloadavg())
    attempts = [{"head_s": info["head_s"], "base_s": info["base_s"]}]
    if info["base_s"] and info["check"].get("ok"):
        first = ab_verdict(info["head_s"], info["base_s"]).status
        votes = [first]
        # an alarm is re-measured until it has a majority of MAX_ATTEMPTS votes, or cannot get one
        while first != "ok" and len(attempts) < MAX_ATTEMPTS and 2 * votes.count(first) <= MAX_ATTEMPTS \
                and 2 * (len(votes) - votes.count(first)) <= MAX_ATTEMPTS:
            again = ab.measure(name, threads, clock, frame_scene)
            attempts.append({"head_s": again["head_s"], "base_s": again["base_s"]})
            votes.append(ab_verdict(again["head_s"], again["base_s"]).status)
    info["attempts"] = attempts
    return info


def test_throughput(benchmark: Any, ab: Any, bench_settings: Settings, name: str, threads: str) -> None:
    import numba

    cores = numba.config.NUMBA_NUM_THREADS
    if threads == "all" and cores < 2:
        pytest.skip("one core: the all-cores configuration is the one-thread one")
    n_threads = 1 if threads == "1" else cores
    clock = "cpu" if threads == "1" else "wall"
    frame_scene = _frame_scene(bench_settings.config) if catalogue.BY_NAME[name].kernel == "frame" else None
    holder: dict[str, Any] = {}
    benchmark.pedantic(lambda: holder.update(measure_confirmed(ab, name, n_threads, clock, frame_scene)),
                       rounds=1, iterations=1, warmup_rounds=0)
    info = holder
    if frame_scene is not None and bench_settings.peers:
        info["frame_peer_render_s"], info["frame_peer"], info["frame_peer_info"] = \
            _frame_peer_render_s(bench_settings.config, n_threads)
    info["thread_config"] = threads
    benchmark.extra_info.update(info)
    assert info["input_hash"] == info["head_input_hash"], "the head worker timed other inputs than the driver's"
    if "base_input_hash" in info:
        assert info["base_input_hash"] == info["input_hash"], "base and head timed different inputs"
    assert info["check"]["ok"], f"{name}: the kernel's outputs are wrong: {info['check']}"
