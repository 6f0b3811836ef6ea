"""Importing numba without its scipy BLAS probe.

``numba.np.arraymath`` runs ``_HAVE_BLAS = _check_blas()`` when it is first imported, which imports
``scipy.linalg.cython_blas`` — about 0.25 s here, a third of a warm ``rtbench render`` process — only so that
``np.dot``/``@``/``np.linalg`` work inside ``@njit`` code. The tracer's kernels use none of those. So, when neither
numba's arraymath nor scipy's BLAS module is loaded yet, :func:`import_numba` loads numba's arraymath with
``scipy.linalg.cython_blas`` hidden for that one import (numba then records "no BLAS" for this process) and
un-hides it at once: a later ``import scipy.linalg`` in the same process works as usual. In a process that has
already loaded either module nothing changes.
"""

from __future__ import annotations

import sys

_BLAS = "scipy.linalg.cython_blas"
_ARRAYMATH = "numba.np.arraymath"


def import_numba() -> None:
    """Import numba (and its array-math registry) skipping the scipy BLAS probe where that is safe."""
    if _ARRAYMATH in sys.modules or _BLAS in sys.modules:
        import numba  # noqa: F401

        return
    sys.modules[_BLAS] = None  # type: ignore[assignment]  # `import` of a None entry raises ImportError
    try:
        import numba  # noqa: F401
        import numba.np.arraymath  # noqa: F401
    finally:
        if sys.modules.get(_BLAS, 0) is None:
            del sys.modules[_BLAS]
