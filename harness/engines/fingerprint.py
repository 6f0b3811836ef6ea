"""The source part of an engine's cache fingerprint: every project file its code can import, found statically.

An engine's sources are the transitive closure of the **static imports** (``import x``, ``from x import y``,
at any depth of the module: function-level imports count) of

* every module of its folder (the package holding its spec: ``harness/engines/<name>/``),
* the modules it declares it runs as child processes (``EngineSpec.subprocesses``: the Mitsuba worker, which
  loads the integrator, is started with ``python -m`` and so is not imported by the adapter), and
* the packages it declares wholesale (``EngineSpec.sources``: the reference tracer's kernels),

following only modules of the project (rtbench's own packages beside ``harness/``: ``harness`` and
``reference_tracer``) and of the engine's own top-level package (a third-party engine's), never third-party
libraries (their distribution versions are part of the fingerprint instead). Importing ``a.b.c`` runs
``a/__init__.py`` and ``a/b/__init__.py`` too, so those are included. Nothing is imported: the files are parsed
with :mod:`ast`, so a warm ``rtbench compare`` never imports Mitsuba or compiles numba to learn that its cache
is valid, and the list cannot drift from the code (``harness/images.py`` and the ``harness/scene/`` modules are
covered because the adapters and converters import them: ``harness.scene`` runs its ``__init__.py``, whose
imports bring in the package's modules).
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path

#: The directory holding ``harness/`` (and ``reference_tracer/``).
ROOT = Path(__file__).resolve().parents[2]


def _search_path() -> list[Path]:
    return [ROOT] + [Path(p) for p in sys.path if p and Path(p).resolve() != ROOT]


def module_file(name: str, search: Iterable[Path] | None = None) -> Path | None:
    """The file of module ``name`` (``a/b.py`` or ``a/b/__init__.py``) on the search path, without importing."""
    rel = Path(*name.split("."))
    for base in (search if search is not None else _search_path()):
        for cand in (base / rel.with_suffix(".py"), base / rel / "__init__.py"):
            if cand.is_file():
                return cand
    return None


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def static_imports(path: Path, module: str) -> set[str]:
    """The module names ``path`` (module ``module``) imports, as written (relative imports resolved); for
    ``from a import b`` both ``a`` and ``a.b`` (``a.b`` is kept only if it turns out to be a module)."""
    st = path.stat()
    return set(_static_imports(str(path), module, st.st_mtime_ns, st.st_size))


@lru_cache(maxsize=4096)
def _static_imports(path_s: str, module: str, _mtime_ns: int, _size: int) -> frozenset[str]:
    path = Path(path_s)
    tree = ast.parse(path.read_bytes(), filename=path_s)
    package = module if _is_package(path) else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".") if package else []
                keep = len(parts) - (node.level - 1)
                if keep < 0:
                    continue
                base = ".".join(parts[:keep] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if not base:
                continue
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names if a.name != "*")
    return frozenset(out)


def _parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


#: rtbench's own top-level packages (setup.py ships them). Only these count as the project: in an installed
#: wheel ``ROOT`` is site-packages, where every other distribution's packages sit beside ``harness/`` (taking
#: them all made the closure parse ≈2 300 files of numpy, dask, … for 12 s in every compare process).
OWN_PACKAGES = ("harness", "reference_tracer")


def project_packages() -> set[str]:
    """The project's top-level packages: those of :data:`OWN_PACKAGES` beside ``harness/`` (a checkout and an
    installed wheel have both; a selftest mutant tree has ``harness`` alone)."""
    return {name for name in OWN_PACKAGES if (ROOT / name / "__init__.py").is_file()}


def closure(modules: Iterable[str], follow: Iterable[str] = ()) -> dict[str, Path]:
    """Module name → file of ``modules`` and everything they import statically, transitively, restricted to
    modules whose top-level package is a project package or one of ``follow``."""
    allowed = project_packages() | set(follow)
    search = _search_path()
    #: top-level package → the search-path entry it was found in: its submodules are looked up there only (a
    #: name that is an attribute, ``from a import b``, then costs two stats instead of a scan of sys.path)
    home: dict[str, list[Path]] = {}
    found: dict[str, Path] = {}
    todo = list(modules)
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        top = name.split(".")[0]
        if top not in allowed:
            continue
        if top not in home:
            init = module_file(top, search)
            home[top] = [init.parent.parent if _is_package(init) else init.parent] if init is not None else []
        path = module_file(name, home[top])
        if path is None:  # an attribute imported with ``from a import b``, or not installed
            continue
        found[name] = path
        todo.extend(_parents(name))
        todo.extend(static_imports(path, name))
    return found


def package_modules(package: str) -> list[str]:
    """Every module of a package (its directory, recursively), found on disk."""
    init = module_file(package)
    if init is None:
        return []
    if not _is_package(init):
        return [package]
    root = init.parent
    out = []
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append(".".join([package, *parts]))
    return out


def engine_sources(package: str, subprocesses: Iterable[str] = (), sources: Iterable[str] = ()) -> dict[str, Path]:
    """Module → file of everything an engine's folder ``package`` can import (module doc)."""
    start = package_modules(package) + list(subprocesses)
    for s in sources:
        start += package_modules(s)
    follow = {package.split(".")[0]} | {s.split(".")[0] for s in sources}
    return closure(start, follow)


def display_path(path: Path) -> str:
    """``path`` relative to the project root where it is inside it (what the fingerprint hashes)."""
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)
