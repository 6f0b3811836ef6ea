"""Where rtbench's own files are and where its outputs go: one answer for a source checkout and for an installed wheel.

============================  ==========================================  =========================================
question                      source checkout (editable or PYTHONPATH)    installed wheel (site-packages)
============================  ==========================================  =========================================
:func:`source_tree`           the checkout (holds harness/, pyproject)    None
:func:`canonical_scenes_dir`  the checkout's ``scenes/``                  ``site-packages/rtbench_scenes/``
:func:`default_output_dir`    ``./reports/latest`` of the working directory, in both (never the package's folder)
============================  ==========================================  =========================================

The repository's top-level ``scenes/`` folder is the package data ``rtbench_scenes`` of the wheel (setup.py maps
the name to the folder; pyproject.toml's package-data globs take every file of it, subfolders included), found
by its import spec. A mutant tree of the selftest (a copy of ``harness/`` alone) is no source tree:
it finds the scenes the way the installation it runs beside does.
"""

from __future__ import annotations

import tomllib
from functools import lru_cache
from pathlib import Path

#: The import name of the canonical scenes in a wheel (the repository's ``scenes/`` folder).
SCENES_PACKAGE = "rtbench_scenes"
#: The distribution name a source tree's pyproject.toml must declare.
DISTRIBUTION = "rtbench"
#: The default results directory, relative to the working directory.
DEFAULT_OUTPUT = Path("reports") / "latest"
#: One phrase for every verb's ``--help``.
DEFAULT_OUTPUT_HELP = "./reports/latest of the working directory"

_PACKAGE_DIR = Path(__file__).resolve().parent


def package_dir() -> Path:
    """The directory of the running ``harness`` package."""
    return _PACKAGE_DIR


@lru_cache(maxsize=1)
def source_tree() -> Path | None:
    """The rtbench source tree whose ``harness/`` is running (:func:`source_tree_of` this package), or None."""
    return source_tree_of(_PACKAGE_DIR)


def source_tree_of(package: Path) -> Path | None:
    """The parent of the ``harness`` package folder ``package`` when it also holds ``reference_tracer/`` and a
    pyproject.toml naming the distribution ``rtbench``: a source tree. None for an installed wheel
    (site-packages has no pyproject.toml, even when a virtual environment sits inside an rtbench checkout) and
    for a selftest mutant tree (no reference_tracer/ beside)."""
    root = Path(package).parent
    if not (root / "reference_tracer").is_dir():
        return None
    try:
        project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8")).get("project", {})
    except (OSError, ValueError):
        return None
    return root if isinstance(project, dict) and project.get("name") == DISTRIBUTION else None


def canonical_scenes_dir() -> Path:
    """The folder of the canonical scenes: a source tree's ``scenes/``, else the installed ``rtbench_scenes``.
    FileNotFoundError (naming both places) when neither exists: a wheel built without its package data."""
    tree = source_tree()
    if tree is not None and (tree / "scenes").is_dir():
        return tree / "scenes"
    import importlib.util

    try:  # the spec, not importlib.resources.files: a folder without __init__.py is a namespace package, whose
        spec = importlib.util.find_spec(SCENES_PACKAGE)  # files() is no real path before Python 3.12
    except (ImportError, ValueError):
        spec = None
    for location in (spec.submodule_search_locations or []) if spec is not None else []:
        if Path(location).is_dir():
            return Path(location)
    if tree is not None:
        raise FileNotFoundError(f"the canonical scenes: neither {tree / 'scenes'} exists nor is the package "
                                f"{SCENES_PACKAGE!r} installed")
    raise FileNotFoundError(f"the canonical scenes are not installed: no package {SCENES_PACKAGE!r} (rtbench at "
                            f"{_PACKAGE_DIR} was installed without its package data)")


def canonical_scene(name: str) -> Path | None:
    """The canonical scene file named ``name`` (its file stem, e.g. ``hard-shadows``; a ``.toml`` first), or None."""
    if not name or "/" in name or "\\" in name or name.startswith("."):
        return None
    try:
        folder = canonical_scenes_dir()
    except FileNotFoundError:
        return None
    hits = sorted((p for p in folder.glob(f"{name}.*") if p.is_file() and p.stem == name),
                  key=lambda p: (p.suffix != ".toml", p.name))
    return hits[0] if hits else None


def default_output_dir() -> Path:
    """``./reports/latest`` of the working directory, absolute (a child process started elsewhere gets the same
    folder): the default ``--output`` of every verb that writes results."""
    return Path.cwd() / DEFAULT_OUTPUT


def is_site_directory(path: str | Path) -> bool:
    """Whether ``path`` is one of this interpreter's site-packages directories (where an installed wheel lives):
    a child process of this interpreter has it on ``sys.path`` already, with its ``.pth`` files processed."""
    import site

    dirs = [*getattr(site, "getsitepackages", list)(), getattr(site, "getusersitepackages", str)()]
    try:
        target = Path(path).resolve()
    except OSError:
        return False
    return any(Path(d).resolve() == target for d in dirs if d)
