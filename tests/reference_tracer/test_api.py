"""reference_tracer.api: the compile notice (a compile that outlasts a cache load is announced, a load is not)."""

from __future__ import annotations

import time

import pytest

from reference_tracer import api


def test_a_slow_compile_is_announced_with_its_elapsed_time(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(api, "NOTICE_AFTER_S", 0.05)
    monkeypatch.setattr(api, "NOTICE_EVERY_S", 0.1)
    heard: list[str] = []
    with api._announced("the test kernel", heard.append):
        time.sleep(0.45)
    assert heard[0].startswith("compiling the test kernel (not in numba's cache yet")
    assert api.kernel_cache_dir() in heard[0]
    assert any(m.startswith("compiling the test kernel: ") and m.endswith(" s") for m in heard[1:-1])
    assert heard[-1].startswith("compiled the test kernel in ")


def test_a_cache_load_says_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(api, "NOTICE_AFTER_S", 0.5)
    heard: list[str] = []
    with api._announced("the test kernel", heard.append):
        time.sleep(0.01)
    assert heard == []


def test_the_notice_reaches_render(monkeypatch: pytest.MonkeyPatch) -> None:
    """render(on_compile=…) hands its callback to the compile step (a process that already loaded the kernels
    compiles nothing and hears nothing, so the compile step is replaced by one that reports)."""
    seen: list[object] = []

    def fake_compile(precision: str, **kwargs: object) -> float:
        seen.append(kwargs.get("notify"))
        return 0.0

    monkeypatch.setattr(api, "compile_kernels", fake_compile)
    heard: list[str] = []
    api.render(api._warmup_scene(), on_compile=heard.append)
    assert seen == [heard.append]


def test_the_bvh_builders_compile_beside_the_render_kernel_only_on_a_cold_cache(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A first run (no cache entries for the builders or the render kernel) on two cores starts the helper
    process, and the helper's command works (it exits 0 after loading or compiling the builders into this
    package's cache); a cache that has them, or one core, starts nothing."""
    monkeypatch.setattr(api, "_compiled", {})
    monkeypatch.setattr(api, "available_cores", lambda: 2)
    monkeypatch.setattr(api, "has_entries", lambda fn: False)
    helper = api._start_bvh_helper()
    assert helper is not None
    assert helper.wait(timeout=api.BVH_HELPER_TIMEOUT_S) == 0
    monkeypatch.setattr(api, "has_entries", lambda fn: fn.py_func.__name__ == "_build_kernel")
    assert api._start_bvh_helper() is None
    monkeypatch.setattr(api, "has_entries", lambda fn: False)
    monkeypatch.setattr(api, "available_cores", lambda: 1)
    assert api._start_bvh_helper() is None
