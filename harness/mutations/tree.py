"""Patched copies of ``harness/`` that a whole ``rtbench compare`` run imports (the mutant trees).

A cell renders in a spawned worker process and Mitsuba in a persistent subprocess of that worker, so a bug
patched into the selftest's own memory would reach neither. Instead a mutant is a directory holding a complete,
patched copy of the ``harness`` package; a run puts it first on ``PYTHONPATH`` (:func:`child_env`), which every
process of the run inherits: the CLI, its ``spawn`` workers (fresh interpreters with the parent's environment)
and the Mitsuba worker (``harness.engines.mitsuba.runner`` prepends the *imported* harness's parent, i.e. the
mutant tree, to the ``PYTHONPATH`` it passes on). The reference tracer is not copied: ``reference_tracer`` is
found where the running rtbench has it (:func:`source_root`), with its numba cache: a source checkout, or the
site-packages of an installed wheel (which a child of this interpreter has on ``sys.path`` already), so a
selftest needs no repository.

Trees live in ``<rtbench cache>/mutants-harness/<digest>/`` where the digest is the SHA-256 of the patched
files: a rerun reuses the directory, and a changed source or patch makes a new one (trees unused for a week are
pruned, :func:`prune_trees`). Every patch must apply
exactly once (:class:`PatchError` otherwise): a patch that no longer matches the source is a stale mutant,
never a silently clean one.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path

from harness.child_paths import with_search_path_first
from harness.mutations.catalogue import Patch

#: Subdirectory of the rtbench cache (``harness.bench.ref.cache_root``) holding the trees.
CACHE_SUBDIR = "mutants-harness"
#: Trees unused for this many days are removed by :func:`prune_trees` (run at the end of every selftest).
PRUNE_AGE_DAYS = 7.0
_SKIP_DIRS = {"__pycache__"}
#: Not copied: the selftest's own package (no compare run imports it), so editing the catalogue keeps the trees.
_SKIP_PACKAGES = ("harness/mutations",)


class PatchError(ValueError):
    """A patch that does not apply exactly once (the message names the file, the text and the count)."""


def source_root() -> Path:
    """The directory holding the running ``harness`` package (the trees' source) and ``reference_tracer``: a
    source checkout, or an installed wheel's site-packages."""
    return Path(__file__).resolve().parents[2]


def pythonpath_parts(tree: Path, root: Path | None = None) -> list[str]:
    """What a child that must import ``tree``'s harness puts first on ``PYTHONPATH``: the tree, then ``root``
    (``reference_tracer``'s home) unless it is a site-packages directory of this interpreter (an installed
    wheel: the child has it on ``sys.path`` already, after the standard library and with its ``.pth`` files;
    on ``PYTHONPATH`` it would come before the standard library)."""
    from harness.locations import is_site_directory

    home = Path(root) if root is not None else source_root()
    return [str(tree)] + ([] if is_site_directory(home) else [str(home)])


def _harness_files(root: Path) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    base = root / "harness"
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = sorted(d for d in dirnames if d not in _SKIP_DIRS)
        for name in filenames:
            if name.endswith((".pyc", ".pyo")):
                continue
            path = Path(dirpath) / name
            rel = path.relative_to(root).as_posix()
            if not rel.startswith(_SKIP_PACKAGES):
                out[rel] = path.read_bytes()
    return out


def apply_patches(files: Mapping[str, bytes], patches: Iterable[Patch]) -> dict[str, bytes]:
    """``files`` (relative path → content) with every patch applied; each must match exactly once."""
    out = dict(files)
    for p in patches:
        if not p.file.startswith("harness/"):
            raise PatchError(f"patch of {p.file}: only files under harness/ can be patched")
        if p.file not in out:
            raise PatchError(f"patch of {p.file}: no such file in harness/")
        text = out[p.file].decode("utf-8")
        count = text.count(p.old)
        if count != 1:
            raise PatchError(f"patch of {p.file} must apply exactly once, but {p.old!r} occurs {count} times")
        out[p.file] = text.replace(p.old, p.new).encode("utf-8")
    return out


def digest(files: Mapping[str, bytes]) -> str:
    """16 hex digits of the SHA-256 of the files' paths and contents (the tree's directory name)."""
    h = hashlib.sha256()
    for rel in sorted(files):
        h.update(rel.encode() + b"\0" + hashlib.sha256(files[rel]).digest())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    from harness.bench.ref import cache_root

    return cache_root() / CACHE_SUBDIR


def mutant_tree(patches: Iterable[Patch], root: Path | None = None, cache: Path | None = None) -> Path:
    """The directory of a copy of ``root``'s ``harness/`` with ``patches`` applied (no patches: the clean copy),
    created once (atomically: a ``.complete`` marker, written last) and reused afterwards."""
    root = Path(root) if root is not None else source_root()
    files = apply_patches(_harness_files(root), patches)
    tree = (Path(cache) if cache is not None else cache_dir()) / digest(files)
    if (tree / ".complete").is_file():
        (tree / ".complete").touch()  # last use, for prune_trees
        return tree
    tmp = tree.with_name(f"{tree.name}.tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    for rel, data in files.items():
        dst = tmp / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(data)
    (tmp / ".complete").write_text("\n")
    try:
        tmp.rename(tree)
    except OSError:  # another process finished the same tree first: keep theirs
        shutil.rmtree(tmp, ignore_errors=True)
        if not (tree / ".complete").is_file():
            raise
    return tree


def prune_trees(keep: Iterable[Path], max_age_days: float = PRUNE_AGE_DAYS, cache: Path | None = None) -> int:
    """Remove the trees of ``cache`` not in ``keep`` and unused for ``max_age_days`` (each source edit makes a new
    set of ~1 MB trees; another checkout's recent trees stay); how many were removed."""
    import time

    base = Path(cache) if cache is not None else cache_dir()
    keep_names = {Path(k).name for k in keep}
    limit = time.time() - max_age_days * 86400.0
    removed = 0
    for d in base.glob("*") if base.is_dir() else ():
        marker = d / ".complete"
        if d.name in keep_names or not d.is_dir() or (marker.is_file() and marker.stat().st_mtime > limit):
            continue
        if not marker.is_file() and d.stat().st_mtime > limit:  # being built right now
            continue
        shutil.rmtree(d, ignore_errors=True)
        removed += 1
    return removed


def child_env(tree: Path, root: Path | None = None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment of a process that must import ``tree``'s harness: ``PYTHONPATH = tree [: root] [: old]``
    (:func:`pythonpath_parts`; ``root`` supplies ``reference_tracer``)."""
    env = dict(os.environ if base is None else base)
    return with_search_path_first(env, *pythonpath_parts(tree, root))
