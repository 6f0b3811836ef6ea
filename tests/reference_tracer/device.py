"""Call a device function of the reference tracer from Python, for a test.

Functions compiled with ``DEVICE_OPTIONS`` (``reference_tracer/precision.py``) have no Python entry point:
numba builds none, to save its compile time, and calling one from Python would crash the process. A test calls
``python_callable(fn)(*args)`` instead: a small compiled function (not cached) whose body is the call of ``fn``,
so what runs is the same compiled code the kernels use, loaded from numba's cache.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba import njit

_trampolines: dict[Any, Callable[..., Any]] = {}


def python_callable(fn: Any) -> Callable[..., Any]:
    """A Python-callable compiled function that calls the device function ``fn`` with its arguments."""
    if fn not in _trampolines:

        @njit(error_model="numpy", _nrt=False)
        def call(*args: Any) -> Any:
            return fn(*args)

        _trampolines[fn] = call
    return _trampolines[fn]
