"""rtbench's own version and commit: what results.json's provenance (``rtbench_version``, ``rtbench_commit``) says.

=================================  =====================================  ==================================
where the running harness/ is      version                                commit
=================================  =====================================  ==================================
a source tree (``source_tree``)    its pyproject.toml                     its ``git rev-parse HEAD``, only when
                                                                          the tree is a git checkout's top level
an installed wheel                 the distribution's metadata            ``harness/_build_info.json``, written
                                                                          at build time (setup.py), or null
anything else (a mutant tree)      the distribution's metadata            the build info copied with it, or null
=================================  =====================================  ==================================

Never the commit of another repository: a virtual environment inside a user's git repository has its
site-packages inside that checkout, and ``git rev-parse HEAD`` there answers the user's commit. So git is asked
only about a tree whose top level is the parent of the running ``harness/`` and holds ``reference_tracer/``
and a pyproject.toml naming rtbench (:func:`harness.locations.source_tree`). A wheel built from an sdist, or
from a tree without git, records ``"commit": null`` (an sdist made from a checkout carries the checkout's commit).
"""

from __future__ import annotations

import json
import os
import subprocess
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import Any

from harness.locations import DISTRIBUTION, package_dir, source_tree, source_tree_of

#: Written into the wheel's ``harness/`` by setup.py's build_py: ``{"commit": str|null, "dirty": bool|null}``.
BUILD_INFO = "_build_info.json"
#: What :func:`version` says when no metadata and no pyproject.toml can be read.
UNKNOWN = "0+unknown"


def _git(tree: Path, *args: str) -> str | None:
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}  # a question must not rewrite the checkout's index
    try:
        out = subprocess.run(["git", *args], cwd=tree, capture_output=True, text=True, timeout=10, env=env)
    except (OSError, subprocess.SubprocessError):
        return None
    text = out.stdout.strip()
    return text if out.returncode == 0 and text else None


def checkout_commit(tree: Path) -> str | None:
    """``git rev-parse HEAD`` of ``tree`` when ``tree`` is the top level of its git checkout, else None (a tree
    inside someone else's repository, no git, no commit yet)."""
    top = _git(tree, "rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != Path(tree).resolve():
        return None
    return _git(tree, "rev-parse", "HEAD")


def build_info(package: Path | None = None) -> dict[str, Any]:
    """The build info recorded in the installed ``harness`` package folder ``package`` (default: the running
    one); ``{"commit": None, "dirty": None}`` when absent or unreadable."""
    try:
        data = json.loads((Path(package or package_dir()) / BUILD_INFO).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        data = {}
    commit = data.get("commit") if isinstance(data, dict) else None
    dirty = data.get("dirty") if isinstance(data, dict) else None
    return {"commit": commit if isinstance(commit, str) and commit else None,
            "dirty": dirty if isinstance(dirty, bool) else None}


def commit_of(package: Path) -> str | None:
    """The commit of the ``harness`` package folder ``package``: its source tree's HEAD (when that tree is a git
    checkout's top level), else the one recorded at build time, else None. Never a foreign repository's."""
    tree = source_tree_of(package)
    if tree is not None:
        return checkout_commit(tree)
    return build_info(package)["commit"]


@lru_cache(maxsize=1)
def version() -> str:
    """rtbench's version: a source tree's pyproject.toml (what is running), else the installed distribution's."""
    tree = source_tree()
    if tree is not None:
        try:
            found = tomllib.loads((tree / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]
            if isinstance(found, str) and found:
                return found
        except (OSError, ValueError, KeyError, TypeError):
            pass
    from importlib import metadata

    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return UNKNOWN


@lru_cache(maxsize=1)
def commit() -> str | None:
    """rtbench's commit (:func:`commit_of` the running ``harness``)."""
    return commit_of(package_dir())


def describe() -> str:
    """``0.1.0 (3f9c2e1d0b7a)``, or ``0.1.0 (commit unknown)``: for ``rtbench --version``."""
    c = commit()
    return f"{version()} ({c[:12] if c else 'commit unknown'})"
