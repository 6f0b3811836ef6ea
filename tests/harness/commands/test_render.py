"""``rtbench render``: EXR + PNG + engine inputs, size overrides, engine failures as messages."""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import harness.engines
from harness.cli import main
from harness.commands import render as render_cmd
from harness.engines.base import (
    Deviation,
    EngineInfo,
    EngineUnavailable,
    RenderError,
    RenderOutput,
    RenderSettings,
)
from harness.images import read_image
from harness.scene import Scene

ROOT = Path(__file__).resolve().parents[3]
RTBENCH = ROOT / ".venv" / "bin" / "rtbench"
SCENE = ROOT / "scenes" / "hard-shadows.toml"
Cap = pytest.CaptureFixture[str]


class FakeAdapter:
    """A cheap engine: a gradient image at the scene's size; records the settings it was given."""

    name = "reference"
    lecture_model = True
    deterministic = True
    fail: Exception | None = None
    last: dict[str, Any] = {}

    def probe(self) -> EngineInfo:
        return EngineInfo(name="fake", available=True, version="1.0", variant="numpy")

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        FakeAdapter.last = {"scene": scene, "settings": settings}
        if self.fail is not None:
            raise self.fail
        w, h = scene.camera.width, scene.camera.height
        img = np.zeros((h, w, 3), np.float32)
        img[..., 0] = np.linspace(0, 1, w)[None, :]
        img[..., 1] = np.linspace(0, 1, h)[:, None]
        return RenderOutput(image=img, timing={"render_s": 0.01, "wall_s": 0.02, "startup_s": 0.005},
                            engine=self.probe(), rays={"primary": w * h, "shadow": 7, "total": w * h + 7},
                            deviations=[Deviation("feature-x", "fake", "because", "none", ("shadow",))],
                            engine_inputs={"scene.fake": "input text"}, log="engine said hello\n")


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> type[FakeAdapter]:
    FakeAdapter.fail = None
    monkeypatch.setattr(harness.engines, "get_adapter", lambda name: FakeAdapter())
    return FakeAdapter


def test_renderer_choices_are_the_registry_names() -> None:
    parser = argparse.ArgumentParser()
    render_cmd.add_arguments(parser)
    action = next(a for a in parser._actions if a.dest == "renderer")
    assert tuple(action.choices) == harness.engines.names()


def test_render_writes_exr_png_inputs(fake: type[FakeAdapter], tmp_path: Path,
                                      capsys: Cap) -> None:
    out = tmp_path / "sub" / "hs.exr"
    rc = main(["render", str(SCENE), "--renderer", "reference", "--output", str(out), "--width", "16",
               "--height", "12", "--precision", "float32", "--samples", "2", "--max-depth", "3",
               "--threads", "1", "--timeout", "30"])
    assert rc == 0
    img = read_image(out)
    assert img.shape == (12, 16, 3) and img.dtype == np.float32
    assert float(img[0, -1, 0]) == pytest.approx(1.0)  # linear values survive (not sRGB-encoded)
    png = read_image(out.with_suffix(".png"))
    assert png.shape == (12, 16, 3)
    assert (tmp_path / "sub" / "hs.inputs" / "scene.fake").read_text() == "input text"
    assert "hello" in (tmp_path / "sub" / "hs.log").read_text()
    s: RenderSettings = fake.last["settings"]
    assert (s.precision, s.samples, s.max_depth, s.threads, s.timeout_s) == ("float32", 2, 3, 1, 30.0)
    text = capsys.readouterr().out
    for needle in ("render_s=0.010", "wall_s=0.020", "startup_s=0.005", "compile_s=-", "primary=192",
                   "shadow=7", "feature-x", str(out)):
        assert needle in text, needle


@pytest.mark.parametrize("args, size", [
    (["--scale", "0.1"], (32, 24)), (["--width", "40"], (40, 30)), (["--height", "6"], (8, 6)),
    ([], (320, 240)),
])
def test_size_overrides(fake: type[FakeAdapter], tmp_path: Path, args: list[str],
                        size: tuple[int, int]) -> None:
    out = tmp_path / "o.exr"
    assert main(["render", str(SCENE), "-r", "reference", "-o", str(out), *args]) == 0
    cam = fake.last["scene"].camera
    assert (cam.width, cam.height) == size
    assert read_image(out).shape == (size[1], size[0], 3)


def test_default_output_path(fake: type[FakeAdapter], tmp_path: Path,
                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["render", str(SCENE), "-r", "povray", "--scale", "0.05"]) == 0
    assert (tmp_path / "reports/render/hard-shadows-povray.exr").is_file()
    assert (tmp_path / "reports/render/hard-shadows-povray.png").is_file()
    assert (tmp_path / "reports/render/hard-shadows-povray.inputs/scene.fake").is_file()


