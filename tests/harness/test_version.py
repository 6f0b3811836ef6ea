"""harness.version: rtbench's own commit, never that of a repository that merely contains the installation."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from harness import results, version

ROOT = Path(__file__).resolve().parents[2]


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@example.org", *args], cwd=cwd,
                          capture_output=True, text=True, check=True).stdout.strip()


@pytest.fixture
def user_repo(tmp_path: Path) -> tuple[Path, str]:
    """A user's git repository with one commit (the one a naive ``git rev-parse HEAD`` would answer)."""
    repo = tmp_path / "user"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / "ci.sh").write_text("rtbench compare\n")
    _git(repo, "add", "ci.sh")
    _git(repo, "commit", "-qm", "user's commit")
    return repo, _git(repo, "rev-parse", "HEAD")


def _site_packages(base: Path, info: dict | None) -> Path:
    site = base / ".venv" / "lib" / "python3.11" / "site-packages"
    (site / "harness").mkdir(parents=True)
    (site / "reference_tracer").mkdir()
    if info is not None:
        (site / "harness" / version.BUILD_INFO).write_text(json.dumps(info))
    return site / "harness"


def test_this_checkout_reports_its_head() -> None:
    assert version.commit() == _git(ROOT, "rev-parse", "HEAD")
    assert results.provenance(["rtbench"], 1, 1, "local")["rtbench_commit"] == version.commit()


def test_a_wheel_inside_a_users_repository_reports_its_build_commit_not_the_users(user_repo) -> None:
    repo, users = user_repo
    built = "0123456789abcdef0123456789abcdef01234567"
    assert version.commit_of(_site_packages(repo / "a", {"commit": built, "dirty": False})) == built
    assert version.commit_of(_site_packages(repo / "b", None)) is None  # no build info: null, not the user's
    assert version.commit_of(_site_packages(repo / "c", {"commit": None, "dirty": None})) is None
    assert users != built


def test_a_wheel_in_a_venv_inside_an_rtbench_checkout_is_not_that_checkout(user_repo) -> None:
    """The checkout's top level is rtbench's (harness/, reference_tracer/, pyproject naming rtbench), but the
    running package is the venv's copy: its build info answers, not the checkout's HEAD."""
    repo, _users = user_repo
    (repo / "harness").mkdir()
    (repo / "reference_tracer").mkdir()
    (repo / "pyproject.toml").write_text('[project]\nname = "rtbench"\nversion = "0.1.0"\n')
    assert version.commit_of(repo / "harness") == _git(repo, "rev-parse", "HEAD")
    assert version.commit_of(_site_packages(repo, {"commit": "feed" * 10})) == "feed" * 10


def test_a_source_tree_inside_another_repository_has_no_commit(user_repo) -> None:
    """An unpacked sdist inside a user's repository: a source tree, but not a git checkout's top level."""
    repo, _users = user_repo
    tree = repo / "vendor" / "rtbench-0.1.0"
    (tree / "harness").mkdir(parents=True)
    (tree / "reference_tracer").mkdir()
    (tree / "pyproject.toml").write_text('[project]\nname = "rtbench"\nversion = "0.1.0"\n')
    assert version.commit_of(tree / "harness") is None
    assert version.checkout_commit(tree) is None


def test_no_git_no_commit(tmp_path: Path) -> None:
    assert version.checkout_commit(tmp_path) is None
    assert version.build_info(tmp_path) == {"commit": None, "dirty": None}
    (tmp_path / version.BUILD_INFO).write_text("not json")
    assert version.build_info(tmp_path) == {"commit": None, "dirty": None}


def test_version_is_the_checkouts_pyproject_version(tmp_path: Path) -> None:
    """Also ``harness.__version__`` (read lazily by harness/__init__.py) and ``rtbench --version``."""
    import sys
    import tomllib

    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert version.version() == expected
    assert results.provenance(["rtbench"], 1, 1, "local")["rtbench_version"] == expected
    code = "import harness, harness.cli; print(harness.__version__); harness.cli.main(['--version'])"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.stdout.split() == [expected, "rtbench", expected, f"({version.commit()[:12]})"], proc.stderr
