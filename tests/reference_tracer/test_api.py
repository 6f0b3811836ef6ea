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
