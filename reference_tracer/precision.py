"""Working precision: typed constants for kernels compiled for float32 *and* float64.

Numba types a Python float literal as float64, so ``x * 0.5`` with a float32 ``x`` silently promotes to
float64. Every constant in a kernel is therefore written ``lit(0.5, x)``: the value cast to the float type of
``x`` (a scalar or an array). The same source then compiles to pure float32 or pure float64 code.

Floating-point error bounds follow pbrt-v4 (Pharr, Jakob & Humphreys, §6.8):
``ε = half an ulp of 1`` (2⁻²⁴ for float32, 2⁻⁵³ for float64) and ``γ(n) = nε / (1 − nε)`` bounds the relative
error of ``n`` successive rounded operations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import overload

#: Decorator options shared by every scalar kernel: cached on disk, IEEE semantics (no fastmath: the watertight
#: and error-bound arguments need exact rounding), numpy error model (x/0 gives inf, no ZeroDivisionError
#: checks), and no reference counting (``_nrt=False``): these functions never allocate, and numba's atomic
#: incref/decref of every array read from the packed scene otherwise costs ~10× the intersection arithmetic.
JIT_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "_nrt": False}
#: Functions that only other kernels call (the per-ray pieces): numba builds no Python entry point for them
#: (``no_cpython_wrapper``, ``no_cfunc_wrapper``). The wrapper, which unboxes every argument from Python objects,
#: cost ≈ 0.1 s of compile per function: the float64 render kernel compiled in 20.0 s instead of 25.7 s (issue 17).
#: Such a function cannot be called from Python (numba would jump to the missing entry point and crash the process):
#: tests call them through a compiled trampoline (``tests/reference_tracer/device.py``); the package's public
#: functions (``reference_tracer.__all__``) keep ``JIT_OPTIONS``.
DEVICE_OPTIONS: dict[str, Any] = {**JIT_OPTIONS, "no_cpython_wrapper": True, "no_cfunc_wrapper": True}
#: The per-ray query functions that receive the whole packed scene, and the small hot primitives of the
#: traversals, are inlined into their callers by LLVM: ``forceinline`` marks the compiled function
#: ``alwaysinline``. A call that passes the packed scene by value (≈ 20 arrays, 160 machine words) costs ~80 ns.
#: Numba compiles such a function once per signature and LLVM pastes the optimised code into each caller, where
#: numba's own IR inlining (``inline="always"``) copied and re-typed the callee at every call site: measured
#: (issue 17), the float64 render kernel compiled in 25.7 s instead of 34.8 s and rendered the 16 canonical
#: scenes ×1.35 faster (geometric mean of best-of-3 render_s, one thread), with bit-identical images. With all of
#: issue 17's changes (``lit`` below among them): ×1.14 faster in float64, ×1.49 in float32 (best of 15).
INLINE_OPTIONS: dict[str, Any] = {**DEVICE_OPTIONS, "forceinline": True}
#: The top-level parallel kernels: no reference counting either (all scratch memory is allocated by their
#: Python wrappers), so nothing inlined into them does atomic refcount traffic.
KERNEL_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "_nrt": False}

DTYPES: dict[str, type[np.floating]] = {"float32": np.float32, "float64": np.float64}


def dtype_of(precision: str) -> type[np.floating]:
    """The numpy dtype of a precision name ("float32" | "float64")."""
    try:
        return DTYPES[precision]
    except KeyError:
        raise ValueError(f"precision must be 'float32' or 'float64', got {precision!r}") from None


def _float_type(x: Any) -> Any:
    return x.dtype if isinstance(x, types.Array) else x


def lit(v: float, x: Any) -> Any:
    """``v`` as a constant of the float type of ``x`` (scalar or array). Pure-Python fallback."""
    return np.asarray(x).dtype.type(v)


#: ``lit`` is compiled once per argument types and inlined by LLVM, not copied into each call site by numba's IR
#: inlining: there are ~100 call sites, and the float64 render kernel compiled in 11.1 s instead of 20.0 s
#: (issue 17). The two rare helpers below keep numba's inlining.
@overload(lit, jit_options={**DEVICE_OPTIONS, "forceinline": True})
def _lit(v, x):
    nb = _float_type(x)

    def impl(v, x):
        return nb(v)

    return impl


def half_ulp(x: Any) -> Any:
    """ε = half an ulp of 1 in the float type of ``x``: 2⁻²⁴ (float32) or 2⁻⁵³ (float64)."""
    return np.asarray(x).dtype.type(np.finfo(np.asarray(x).dtype).eps / 2)


@overload(half_ulp, inline="always")
def _half_ulp(x):
    nb = _float_type(x)
    value = 2.0**-24 if nb == types.float32 else 2.0**-53

    def impl(x):
        return nb(value)

    return impl


def largest(x: Any) -> Any:
    """The largest finite number of the float type of ``x``."""
    return np.asarray(x).dtype.type(np.finfo(np.asarray(x).dtype).max)


@overload(largest, inline="always")
def _largest(x):
    nb = _float_type(x)
    value = float(np.finfo(np.float32).max) if nb == types.float32 else float(np.finfo(np.float64).max)

    def impl(x):
        return nb(value)

    return impl


@njit(**INLINE_OPTIONS)  # inlined by LLVM: its callers pass n as a literal, a constant it then folds
def gamma(n: int, x: float) -> float:
    """pbrt's γ(n) = nε/(1 − nε) in the float type of ``x``: the relative error bound of n rounded operations."""
    ne = lit(n, x) * half_ulp(x)
    return ne / (lit(1.0, x) - ne)
