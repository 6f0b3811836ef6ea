"""``rtbench trace``: the pixel's ray tree as text and JSON, beside every engine's value from a compare run;
bad pixels, a results directory without the scene and a conflicting size are usage errors (exit 2)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import reference_tracer as rt
from harness.cli import main
from harness.scene import load_scene

ROOT = Path(__file__).resolve().parents[3]
FAKES = ROOT / "tests" / "harness"
SCENE = ROOT / "scenes" / "hard-shadows.toml"
Cap = pytest.CaptureFixture[str]
#: FakeOneNaN's NaN pixel (column 3, row 1): the failed povray cell's worst pixel.
NAN_PIXEL = (3, 1)
#: On the floor in the sphere's shadow at 32×24.
SHADOW_PIXEL = ("10", "14")


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real compare run at 32×24: the real reference and a fake povray with one NaN pixel (a failed cell)."""
    out = tmp_path_factory.mktemp("trace") / "out"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(FAKES), env.get("PYTHONPATH", "")])
    p = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(SCENE), "--renderers",
                        "reference,povray", "--adapter=povray=fake_adapters:FakeOneNaN", "--output", str(out),
                        "--size-scale", "0.1", "--repeat", "1", "--no-report"],
                       capture_output=True, text=True, env=env, timeout=600, cwd=ROOT)
    assert p.returncode == 1, p.stdout + p.stderr  # the NaN fails the povray cell
    return out


def _reference_pixel(x: int, y: int, width: int, height: int) -> np.ndarray:
    sc = load_scene(SCENE).with_camera(width=width, height=height).to_dict()
    return rt.render(sc).image[y, x]


