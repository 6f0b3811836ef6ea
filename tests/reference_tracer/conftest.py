"""Shared fixtures of the reference-tracer tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def _compiled() -> None:
    """Load (or compile once) the kernels before any test is timed."""
    import reference_tracer

    reference_tracer.compile_kernels("float64")
