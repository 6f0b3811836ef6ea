"""Intersection throughput of the reference tracer, head against base, in two thread configurations.

One test per benchmark of :mod:`catalogue` and thread configuration: ``1`` (one thread, process CPU time) and
``all`` (every core, wall clock — only this one sees a kernel that lost its parallelism). pytest-benchmark
records the run (machine and commit info, one round = the whole interleaved A/B measurement of
:meth:`abdriver.ABSession.measure`); the per-round head and base times, the output checks and the yardsticks are
in each benchmark's ``extra_info``, from which ``harness.bench`` computes the figures and the verdict.

A benchmark whose outputs fail the check (oracle or base image) fails here too: a fast wrong kernel is not a
figure.
"""

from __future__ import annotations

import os
from typing import Any

import benchkit as B
import catalogue
import pytest
from conftest import bench_config

pytestmark = pytest.mark.bench


def _thread_configs() -> list[str]:
    raw = os.environ.get("RTBENCH_BENCH_THREADS", "1,all")
    configs = [c.strip() for c in raw.split(",") if c.strip()]
    bad = [c for c in configs if c not in ("1", "all")]
    if bad or not configs:
        raise ValueError(f"RTBENCH_BENCH_THREADS: expected '1', 'all' or '1,all', got {raw!r}")
    return configs


def _frame_scene() -> dict[str, Any]:
    from harness.scene import scene_from_dict

    return scene_from_dict(B.frame_scene(catalogue.frame_size(bench_config())), label="<bench frame>").to_dict()


def _povray_render_s(threads: int, repeats: int = 3) -> tuple[float | None, str]:
    """POV-Ray's best own render time for the frame scene (information), or (None, why not)."""
    try:
        from harness.adapters import get_adapter
        from harness.adapters.base import RenderSettings
        from harness.scene import scene_from_dict

        adapter = get_adapter("povray")
        info = adapter.probe()
        if not info.available:
            return None, f"povray not available: {info.reason}"
        scene = scene_from_dict(B.frame_scene(catalogue.frame_size(bench_config())), label="<bench frame>")
        times = [float(adapter.render(scene, RenderSettings(threads=threads)).timing["render_s"])
                 for _ in range(repeats)]
        return min(times), f"povray {info.version}"
    except Exception as exc:  # noqa: BLE001 — a failing peer must not fail the benchmark
        return None, f"povray failed: {type(exc).__name__}: {exc}"


@pytest.mark.parametrize("threads", _thread_configs())
@pytest.mark.parametrize("name", [b.name for b in catalogue.BENCHMARKS])
def test_throughput(benchmark: Any, ab: Any, name: str, threads: str) -> None:
    import numba

    cores = numba.config.NUMBA_NUM_THREADS
    if threads == "all" and cores < 2:
        pytest.skip("one core: the all-cores configuration is the one-thread one")
    n_threads = 1 if threads == "1" else cores
    clock = "cpu" if threads == "1" else "wall"
    frame_scene = _frame_scene() if catalogue.BY_NAME[name].kernel == "frame" else None
    holder: dict[str, Any] = {}
    benchmark.pedantic(lambda: holder.update(ab.measure(name, n_threads, clock, frame_scene)), rounds=1,
                       iterations=1, warmup_rounds=0)
    info = holder
    if frame_scene is not None and os.environ.get("RTBENCH_BENCH_PEERS") == "1":
        info["povray_render_s"], info["povray"] = _povray_render_s(n_threads)
    info["thread_config"] = threads
    benchmark.extra_info.update(info)
    assert info["input_hash"] == info["head_input_hash"], "the head worker timed other inputs than the driver's"
    if "base_input_hash" in info:
        assert info["base_input_hash"] == info["input_hash"], "base and head timed different inputs"
    assert info["check"]["ok"], f"{name}: the kernel's outputs are wrong: {info['check']}"
