"""What ``rtbench doctor`` says about Mitsuba 3 beyond its probe (spec hooks ``doctor`` and ``refresh``).

* :func:`notes` — the LLVM library Dr.Jit loads and why that variant was chosen (:mod:`.variant`'s child-process
  probe), and, on ``scalar_rgb``, the package that makes ``llvm_ad_rgb`` work (~10× faster);
* :func:`refresh` — ``rtbench doctor --refresh``: re-run the variant probe instead of reading its cache.
"""

from __future__ import annotations

from typing import Any

from harness.engines.base import EngineInfo

#: the install line shown when Mitsuba runs on its scalar fallback
LLVM_HINT = "apt-get install libllvm19  (llvm_ad_rgb is ~10× faster than scalar_rgb)"


def notes(info: EngineInfo) -> dict[str, Any]:
    """Doctor's extra detail parts and install hint for a probed Mitsuba engine."""
    d = dict(info.details or {})
    detail = [f"LLVM {d['llvm_path']}"] if d.get("llvm_path") else []
    if d.get("variant_reason"):
        detail.append(f"why: {d['variant_reason']}")
    out: dict[str, Any] = {"detail": detail}
    if info.available and info.variant == "scalar_rgb":
        out["install"] = LLVM_HINT
    return out


def refresh() -> None:
    """Forget the cached variant choice and probe again (in a child process)."""
    from harness.engines.mitsuba.variant import choose_variant

    choose_variant(refresh=True)
