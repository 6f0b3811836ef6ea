"""``rtbench scenes`` (where the canonical scenes are, and which), and the scene arguments of compare and sweep:
a canonical scene by name, every canonical scene by default."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from harness.commands import scenes as scenes_verb
from harness.commands.inputs import UsageError, resolve_suite_inputs, scene_argument
from harness.locations import canonical_scenes_dir
from harness.scene import collect_scene_files

ROOT = Path(__file__).resolve().parents[3]


def rtbench(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


def test_scenes_prints_the_folder_and_every_scene_file(tmp_path: Path) -> None:
    p = rtbench("scenes", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    files = collect_scene_files([ROOT / "scenes"])
    assert lines[0] == f"canonical scenes: {ROOT / 'scenes'} ({len(files)})"
    listed = {line.split()[0]: line.split()[1] for line in lines[1:]}
    assert listed == {f.stem: f.name for f in files}  # the canonical scenes' names are their file stems
    assert "320×240" in p.stdout and "One sphere on a plane" in p.stdout


def test_scenes_path_and_json(tmp_path: Path) -> None:
    p = rtbench("scenes", "--path", cwd=tmp_path)
    assert p.returncode == 0 and p.stdout.strip() == str(ROOT / "scenes")
    p = rtbench("scenes", "--json", cwd=tmp_path)
    doc = json.loads(p.stdout)
    assert doc["dir"] == str(ROOT / "scenes")
    assert [e["path"] for e in doc["scenes"]] == [str(f) for f in collect_scene_files([ROOT / "scenes"])]
    hard = next(e for e in doc["scenes"] if e["name"] == "hard-shadows")
    assert hard["file"] == "hard-shadows.toml" and (hard["width"], hard["height"]) == (320, 240)


def test_a_scene_that_cannot_be_read_is_listed_with_its_error(tmp_path: Path) -> None:
    (tmp_path / "ok.toml").write_text('[scene]\nname = "fine"\ndescription = "d"\n[camera]\nwidth = 8\nheight = 6\n')
    (tmp_path / "bad.toml").write_text("[scene\n")
    (tmp_path / "rtbench.toml").write_text("[engines]\n")  # the project file is no scene
    got = {e["file"]: e for e in scenes_verb.listing(tmp_path)}
    assert set(got) == {"ok.toml", "bad.toml"}
    assert (got["ok.toml"]["name"], got["ok.toml"]["width"], got["ok.toml"]["height"]) == ("fine", 8, 6)
    assert "cannot read the file" in got["bad.toml"]["error"]


def test_help_says_what_the_verb_does(tmp_path: Path) -> None:
    p = rtbench("scenes", "--help", cwd=tmp_path)
    assert p.returncode == 0 and "--path" in p.stdout and "rtbench_scenes" in p.stdout
    assert "scenes" in rtbench("--help", cwd=tmp_path).stdout


def _suite_args(*scenes: str) -> argparse.Namespace:
    return argparse.Namespace(executor="local", adapter=[], scenes=list(scenes))


def test_compare_and_sweep_default_to_every_canonical_scene_and_take_one_by_name(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # not the checkout: the default must not depend on the working directory
    _adapters, files = resolve_suite_inputs(_suite_args())
    assert files == collect_scene_files([canonical_scenes_dir()])
    _adapters, files = resolve_suite_inputs(_suite_args("hard-shadows", "glass-sphere"))
    assert files == [ROOT / "scenes" / "hard-shadows.toml", ROOT / "scenes" / "glass-sphere.toml"]
    (tmp_path / "hard-shadows").mkdir()  # a path that exists wins over the canonical name
    assert scene_argument("hard-shadows") == "hard-shadows"
    with pytest.raises(UsageError, match="hard-shadow: file not found .*rtbench scenes"):
        resolve_suite_inputs(_suite_args("hard-shadow"))
