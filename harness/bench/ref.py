"""The throughput gate's baseline: a commit, and its ``reference_tracer`` tree materialised from git.

``harness/bench/baseline.toml`` names the baseline commit (``ref``). The gate does not compare against numbers
recorded on some machine: it checks out that commit's ``reference_tracer/`` and times it beside the working
tree on the machine it runs on (see :mod:`harness.bench.gate`).

Materialisation (:func:`materialise`): ``git archive REF reference_tracer`` extracted into
``<cache>/trees/<tree id>/reference_tracer/``, where ``<tree id>`` is the first 16 hex digits of git's object
id of that tree (a content hash: two commits with the same kernels share one directory), every file and folder
with the fixed mtime :data:`FIXED_MTIME`. Numba keys its on-disk cache on a source file's path, size and
mtime, so with ``NUMBA_CACHE_DIR=<cache>/numba/<tree id>`` the base's compiled kernels are reused by every later
run on this machine (the first run pays the compile). The directory is written under a temporary name and
renamed into place, so an interrupted run leaves nothing half-written. ``<cache>`` is ``$RTBENCH_CACHE_DIR``,
else ``$XDG_CACHE_HOME/rtbench``, else ``~/.cache/rtbench`` — outside the clone.

Only a git checkout of rtbench has the history (:func:`is_checkout`): an installed rtbench (a wheel in
site-packages) cannot read a baseline commit, and says so (exit 2; ``rtbench bench --no-base`` times the
installed kernels without one, and runs no git).

When the checkout's own ``reference_tracer/`` is byte-identical to the base's (:func:`same_sources`: the ref was
moved to the last kernel change, so every later commit has the same kernels), ``rtbench bench`` runs the base
processes from the checkout instead, with the checkout's numba cache: the same code, compiled once. Head and
base are still separate processes timed in interleaved rounds (an A/A comparison until the kernels change).
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import tarfile
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path

#: the directory holding ``harness/`` and ``reference_tracer/`` (the git checkout whose history holds the ref)
ROOT = Path(__file__).resolve().parents[2]
BASELINE_FILE = Path(__file__).resolve().parent / "baseline.toml"
#: 2001-09-09 01:46:40 UTC: any fixed value works; numba compares the mtime it stored with the file's
FIXED_MTIME = 1_000_000_000
PACKAGE = "reference_tracer"


class BaselineRefError(RuntimeError):
    """The baseline commit cannot be found or read (the message says what to do); ``rtbench bench`` exits 2."""


@dataclass(frozen=True)
class BaseTree:
    """A materialised baseline: ``ref`` as written, ``commit`` (full hash), ``tree_id`` (16 hex digits of the
    ``reference_tracer`` tree), ``path`` (the directory that contains ``reference_tracer/``)."""

    ref: str
    commit: str
    tree_id: str
    path: Path
    subject: str


def cache_root() -> Path:
    """Where rtbench keeps per-machine state: ``$RTBENCH_CACHE_DIR``, ``$XDG_CACHE_HOME/rtbench`` or
    ``~/.cache/rtbench`` — absolute (a relative variable is taken from the working directory), since the bench
    workers that use it run in another one."""
    if os.environ.get("RTBENCH_CACHE_DIR"):
        return Path(os.environ["RTBENCH_CACHE_DIR"]).expanduser().absolute()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return ((Path(xdg) if xdg else Path.home() / ".cache") / "rtbench").expanduser().absolute()


def numba_cache_root() -> Path:
    """The numba caches of materialised trees: ``<cache>/numba/<tree id>``."""
    return cache_root() / "numba"


def is_checkout(repo: Path = ROOT) -> bool:
    """Whether ``repo`` is the top of a git work tree (it has ``.git``: a directory in a clone, a file in a linked
    worktree) — decided without running git. False for an installed rtbench, whose ``ROOT`` is site-packages,
    even when the virtual environment sits inside some other repository."""
    return (Path(repo) / ".git").exists()


def _not_a_checkout(repo: Path, ref: str) -> BaselineRefError:
    return BaselineRefError(
        f"{repo} is not a git checkout of rtbench (an installed rtbench has no history), so the baseline commit "
        f"{ref!r} cannot be read: comparing against a commit (the default base, or --compare-ref) needs a git "
        "clone of rtbench, with rtbench run from it (pip install -e .); --no-base times the installed kernels "
        "without a base and needs no git")


def read_baseline_ref(path: Path = BASELINE_FILE) -> str:
    """The ``ref`` of a baseline file (``BaselineRefError`` naming the file and field when it is bad)."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise BaselineRefError(f"{path}: not found (it names the baseline commit: ref = \"<commit>\")") from exc
    except tomllib.TOMLDecodeError as exc:
        raise BaselineRefError(f"{path}: not valid TOML: {exc}") from exc
    ref = data.get("ref")
    if not isinstance(ref, str) or not ref.strip():
        raise BaselineRefError(f"{path}: ref: expected a commit (a non-empty string), got {ref!r}")
    return ref.strip()


