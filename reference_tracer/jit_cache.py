"""Keep numba's on-disk cache consistent with the package source, one module at a time.

Numba (``cache=True``) invalidates a cached function only when *its own* source file changes; a kernel whose
callee lives in another module keeps its stale machine code after that module is edited (the callee's code is
linked, and often inlined by LLVM, into the caller's cache entry). So each kernel module's cache entries are
stamped with the **closure hash** of the module: SHA-256 over its own source and the sources of every package
module it imports, transitively (static ``import``/``from`` statements, read with :mod:`ast`; nothing is
imported). On import, :func:`ensure_consistent_cache` deletes the cache files (``<module>.*.nbi``, ``*.nbc``)
of exactly the modules whose closure hash changed: editing ``shading.py`` recompiles the kernels that use it
(``whitted``, ``batch``, ``bench_entry``, …) but not the BVH builders or the camera.

Cache directories: the package's ``__pycache__`` (numba's default) and, when ``NUMBA_CACHE_DIR`` is set, the
directory numba derives from it for this package (numba's ``_UserProvidedCacheLocator`` rule).

Cost on a warm import: reading and hashing the package's sources (~1 ms); a module's imports are parsed only
when its own hash differs from the one in the stamp (parsing them all took ~0.25 s, a quarter of a warm
``rtbench render``).
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
from pathlib import Path
from typing import Any

PACKAGE_DIR = Path(__file__).resolve().parent
PACKAGE = PACKAGE_DIR.name
STAMP_NAME = "rtbench_numba_source.json"
#: Modules without numba kernels (or types/constants they freeze in): editing them needs no recompilation.
NOT_JITTED = frozenset({"__init__", "api", "jit_cache", "compile_report", "threads"})


def _module_sources() -> dict[str, bytes]:
    return {p.stem: p.read_bytes() for p in sorted(PACKAGE_DIR.glob("*.py"))}


def package_imports(source: bytes) -> set[str]:
    """The names of this package's modules that ``source`` imports statically (``from reference_tracer.x import
    …``, ``import reference_tracer.x``, ``from . import x``, ``from .x import …``)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == PACKAGE and len(parts) > 1:
                    found.add(parts[1])
        elif isinstance(node, ast.ImportFrom):
            parts = (node.module or "").split(".") if node.module else []
            if node.level == 0 and parts and parts[0] == PACKAGE:
                if len(parts) > 1:
                    found.add(parts[1])
                else:
                    found.update(a.name for a in node.names)
            elif node.level == 1:
                if parts:
                    found.add(parts[0])
                else:
                    found.update(a.name for a in node.names)
    return found


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def closure_hashes(sources: dict[str, bytes] | None = None,
                   imports: dict[str, list[str]] | None = None) -> dict[str, str]:
    """``{module: SHA-256 of its source and of every package module it imports, transitively}`` for the
    kernel modules (all but :data:`NOT_JITTED`); ``imports`` (``{module: [package modules it imports]}``, as
    :func:`_imports_table` keeps them) spares parsing the sources again."""
    sources = _module_sources() if sources is None else sources
    direct = {m: set(imports[m]) if imports and m in imports else package_imports(src) & sources.keys()
              for m, src in sources.items()}
    out: dict[str, str] = {}
    for module in sources:
        if module in NOT_JITTED:
            continue
        seen = {module}
        todo = [module]
        while todo:
            for dep in direct[todo.pop()]:
                if dep not in seen:
                    seen.add(dep)
                    todo.append(dep)
        h = hashlib.sha256()
        for dep in sorted(seen):
            h.update(dep.encode() + b"\0" + sources[dep] + b"\0")
        out[module] = h.hexdigest()
    return out


def cache_dirs() -> list[Path]:
    """Where numba keeps this package's cache files: ``__pycache__`` and, with ``NUMBA_CACHE_DIR``, its
    per-directory subfolder there (``<dir name>_<sha1 of the absolute directory path>``, numba's rule)."""
    dirs = [PACKAGE_DIR / "__pycache__"]
    root = os.environ.get("NUMBA_CACHE_DIR", "")
    if root:
        dirs.append(Path(root) / f"{PACKAGE_DIR.name}_{hashlib.sha1(str(PACKAGE_DIR).encode()).hexdigest()}")
    return dirs


def _read_stamp(path: Path) -> dict[str, Any]:
    """``{"closure": {module: hash}, "imports": {module: [source sha, [imports]]}}`` or {} (missing, old, torn)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or not isinstance(data.get("closure"), dict):
        return {}
    return data


def _imports_table(sources: dict[str, bytes], stamp: dict[str, Any]) -> dict[str, list[Any]]:
    """``{module: [source sha, [package modules it imports]]}``: from the stamp where the source is unchanged,
    else parsed."""
    known = stamp.get("imports") if isinstance(stamp.get("imports"), dict) else {}
    table: dict[str, list[Any]] = {}
    for m, src in sources.items():
        sha = _sha(src)
        hit = known.get(m)
        if isinstance(hit, list) and len(hit) == 2 and hit[0] == sha:
            table[m] = hit
        else:
            table[m] = [sha, sorted(package_imports(src) & sources.keys())]
    return table


def ensure_consistent_cache() -> list[str]:
    """Drop the cache files of every module whose closure hash changed since they were written; returns those
    modules (empty when nothing was stale). Never raises: a read-only install just recompiles in memory."""
    sources = _module_sources()
    dropped: set[str] = set()
    for cache_dir in cache_dirs():
        stamp_path = cache_dir / STAMP_NAME
        try:
            cache_dir.mkdir(parents=True, exist_ok=True)
            (cache_dir / "rtbench_numba_source.sha256").unlink(missing_ok=True)  # the whole-package stamp of old
            stamp = _read_stamp(stamp_path)
            table = _imports_table(sources, stamp)
            current = closure_hashes(sources, {m: deps for m, (_sha_m, deps) in table.items()})
            recorded = stamp.get("closure", {})
            stale = [m for m, h in current.items() if recorded.get(m) != h]
            for module in stale:
                for pattern in (f"{module}.*.nbi", f"{module}.*.nbc"):
                    for f in cache_dir.glob(pattern):
                        f.unlink(missing_ok=True)
            if stale or recorded != current or stamp.get("imports") != table:
                tmp = stamp_path.with_suffix(".tmp")
                tmp.write_text(json.dumps({"closure": current, "imports": table}, indent=1, sort_keys=True) + "\n")
                tmp.replace(stamp_path)
            dropped.update(stale)
        except OSError:
            continue
    return sorted(dropped)


def cache_dir_of(dispatcher: Any) -> Path | None:
    """The folder numba reads and writes ``dispatcher``'s cache files in (a ``cache=True`` numba function): its
    cache locator's choice — ``__pycache__``, ``NUMBA_CACHE_DIR``'s folder, or the user-wide cache of a
    read-only install. None for a function not cached on disk."""
    try:
        return Path(dispatcher._cache._cache_path)
    except AttributeError:
        return None


def has_entries(dispatcher: Any) -> bool:
    """Whether numba's cache holds compiled code of ``dispatcher``: its index file in :func:`cache_dir_of`.
    False on a new machine or a fresh clone, and after an edit of its module or of one it imports (the package
    import removed the files)."""
    folder = cache_dir_of(dispatcher)
    if folder is None:
        return False
    py = dispatcher.py_func
    return any(folder.glob(f"{Path(py.__code__.co_filename).stem}.{py.__qualname__}-*.nbi"))
