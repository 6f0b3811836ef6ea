"""Keep numba's on-disk cache consistent with the package source.

Numba (``cache=True``) invalidates a cached function only when *its own* source file changes; a kernel whose
callee lives in another module keeps its stale machine code after that module is edited. On import we hash all
module sources of this package and, when the hash differs from the one stored beside the cache, delete the
package's cache files (``__pycache__/*.nbi``, ``*.nbc``) so that everything recompiles once.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
STAMP_NAME = "rtbench_numba_source.sha256"
#: Modules without numba kernels (or types/constants they freeze in): editing them needs no recompilation.
NOT_JITTED = frozenset({"__init__.py", "api.py", "jit_cache.py"})


def source_hash() -> str:
    """SHA-256 over the names and contents of the package's kernel modules (``*.py`` minus NOT_JITTED)."""
    h = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.glob("*.py")):
        if path.name in NOT_JITTED:
            continue
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def ensure_consistent_cache() -> bool:
    """Drop stale numba cache files; returns True when it did. Never raises (a read-only install just
    recompiles in memory)."""
    cache_dir = PACKAGE_DIR / "__pycache__"
    stamp = cache_dir / STAMP_NAME
    current = source_hash()
    try:
        if stamp.is_file() and stamp.read_text().strip() == current:
            return False
        cache_dir.mkdir(exist_ok=True)
        for pattern in ("*.nbi", "*.nbc"):
            for f in cache_dir.glob(pattern):
                f.unlink(missing_ok=True)
        stamp.write_text(current + "\n")
        return True
    except OSError:
        return False
