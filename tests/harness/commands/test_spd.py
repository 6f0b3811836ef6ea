"""``rtbench spd NAME [--size N] [-o FILE.nff]`` and ``rtbench spd --list``: output, defaults, usage errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from harness import cli, spd

FIXTURES = Path(__file__).resolve().parents[1] / "spd" / "fixtures"


def test_stdout_without_output_file(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["spd", "tree", "--size", "3"]) == 0
    assert capsys.readouterr().out == (FIXTURES / "tree-s3-r1-c.nff").read_text()


def test_output_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.nff"
    assert cli.main(["spd", "mount", "-s", "2", "-o", str(out)]) == 0
    assert out.read_text() == (FIXTURES / "mount-s2-r1-c.nff").read_text()
    assert capsys.readouterr().out == ""


def test_default_size_is_the_tables(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["spd", "teapot"]) == 0
    assert spd.count_primitives(capsys.readouterr().out) == 9264


@pytest.mark.parametrize("argv", [["spd", "mount", "--size", "8"], ["spd", "tetra", "--size", "0"],
                                  ["spd", "balls", "-s", "99"]])
def test_size_outside_the_range_is_exit_2_naming_it(argv: list[str], tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([*argv, "-o", str(tmp_path / "x.nff")]) == 2
    err = capsys.readouterr().err
    db = spd.database(argv[1])
    assert f"{db.MIN_SIZE}..{db.MAX_SIZE}" in err and argv[1] in err
    assert not (tmp_path / "x.nff").exists()


@pytest.mark.parametrize("argv", [["spd"], ["spd", "nosuch"], ["spd", "tree", "--size", "x"],
                                  ["spd", "tree", "-o", "/nonexistent-dir/t.nff"]])
def test_usage_errors_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    assert rc == 2
    assert capsys.readouterr().err


def test_list_and_help_name_every_database() -> None:
    listing = subprocess.run([sys.executable, "-m", "harness.cli", "spd", "--list"], capture_output=True,
                             text=True, timeout=60)
    assert listing.returncode == 0
    names = [line.split()[0] for line in listing.stdout.splitlines()]
    assert names == list(spd.DATABASES)
    assert "teapot   default 12" in listing.stdout
    helptext = subprocess.run([sys.executable, "-m", "harness.cli", "spd", "--help"], capture_output=True,
                              text=True, timeout=60).stdout
    for name, db in spd.DATABASES.items():
        assert name in helptext and f"{db.MIN_SIZE}..{db.MAX_SIZE}" in helptext
    assert "9264" in helptext and "8196" in helptext
