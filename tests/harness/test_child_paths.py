"""harness/child_paths.py: every path a child process is handed is absolute."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from harness.child_paths import absolute_search_path, with_search_path_first


def test_relative_and_empty_entries_become_the_parents_directories(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    got = absolute_search_path(os.pathsep.join(["src", "", "/abs/lib"])).split(os.pathsep)
    assert got == [str(tmp_path / "src"), str(tmp_path), "/abs/lib"]
    assert absolute_search_path(None) == "" and absolute_search_path("") == ""


def test_with_search_path_first_puts_its_entries_first_and_keeps_the_old_ones_absolute(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    env = with_search_path_first({"PYTHONPATH": "."}, "tree", tmp_path / "root")
    assert env["PYTHONPATH"].split(os.pathsep) == [str(tmp_path / "tree"), str(tmp_path / "root"), str(tmp_path)]
    assert with_search_path_first({}, "t")["PYTHONPATH"] == str(tmp_path / "t")


def test_the_selftest_child_env_makes_an_inherited_relative_pythonpath_absolute(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from harness.mutations.tree import child_env

    monkeypatch.chdir(tmp_path)
    env = child_env(tmp_path / "tree", tmp_path / "root", base={"PYTHONPATH": "lib"})
    assert env["PYTHONPATH"].split(os.pathsep)[-1] == str(tmp_path / "lib")
