"""rtbench's build hook and package list; everything else (metadata, package-dir, package-data) is in pyproject.toml.

* **Packages**: ``harness*`` and ``reference_tracer*``, and the repository's top-level ``scenes/`` folder as the
  package ``rtbench_scenes`` (pyproject.toml's ``package-dir`` maps the name; its package-data takes every file,
  subfolders too). The list is here because pyproject.toml's ``packages.find`` cannot rename a folder, and a
  ``packages`` given in both places is pyproject's alone.
* **Build info**: ``build_py`` writes ``harness/_build_info.json`` = ``{"commit", "dirty"}`` into the wheel: the
  ``git rev-parse HEAD`` of this tree when it is a git checkout's top level (``pip install .``, ``pip install
  git+URL``, ``uv build --wheel``), the commit an sdist carries (``sdist`` writes the same file into it), else
  null (a tree without git, or inside another repository). ``harness.version`` reads it. An editable install
  writes nothing: it asks the checkout's git.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

from setuptools import find_namespace_packages, setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

HERE = Path(__file__).resolve().parent
BUILD_INFO = Path("harness") / "_build_info.json"
SCENES_PACKAGE, SCENES_DIR = "rtbench_scenes", "scenes"


def _git(*args: str) -> str | None:
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}  # a build must not rewrite the checkout's index
    try:
        out = subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True, timeout=30, env=env)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def build_info() -> dict[str, object]:
    """This tree's commit (and whether tracked files differ from it), else what an sdist carries, else nulls."""
    top = _git("rev-parse", "--show-toplevel")
    commit = _git("rev-parse", "HEAD") if top and Path(top).resolve() == HERE else None
    if commit:
        status = _git("status", "--porcelain", "--untracked-files=no")
        return {"commit": commit, "dirty": bool(status) if status is not None else None}
    try:
        carried = json.loads((HERE / BUILD_INFO).read_text(encoding="utf-8"))  # this tree is an unpacked sdist
        if isinstance(carried, dict) and isinstance(carried.get("commit"), str):
            return {"commit": carried["commit"], "dirty": carried.get("dirty")}
    except (OSError, ValueError):
        pass
    return {"commit": None, "dirty": None}


def _write(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(build_info(), sort_keys=True) + "\n", encoding="utf-8")


class BuildPyWithInfo(build_py):
    def run(self) -> None:
        super().run()
        if not getattr(self, "editable_mode", False):
            _write(Path(self.build_lib) / BUILD_INFO)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = list(super().get_outputs(include_bytecode))
        if not getattr(self, "editable_mode", False):
            outputs.append(str(Path(self.build_lib) / BUILD_INFO))
        return outputs


class SdistWithInfo(sdist):
    def make_release_tree(self, base_dir: str, files: list[str]) -> None:
        super().make_release_tree(base_dir, files)
        target = Path(base_dir) / BUILD_INFO
        target.unlink(missing_ok=True)  # may be a hard link to a file of this tree
        _write(target)


def _packages() -> list[str]:
    scenes = [SCENES_PACKAGE] + [f"{SCENES_PACKAGE}.{p}" for p in find_namespace_packages(where=str(HERE / SCENES_DIR))]
    return [*find_namespace_packages(where=str(HERE), include=["harness*", "reference_tracer*"]), *scenes]


setup(packages=_packages(), cmdclass={"build_py": BuildPyWithInfo, "sdist": SdistWithInfo})