def test_text_trace_beside_the_engines(results: Path, capsys: Cap) -> None:
    x, y = NAN_PIXEL
    assert main(["trace", str(SCENE), "--pixel", str(x), str(y), "--results", str(results)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"trace hard-shadows pixel ({x}, {y}) of 32×24: float64, robust quadratic")
    for text in ("gen 1 primary", "miss → background (0, 0, 0)", "pixel = I = (0, 0, 0)", "rays: primary=1",
                 f"engines at ({x}, {y}) in {results}", "reference", "povray", "← the cell's worst pixel"):
        assert text in out, text
    povray = next(line for line in out.splitlines() if line.strip().startswith("povray"))
    assert "fail" in povray and "nan" in povray
    assert main(["trace", str(SCENE), "--pixel", str(x), str(y), "--results", str(results), "--json"]) == 0
    engines = {e["renderer"]: e for e in json.loads(capsys.readouterr().out)["results"]["engines"]}
    assert engines["povray"]["worst_pixel"] and engines["povray"]["value"][0] is None  # NaN → null
    assert engines["reference"]["delta"] == [0.0, 0.0, 0.0]
    assert main(["trace", str(SCENE), "--pixel", *SHADOW_PIXEL, "--results", str(results)]) == 0
    out = capsys.readouterr().out
    for text in ("hit object[1] plane 'floor'", "N_geo = (0, 1, 0)", "N (shading, faces the ray) = (0, 1, 0)",
                 "ambient I_a·ka·O_d = (0.007, 0.007, 0.007)", "S = 0  (shadow ray crosses object[0] sphere 'red' "
                 "kt 0 at t", "→ in shadow: adds nothing", "local = ambient + Σ lights = (0.007, 0.007, 0.007)"):
        assert text in out, text


def test_json_trace_equals_the_reference_image(results: Path, capsys: Cap) -> None:
    x, y = map(int, SHADOW_PIXEL)
    assert main(["trace", str(SCENE), "--pixel", str(x), str(y), "--results", str(results), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["width"], doc["height"]) == (32, 24)  # the run's size, not the scene file's
    np.testing.assert_allclose(doc["value"], _reference_pixel(x, y, 32, 24), rtol=0, atol=1e-12)
    root = doc["samples"][0]["root"]
    assert root["kind"] == "primary" and root["hit"]["object"] == 1  # the plane
    light = root["lights"][0]
    assert light["blocked"] and light["s"] == 0.0 and [b["object"] for b in light["blockers"]] == [0, 0]
    engines = {e["renderer"]: e for e in doc["results"]["engines"]}
    assert set(engines) == {"reference", "povray"} and engines["reference"]["status"] == "reference"
    np.testing.assert_allclose(engines["reference"]["value"], doc["value"], rtol=1e-6)  # float32 EXR
    assert max(map(abs, engines["reference"]["delta"])) < 1e-6
    assert not doc["results"]["scene_changed"]
    assert doc["settings"]["precision"] == "float64" and doc["settings"]["samples"] == 1


def test_options_change_the_traced_pixel(capsys: Cap) -> None:
    """Without --results: the scene's own size, or render's size options; samples n traces n×n rays."""
    assert main(["trace", str(SCENE), "--pixel", "5", "4", "--width", "16", "--height", "12", "--samples", "2",
                 "--precision", "float32", "--offset", "fixed", "--quadratic", "textbook", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["samples"]) == 4 and doc["rays"]["primary"] == 4
    sc = load_scene(SCENE).with_camera(width=16, height=12).to_dict()
    img = rt.render(sc, samples=2, precision="float32", offset="fixed", quadratic="textbook").image
    np.testing.assert_allclose(np.asarray(doc["value"], np.float32), img[4, 5], rtol=1e-6, atol=1e-7)
    assert doc["settings"] | {"precision": "float32", "offset": "fixed", "quadratic": "textbook"} == doc["settings"]


@pytest.mark.parametrize("pixel", [("320", "0"), ("0", "240"), ("-1", "5")])
def test_bad_pixel_exits_2_naming_the_option(pixel: tuple[str, str], capsys: Cap) -> None:
    assert main(["trace", str(SCENE), "--pixel", *pixel]) == 2
    err = capsys.readouterr().err
    assert f"--pixel {pixel[0]} {pixel[1]}: outside the 320×240 image of hard-shadows" in err
    assert "X in 0..319, Y in 0..239" in err


def test_non_integer_pixel_exits_2(capsys: Cap) -> None:
    with pytest.raises(SystemExit) as info:
        main(["trace", str(SCENE), "--pixel", "a", "0"])
    assert info.value.code == 2 and "--pixel" in capsys.readouterr().err


def test_pixel_outside_the_runs_size_exits_2(results: Path, capsys: Cap) -> None:
    assert main(["trace", str(SCENE), "--pixel", "40", "3", "--results", str(results)]) == 2
    assert "--pixel 40 3: outside the 32×24 image" in capsys.readouterr().err


def test_results_without_the_scene_exits_2(results: Path, capsys: Cap) -> None:
    other = ROOT / "scenes" / "glass-sphere.toml"
    assert main(["trace", str(other), "--pixel", "1", "1", "--results", str(results)]) == 2
    err = capsys.readouterr().err
    assert f"--results {results}: results.json has no scene 'glass-sphere' (scenes there: hard-shadows)" in err


def test_results_dir_without_results_json_exits_2(tmp_path: Path, capsys: Cap) -> None:
    assert main(["trace", str(SCENE), "--pixel", "1", "1", "--results", str(tmp_path)]) == 2
    assert f"--results {tmp_path}: no results.json" in capsys.readouterr().err


def test_size_other_than_the_runs_exits_2(results: Path, capsys: Cap) -> None:
    assert main(["trace", str(SCENE), "--pixel", "1", "1", "--results", str(results), "--width", "64"]) == 2
    assert "the --results run rendered hard-shadows at 32×24" in capsys.readouterr().err


def test_the_report_records_the_failed_cells_worst_pixel_trace(results: Path) -> None:
    """The report's pixel inspector data holds the trace of the failed povray cell's worst pixel."""
    from harness.report import build_report

    build_report(results)
    text = (results / "pixels" / "scene-hard-shadows.js").read_text(encoding="utf-8")
    data = json.loads(text[text.index("] = ") + 4:-2])
    (worst,) = data["worst"]
    assert worst["renderer"] == "povray" and worst["pixel"] == list(NAN_PIXEL) and worst["trace_note"] == ""
    assert worst["trace"].startswith(f"trace hard-shadows pixel ({NAN_PIXEL[0]}, {NAN_PIXEL[1]}) of 32×24: float64")
    assert "miss → background (0, 0, 0)" in worst["trace"]
    assert worst["values"]["povray"][0] == "nan"


def test_trace_through_a_transmissive_open_cylinder_equals_the_kernel(capsys: Cap) -> None:
    """open-cylinders at 80×60: pixel (52, 26) enters the ior-1 cylinder's near wall, leaves through its far wall
    (the same object: the open surface's self-hit rule) and lands on the floor; pixel (24, 34) sees the orange
    cylinder's inside (leaving). The traced value is the kernel's pixel to 1e-12."""
    scene = ROOT / "scenes" / "open-cylinders.toml"
    ref = rt.render(load_scene(scene).with_camera(width=80, height=60).to_dict()).image
    for (x, y), kinds in (((52, 26), [("cylinder", True), ("cylinder", False), ("polygon", True)]),
                          ((24, 34), [("cylinder", False)])):
        assert main(["trace", str(scene), "--pixel", str(x), str(y), "--width", "80", "--height", "60",
                     "--json"]) == 0
        doc = json.loads(capsys.readouterr().out)
        np.testing.assert_allclose(doc["value"], ref[y, x], rtol=0, atol=1e-12)
        node, seen = doc["samples"][0]["root"], []
        while node is not None:
            seen.append((node["hit"]["kind"], node["hit"]["entering"]))
            node = node["children"][0] if node["children"] else None
        assert seen == kinds