def _git(*args: str, repo: Path = ROOT, text: bool = True) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=text, timeout=120)
    except FileNotFoundError as exc:
        raise BaselineRefError("git is not installed: the gate materialises the baseline commit from git "
                               "(apt-get install git)") from exc


def resolve(ref: str, repo: Path = ROOT) -> tuple[str, str]:
    """``(full commit hash, subject line)`` of ``ref`` in ``repo``'s history (``repo`` must be a checkout)."""
    if not is_checkout(repo):
        raise _not_a_checkout(repo, ref)
    inside = _git("rev-parse", "--is-inside-work-tree", repo=repo)
    if inside.returncode != 0:
        raise _not_a_checkout(repo, ref)
    proc = _git("rev-parse", "--verify", "--quiet", f"{ref}^{{commit}}", repo=repo)
    if proc.returncode != 0:
        shallow = _git("rev-parse", "--is-shallow-repository", repo=repo).stdout.strip() == "true"
        hint = ("this clone is shallow: `git fetch --unshallow` brings the history" if shallow else
                "fetch the history that contains it, or move the ref (harness/bench/baseline.toml)")
        raise BaselineRefError(f"baseline commit {ref!r} is not in this clone's history ({hint})")
    commit = proc.stdout.strip()
    subject = _git("log", "-1", "--format=%s", commit, repo=repo).stdout.strip()
    return commit, subject


def tree_id(commit: str, repo: Path = ROOT) -> str:
    """The first 16 hex digits of git's object id of ``commit``'s ``reference_tracer`` tree."""
    proc = _git("rev-parse", "--verify", "--quiet", f"{commit}:{PACKAGE}", repo=repo)
    if proc.returncode != 0:
        raise BaselineRefError(f"baseline commit {commit[:12]} has no {PACKAGE}/ directory")
    return proc.stdout.strip()[:16]


def _fix_mtimes(top: Path) -> None:
    for dirpath, _dirnames, filenames in os.walk(top):
        for name in filenames:
            os.utime(Path(dirpath) / name, (FIXED_MTIME, FIXED_MTIME))
        os.utime(dirpath, (FIXED_MTIME, FIXED_MTIME))


def materialise(ref: str, repo: Path = ROOT, root: Path | None = None) -> BaseTree:
    """Check out ``ref``'s ``reference_tracer/`` into the stable cache directory (see the module docstring)."""
    commit, subject = resolve(ref, repo)
    tid = tree_id(commit, repo)
    trees = (root or cache_root()) / "trees"
    target = trees / tid
    marker = target / ".complete"
    if marker.is_file():
        return BaseTree(ref, commit, tid, target, subject)
    trees.mkdir(parents=True, exist_ok=True)
    proc = _git("archive", "--format=tar", commit, PACKAGE, repo=repo, text=False)
    if proc.returncode != 0:
        raise BaselineRefError(f"git archive {commit[:12]} {PACKAGE} failed: "
                               f"{proc.stderr.decode(errors='replace').strip()}")
    tmp = Path(tempfile.mkdtemp(prefix=f".{tid}-", dir=trees))
    try:
        with tarfile.open(fileobj=io.BytesIO(proc.stdout)) as tar:
            tar.extractall(tmp, filter="data")
        _fix_mtimes(tmp)
        (tmp / ".complete").write_text(f"{commit}\n", encoding="utf-8")
        try:
            tmp.rename(target)
        except OSError:  # another run put it there first: use theirs
            if not marker.is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return BaseTree(ref, commit, tid, target, subject)


#: not sources: the caches numba and Python write beside them
_CACHE_SUFFIXES = (".pyc", ".pyo", ".nbi", ".nbc")


def package_files(tree: Path) -> dict[str, bytes]:
    """Relative path → content of every file of ``tree``'s ``reference_tracer/``, caches excluded."""
    top = Path(tree) / PACKAGE
    out: dict[str, bytes] = {}
    for dirpath, dirnames, filenames in os.walk(top):
        dirnames[:] = [d for d in dirnames if d != "__pycache__"]
        for name in filenames:
            if not name.endswith(_CACHE_SUFFIXES):
                path = Path(dirpath) / name
                out[path.relative_to(top).as_posix()] = path.read_bytes()
    return out


def same_sources(base: Path, head: Path) -> bool:
    """Whether two trees hold byte-identical ``reference_tracer/`` packages (then the base can run from the
    head's tree and its numba cache: the same code, compiled once)."""
    return package_files(base) == package_files(head)


def head_commit(repo: Path = ROOT) -> tuple[str | None, bool]:
    """``(HEAD's full hash or None, whether reference_tracer/ differs from it)`` — for the history record. An
    installed rtbench (not a checkout: no git is run) gives its wheel's build commit (harness.version), a
    machine without git ``(None, False)``."""
    if not is_checkout(repo):
        from harness.version import commit

        return commit(), False  # an installed rtbench: the commit its wheel was built from (or None)
    try:
        proc = _git("rev-parse", "HEAD", repo=repo)
    except BaselineRefError:  # git is not installed
        return None, False
    if proc.returncode != 0:
        return None, True
    dirty = _git("status", "--porcelain", "--", PACKAGE, repo=repo).stdout.strip() != ""
    return proc.stdout.strip(), dirty
