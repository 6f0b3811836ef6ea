"""What ``rtbench doctor`` says about the reference tracer beyond its probe (spec hook ``doctor``): the numba
version its kernels are compiled with."""

from __future__ import annotations

from typing import Any

from harness.engines.base import EngineInfo


def notes(info: EngineInfo) -> dict[str, Any]:
    """Doctor's extra detail parts for the probed reference tracer."""
    numba = (info.details or {}).get("numba")
    return {"detail": [f"numba {numba}"] if numba else []}
