"""``rtbench validate``: ok lines for good files, every error of the first bad file, exit 2, no traceback."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from harness.cli import VERBS, main

ROOT = Path(__file__).resolve().parents[3]
RTBENCH = ROOT / ".venv" / "bin" / "rtbench"
GOOD = (ROOT / "scenes" / "hard-shadows.toml").read_text(encoding="utf-8")


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def bad_text() -> str:
    """Three independent errors in one file."""
    return (GOOD.replace("fov = 40.0", "fov = -1.0").replace("radius = 1.0", "radius = 0.0")
            .replace("max_depth = 1", "max_depth = 1\nbogus = 3"))


def test_good_files_print_ok(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = write(tmp_path / "a.toml", GOOD.replace('name = "hard-shadows"', 'name = "scene-a"'))
    b = write(tmp_path / "b.toml", GOOD)
    assert main(["validate", str(a), str(b)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [f"ok scene-a ({a})", f"ok hard-shadows ({b})"]


def test_directory_expands_to_sorted_toml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write(tmp_path / "z.toml", GOOD)
    write(tmp_path / "a.toml", GOOD)
    write(tmp_path / "notes.txt", "not a scene")
    assert main(["validate", str(tmp_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [f"ok hard-shadows ({tmp_path / 'a.toml'})", f"ok hard-shadows ({tmp_path / 'z.toml'})"]


def test_canonical_scenes_validate(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(ROOT / "scenes")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(list((ROOT / "scenes").glob("*.toml"))) >= 12
    assert all(line.startswith("ok ") for line in out)


def test_bad_file_exits_2_with_all_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = write(tmp_path / "1-good.toml", GOOD)
    bad = write(tmp_path / "2-bad.toml", bad_text())
    later = write(tmp_path / "3-later.toml", "broken = [")
    assert main(["validate", str(good), str(bad), str(later)]) == 2
    cap = capsys.readouterr()
    assert f"ok hard-shadows ({good})" in cap.out
    assert f"{bad}: camera.fov: expected" in cap.err
    assert f"{bad}: object[0].radius: expected a number > 0" in cap.err
    assert f"{bad}: scene.bogus: unknown key" in cap.err
    assert "3 errors" in cap.err
    assert "3-later" not in cap.out + cap.err  # stops at the first bad file
    assert "Traceback" not in cap.out + cap.err


@pytest.mark.parametrize("content, needle", [
    ("[scene\n", "not valid TOML"),
    (None, "file not found"),
])
def test_unreadable_files(tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None,
                          needle: str) -> None:
    p = tmp_path / "x.toml"
    if content is not None:
        write(p, content)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"{p}: " in err and needle in err


def test_empty_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(tmp_path)]) == 2
    assert "no *.toml" in capsys.readouterr().err


def test_no_arguments_is_usage_error() -> None:
    with pytest.raises(SystemExit) as info:
        main(["validate"])
    assert info.value.code == 2


def test_subprocess_bad_file(tmp_path: Path) -> None:
    bad = write(tmp_path / "bad.toml", bad_text())
    proc = subprocess.run([str(RTBENCH), "validate", str(bad)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr
    assert proc.stderr.count(f"{bad}: ") >= 3


def test_help_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for verb in VERBS:
        assert verb in out


@pytest.mark.parametrize("verb", list(VERBS))
def test_verb_help_exits_0(verb: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main([verb, "--help"])
    assert info.value.code == 0
    assert "usage: rtbench " + verb in capsys.readouterr().out


def test_subprocess_help() -> None:
    proc = subprocess.run([str(RTBENCH), "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "validate" in proc.stdout
