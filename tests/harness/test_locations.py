"""harness.locations: the canonical scenes and the default output, from a source tree and from an installed wheel
(a fake site-packages: the scenes as the package ``rtbench_scenes``, no pyproject.toml beside ``harness/``)."""

from __future__ import annotations

import glob
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from harness import locations

ROOT = Path(__file__).resolve().parents[2]


def _fake_tree(base: Path, name: str = "rtbench", reference: bool = True) -> Path:
    (base / "harness").mkdir(parents=True)
    if reference:
        (base / "reference_tracer").mkdir()
    (base / "pyproject.toml").write_text(f'[project]\nname = "{name}"\nversion = "9.9"\n')
    return base / "harness"


def test_this_checkout_is_its_own_source_tree_and_its_scenes_are_the_canonical_ones() -> None:
    assert locations.source_tree() == ROOT
    assert locations.canonical_scenes_dir() == ROOT / "scenes"
    assert locations.canonical_scene("hard-shadows") == ROOT / "scenes" / "hard-shadows.toml"


@pytest.mark.parametrize("name", ["no-such-scene", "", "../scenes/hard-shadows", "meshes/x", ".hidden"])
def test_canonical_scene_is_none_for_what_is_no_canonical_name(name: str) -> None:
    assert locations.canonical_scene(name) is None


def test_source_tree_needs_harness_reference_tracer_and_a_pyproject_naming_rtbench(tmp_path: Path) -> None:
    assert locations.source_tree_of(_fake_tree(tmp_path / "ok")) == tmp_path / "ok"
    assert locations.source_tree_of(_fake_tree(tmp_path / "other", name="someone-else")) is None
    assert locations.source_tree_of(_fake_tree(tmp_path / "mutant", reference=False)) is None
    site = tmp_path / "venv" / "lib" / "site-packages"
    (site / "harness").mkdir(parents=True)
    (site / "reference_tracer").mkdir()
    assert locations.source_tree_of(site / "harness") is None  # an installed wheel: no pyproject.toml


def test_an_installed_package_finds_its_scenes_by_import_spec(tmp_path: Path) -> None:
    """A site-packages layout (harness/, reference_tracer/, rtbench_scenes/ side by side, no pyproject): the child
    interpreter's canonical_scenes_dir() is the installed rtbench_scenes, not this checkout's scenes/."""
    site = tmp_path / "site"
    for pkg in ("harness", "reference_tracer"):
        (site / pkg).mkdir(parents=True)
        (site / pkg / "__init__.py").write_text("")
    (site / "harness" / "locations.py").write_bytes((ROOT / "harness" / "locations.py").read_bytes())
    (site / "rtbench_scenes" / "meshes").mkdir(parents=True)
    (site / "rtbench_scenes" / "hard-shadows.toml").write_text("")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from harness import locations as L; "
            "print(L.source_tree()); print(L.canonical_scenes_dir()); print(L.canonical_scene('hard-shadows'))")
    proc = subprocess.run([sys.executable, "-S", "-c", code, str(site)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["None", str(site / "rtbench_scenes"),
                                   str(site / "rtbench_scenes" / "hard-shadows.toml")]


def test_a_wheel_without_its_scenes_says_so(tmp_path: Path) -> None:
    site = tmp_path / "site"
    (site / "harness").mkdir(parents=True)
    (site / "harness" / "__init__.py").write_text("")
    (site / "harness" / "locations.py").write_bytes((ROOT / "harness" / "locations.py").read_bytes())
    code = "import sys; sys.path.insert(0, sys.argv[1]); from harness import locations as L; L.canonical_scenes_dir()"
    proc = subprocess.run([sys.executable, "-S", "-c", code, str(site)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=60)
    assert proc.returncode != 0
    assert "rtbench_scenes" in proc.stderr and "package data" in proc.stderr


def test_default_output_is_reports_latest_of_the_working_directory(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert locations.default_output_dir() == tmp_path / "reports" / "latest"
    assert locations.default_output_dir().is_absolute()


def test_package_data_globs_cover_every_tracked_scene_file() -> None:
    """What setuptools ships (pyproject's package-data globs of rtbench_scenes, matched as build_py does) is
    every file git tracks in scenes/: a scene added in a new subfolder or with a new suffix is in the wheel."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert config["package-dir"][locations.SCENES_PACKAGE] == "scenes"
    globs = config["package-data"][locations.SCENES_PACKAGE]
    shipped = {f for g in globs for f in glob.glob(g, root_dir=ROOT / "scenes", recursive=True)
               if (ROOT / "scenes" / f).is_file()}
    tracked = subprocess.run(["git", "ls-files", "scenes"], cwd=ROOT, capture_output=True, text=True, check=True)
    files = {str(Path(f).relative_to("scenes")) for f in tracked.stdout.split()}
    assert files and files <= shipped


def test_site_directory_is_this_interpreters_site_packages(tmp_path: Path) -> None:
    import sysconfig

    assert locations.is_site_directory(sysconfig.get_paths()["purelib"])
    assert not locations.is_site_directory(tmp_path)
    assert not locations.is_site_directory(ROOT)