def test_engine_unavailable(fake: type[FakeAdapter], tmp_path: Path, capsys: Cap) -> None:
    fake.fail = EngineUnavailable("povray not found on PATH", "apt-get install povray")
    assert main(["render", str(SCENE), "-r", "povray", "-o", str(tmp_path / "x.exr"), "--scale", "0.05"]) == 1
    err = capsys.readouterr().err
    assert "povray not found on PATH" in err and "apt-get install povray" in err
    assert not (tmp_path / "x.exr").exists()


def test_render_error(fake: type[FakeAdapter], tmp_path: Path, capsys: Cap) -> None:
    fake.fail = RenderError("Parse Error: expected a number", log="line 3: here\nline 4: Parse Error")
    assert main(["render", str(SCENE), "-r", "povray", "-o", str(tmp_path / "x.exr"), "--scale", "0.05"]) == 1
    err = capsys.readouterr().err
    assert "Parse Error: expected a number" in err and "line 4" in err and "Traceback" not in err


def test_bad_scene_exits_2(fake: type[FakeAdapter], tmp_path: Path, capsys: Cap) -> None:
    bad = tmp_path / "bad.toml"
    text = SCENE.read_text().replace("radius = 1.0", "radius = -1.0").replace("fov = 40.0", "fov = 0.0")
    bad.write_text(text)
    assert main(["render", str(bad), "-r", "reference", "-o", str(tmp_path / "x.exr")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: object[0].radius: expected" in err and f"{bad}: camera.fov: expected" in err


@pytest.mark.parametrize("args", [
    ["-o", "out.png"], ["--scale", "0.5", "--width", "10"], ["--width", "100000"],
])
def test_bad_options_exit_2(fake: type[FakeAdapter], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                            args: list[str]) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["render", str(SCENE), "-r", "reference", *args]) == 2


@pytest.mark.parametrize("args", [
    ["-r", "blender"], [], ["-r", "reference", "--samples", "0"], ["-r", "reference", "--scale", "-1"],
    ["-r", "reference", "--precision", "float16"], ["-r", "reference", "--timeout", "nan"],
])
def test_argparse_errors_exit_2(args: list[str], capsys: Cap) -> None:
    with pytest.raises(SystemExit) as info:
        main(["render", str(SCENE), *args])
    assert info.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_subprocess_bad_scene_no_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[camera]\nfov = 'wide'\n")
    cmd = [str(RTBENCH), "render", str(bad), "-r", "reference", "-o", str(tmp_path / "x.exr")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr
    assert f"{bad}: camera.fov: expected a number" in proc.stderr


def test_parser_does_not_import_heavy_engines() -> None:
    code = ("import sys, harness.cli as c; c.build_parser(); "
            "print(','.join(m for m in ('mitsuba', 'drjit', 'matplotlib', 'skimage', 'colour') "
            "if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0 and proc.stdout.strip() == ""


@pytest.mark.povray
@pytest.mark.skipif(shutil.which("povray") is None, reason="needs the povray binary")
def test_subprocess_render_povray(tmp_path: Path) -> None:
    out = tmp_path / "p.exr"
    cmd = [str(RTBENCH), "render", str(SCENE), "-r", "povray", "-o", str(out), "--width", "32",
           "--height", "24", "--threads", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert read_image(out).shape == (24, 32, 3) and out.with_suffix(".png").is_file()
    assert (tmp_path / "p.inputs" / "scene.pov").is_file(), "the generated POV-Ray scene is kept beside the image"
    assert "render_s=" in proc.stdout


@pytest.mark.skipif(importlib.util.find_spec("harness.engines.reference.adapter") is None,
                    reason="the reference adapter is not written yet")
def test_subprocess_render_reference(tmp_path: Path) -> None:
    out = tmp_path / "r.exr"
    cmd = [str(RTBENCH), "render", str(SCENE), "-r", "reference", "-o", str(out), "--width", "32", "--height",
           "24", "--threads", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    img = read_image(out)
    assert img.shape == (24, 32, 3) and np.isfinite(img).all() and img.max() > 0


def test_a_setting_the_engine_does_not_read_is_named() -> None:
    """Which engine-dependent settings an engine reads is its spec's fact (EngineSpec.settings): render names
    the options given that the chosen engine ignores, and no others."""
    import argparse

    from harness import engines
    from harness.commands.render import add_arguments, ignored_settings
    from harness.engines.spec import ENGINE_SETTINGS

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["s.toml", "-r", "povray", "--spp", "16", "--precision", "float32", "--samples", "2"])
    assert ignored_settings("povray", args) == ["--precision", "--spp"]
    assert ignored_settings("reference", args) == ["--spp"]
    assert ignored_settings("mitsuba-physical", args) == ["--precision", "--samples"]
    for name in engines.names():
        assert set(engines.spec(name).settings) <= set(ENGINE_SETTINGS), name
