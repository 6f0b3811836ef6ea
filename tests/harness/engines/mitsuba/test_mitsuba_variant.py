"""The Mitsuba variant probe: real child processes, a temporary cache directory."""

from __future__ import annotations

import importlib.util
import os

import pytest

from harness.engines.mitsuba import variant as mv

pytestmark = [pytest.mark.mitsuba, pytest.mark.slow,
              pytest.mark.skipif(importlib.util.find_spec("mitsuba") is None, reason="mitsuba not installed")]

LLVM19 = mv.PREFERRED_LLVM[0]
LLVM15 = "/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1"
needs_llvm19 = pytest.mark.skipif(not os.path.exists(LLVM19), reason="libllvm19 not installed")


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)


def test_candidates_user_first_default_last() -> None:
    c = mv.candidate_llvm_paths("/opt/my/libLLVM.so")
    assert c[0] == "/opt/my/libLLVM.so" and c[-1] is None
    assert all(p is None or (mv._llvm_major(p) or 99) >= 16 for p in c[1:])
    if os.path.exists(LLVM19):
        assert c[1] == LLVM19
    assert len({os.path.realpath(p) for p in c if p}) == len([p for p in c if p])  # no duplicates


@needs_llvm19
def test_probe_picks_llvm19_and_caches() -> None:
    choice = mv.choose_variant(refresh=True)
    assert choice.variant == "llvm_ad_rgb" and choice.llvm_path == LLVM19
    assert "works with" in choice.reason and LLVM19 in choice.reason
    assert choice.env({})["DRJIT_LIBLLVM_PATH"] == LLVM19
    again = mv.choose_variant()
    assert again.cached and again.variant == choice.variant
    assert mv.cache_path().exists()


@needs_llvm19
def test_bogus_user_path_falls_back(monkeypatch) -> None:
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", "/nonexistent/libLLVM.so")
    choice = mv.choose_variant(refresh=True)
    assert choice.variant == "llvm_ad_rgb" and choice.llvm_path == LLVM19
    assert not choice.attempts[0].ok and choice.attempts[0].llvm_path == "/nonexistent/libLLVM.so"
    assert "/nonexistent/libLLVM.so" in choice.reason and "does not work" in choice.reason
    env = choice.env()
    assert env["DRJIT_LIBLLVM_PATH"] == LLVM19  # the worker never sees the bogus path


@pytest.mark.skipif(not os.path.exists(LLVM15), reason="no system LLVM 15")
def test_llvm15_abort_only_kills_the_child() -> None:
    a = mv.probe_one("llvm_ad_rgb", LLVM15, timeout=120)
    if a.ok:
        pytest.skip("LLVM 15 works on this CPU")
    assert "abort" in a.error.lower() or "LLVM ERROR" in a.error or "error" in a.error.lower()


def test_no_working_llvm_falls_back_to_scalar(monkeypatch) -> None:
    monkeypatch.setattr(mv, "candidate_llvm_paths", lambda user=None: ["/nonexistent/libLLVM.so"])
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", "/nonexistent/libLLVM.so")
    choice = mv.choose_variant(refresh=True)
    assert choice.variant == "scalar_rgb"
    assert "no LLVM library works" in choice.reason and choice.install_command == mv.INSTALL_LLVM
