"""The command engine's adapter with real programs (tests/harness/engines/command/toy_program.py run by the
interpreter): placeholders, outputs, supersampling, timings, and every failure an ``error`` with the
program's stderr."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from harness.engines.base import EngineUnavailable, RenderError, RenderSettings
from harness.engines.command.adapter import CommandAdapter, expand, parse_render_s
from harness.engines.command.outputs import read_pfm
from harness.engines.command.project import parse_project
from harness.images import srgb_decode
from harness.scene import load_scene

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[3]
TOY = HERE / "toy_program.py"
SCENE = ROOT / "scenes" / "hard-shadows.toml"


def small_scene(w: int = 8, h: int = 6, samples: int = 1):
    return load_scene(SCENE).with_camera(width=w, height=h, samples=samples)


def adapter(mode: str, output: str = "pfm", **extra) -> CommandAdapter:
    decl = {"command": [sys.executable, str(TOY), mode, "{output}", "{width}", "{height}", "{scene}"],
            "output": output, **extra}
    (engine,) = parse_project({"engines": {"toy": decl}}, "test.toml", HERE)
    return CommandAdapter(**engine.to_dict())


def toy_image(w: int, h: int) -> np.ndarray:
    x = np.arange(w)[None, :] / w
    y = np.arange(h)[:, None] / h
    return np.stack(np.broadcast_arrays(x, y, np.full((h, w), 0.25)), axis=-1).astype(np.float32)


def test_expand_fills_placeholders_inside_arguments():
    assert expand(("+W{width}", "{scene}", "-o", "{output}"), {"width": 8, "scene": "/w/s.json",
                                                             "output": "/w/o.pfm"}) == \
        ["+W8", "/w/s.json", "-o", "/w/o.pfm"]


def test_render_reads_pfm_top_row_first_and_times_the_process():
    out = adapter("ok").render(small_scene(), RenderSettings())
    np.testing.assert_array_equal(out.image, toy_image(8, 6))  # the PFM's bottom-up rows are flipped back
    assert out.timing["wall_s"] > 0 and out.timing["render_s"] == out.timing["wall_s"]
    assert out.extra["render_s_source"] == "wall"
    assert "scene.json" in out.engine_inputs


def test_engine_render_time_is_parsed_from_its_output():
    out = adapter("render_s").render(small_scene(), RenderSettings())
    assert out.timing["render_s"] == 0.125 and out.extra["render_s_source"] == "engine"
    # the toy prints a fixed 0.125 s without taking it: on a fast machine its wall time is shorter, and startup_s
    # (wall − render) is clamped at 0
    assert out.timing["startup_s"] == pytest.approx(max(0.0, out.timing["wall_s"] - 0.125))
    assert parse_render_s("x\nrtbench: render_s=1.5\nrtbench: render_s=2e-3\n") == 0.002
    assert parse_render_s("rtbench: render_s=abc") is None


def test_supersample_passes_n_times_the_size_and_box_filters():
    out = adapter("ok", supersample=True).render(small_scene(samples=2), RenderSettings())
    big = toy_image(16, 12)
    expected = big.reshape(6, 2, 8, 2, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(out.image, expected, rtol=0, atol=1e-7)
    doc = json.loads(out.engine_inputs["scene.json"])
    assert (doc["camera"]["width"], doc["camera"]["height"], doc["camera"]["samples"]) == (16, 12, 1)


def test_png_is_decoded_from_srgb_to_linear():
    out = adapter("ok", output="png").render(small_scene(), RenderSettings())
    img = toy_image(8, 6)
    enc = np.where(img <= 0.0031308, 12.92 * img, 1.055 * img ** (1 / 2.4) - 0.055)
    expected = srgb_decode(np.round(enc * 255) / 255)
    np.testing.assert_allclose(out.image, expected, atol=1e-6)
    assert np.abs(out.image - img).max() < 0.01  # linear, not display-encoded (that would be off by ~0.3)


@pytest.mark.parametrize("mode, words", [
    ("exit3", ["exit status 3", "cannot parse the scene (line 7)"]),
    ("nooutput", ["wrote no output file", "toy_program: mode nooutput"]),
    ("garbage", ["cannot read its output", "toy_program: mode garbage"]),
    ("wrongsize", ["wrote a 9×6 image, expected 8×6", "toy_program: mode wrongsize"]),
])
def test_failures_are_render_errors_with_the_programs_stderr(mode, words):
    with pytest.raises(RenderError) as exc:
        adapter(mode).render(small_scene(), RenderSettings())
    for w in words:
        assert w in exc.value.message, exc.value.message


def test_timeout_kills_the_program_and_its_children():
    t0 = time.perf_counter()
    with pytest.raises(RenderError) as exc:
        adapter("child-sleep", timeout_s=1.0).render(small_scene(), RenderSettings())
    assert exc.value.timed_out and "timed out after 1 s" in exc.value.message
    assert "toy_program: mode child-sleep" in exc.value.message
    assert time.perf_counter() - t0 < 10  # the grandchild holding the pipes was killed too


def test_nan_pixels_are_passed_on_for_the_suite_to_fail():
    out = adapter("nan").render(small_scene(), RenderSettings())
    assert np.isnan(out.image[0, 1]).all() and np.isfinite(np.delete(out.image.reshape(-1, 3), 1, 0)).all()


def test_missing_program_is_unavailable_with_the_field_to_fix():
    (engine,) = parse_project({"engines": {"gone": {"command": ["./no-such-tracer", "{scene}", "{output}"]}}},
                              "p.toml", HERE)
    a = CommandAdapter(**engine.to_dict())
    info = a.probe()
    assert not info.available and "./no-such-tracer" in info.reason
    assert "engines.gone.command in p.toml" in info.install_command
    with pytest.raises(EngineUnavailable):
        a.render(small_scene(), RenderSettings())


def test_version_command_first_line():
    a = adapter("ok", version=[sys.executable, "--version"])
    info = a.probe()
    assert info.available and info.version == f"Python {sys.version.split()[0]}"


def test_pov_input_carries_the_converters_deviations():
    from harness import engines

    scene = load_scene(ROOT / "scenes" / "facing-mirrors-attenuated.toml")
    conv = adapter("ok", input="pov").convert(scene, RenderSettings())
    builtin = engines.get_adapter("povray").convert(scene, RenderSettings())
    assert conv.engine_inputs == builtin.engine_inputs
    assert [d.to_dict() for d in conv.deviations] == [d.to_dict() for d in builtin.deviations]
    assert any(d.feature == "ray-attenuation" for d in conv.deviations)


def test_read_pfm_grey_and_big_endian(tmp_path):
    p = tmp_path / "g.pfm"
    data = np.array([[1.0, 2.0], [3.0, 4.0]], ">f4")  # rows stored bottom first
    p.write_bytes(b"Pf\n2 2\n1.0\n" + data.tobytes())
    img = read_pfm(p)
    assert img.shape == (2, 2, 3) and img[0, :, 0].tolist() == [3.0, 4.0] and img[1, :, 2].tolist() == [1.0, 2.0]
    p.write_bytes(b"PF\n2 2\n-1.0\n" + b"\0" * 8)
    with pytest.raises(OSError, match="truncated"):
        read_pfm(p)


@pytest.mark.parametrize("fmt, atol", [("exr", 0.0), ("hdr", 0.004)])  # RGBE: 8-bit mantissa, ≤ 2⁻⁸ relative
def test_exr_and_hdr_outputs_are_read_linear(fmt, atol):
    out = adapter("ok", output=fmt).render(small_scene(), RenderSettings())
    np.testing.assert_allclose(out.image, toy_image(8, 6), rtol=0, atol=atol)


def test_toml_and_mitsuba_xml_inputs_are_the_scene_and_the_builtin_conversion():
    from harness import engines
    from harness.scene import parse_scene

    scene = load_scene(ROOT / "scenes" / "polygons.toml")
    conv = adapter("ok", input="toml").convert(scene, RenderSettings(samples=3))
    again = parse_scene(conv.engine_inputs["scene.toml"])
    assert again.content_hash() == scene.with_camera(samples=3).content_hash()
    conv = adapter("ok", input="mitsuba-xml").convert(scene, RenderSettings())
    builtin = engines.get_adapter("mitsuba").convert(scene, RenderSettings())
    assert conv.engine_inputs == builtin.engine_inputs and "scene.xml" in conv.engine_inputs
    assert [d.to_dict() for d in conv.deviations] == [d.to_dict() for d in builtin.deviations]


def test_cells_nan_is_fail_and_a_crash_is_error_with_its_stderr(tmp_path):
    """Through ``rtbench compare``: the suite's statuses for a command engine's NaN pixel and crash."""
    import os
    import subprocess

    from harness import engines

    def decl(mode: str) -> str:
        cmd = [sys.executable, str(TOY), mode, "{output}", "{width}", "{height}", "{scene}"]
        return f"[engines.toy-{mode}]\ncommand = {json.dumps(cmd)}\noutput = \"pfm\"\n"

    project = tmp_path / "rtbench.toml"
    project.write_text(decl("nan") + decl("exit3"))
    env = {k: v for k, v in os.environ.items() if k != engines.PROJECT_ENV}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    r = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(SCENE), "--engines", str(project),
                        "--renderers", "reference,toy-nan,toy-exit3", "--size-scale", "0.05", "--repeat", "1",
                        "--output", str(tmp_path / "out"), "--no-report"], capture_output=True, text=True,
                       env=env, cwd=ROOT, timeout=600)
    assert r.returncode == 1, r.stdout + r.stderr
    doc = json.loads((tmp_path / "out" / "results.json").read_text())
    recs = {x["renderer"]: x for x in doc["records"]}
    assert recs["toy-nan"]["status"] == "fail" and "non-finite" in recs["toy-nan"]["reason"]
    assert recs["toy-nan"]["worst_pixel"] == [1, 0]
    assert recs["toy-exit3"]["status"] == "error"
    assert "exit status 3" in recs["toy-exit3"]["reason"]
    assert "cannot parse the scene (line 7)" in recs["toy-exit3"]["reason"]
    assert f"--engines {project}" in recs["toy-nan"]["reproduce"]


def test_a_mesh_reaches_the_program_as_a_world_space_ply_in_its_workdir():
    """JSON input of a mesh scene: the program finds each mesh's PLY where the JSON says, holding exactly the
    world-space vertices and triangles rtbench (and the reference) use."""
    scene = load_scene(ROOT / "scenes" / "glass-mesh.toml").with_camera(width=8, height=6, samples=1)
    decl = {"command": [sys.executable, str(TOY), "meshes", "{output}", "{width}", "{height}", "{scene}"],
            "output": "pfm"}
    (engine,) = parse_project({"engines": {"toy": decl}}, "test.toml", HERE)
    out = CommandAdapter(**engine.to_dict()).render(scene, RenderSettings())
    (k, mesh), = scene.meshes()
    v, t = mesh.geometry.vertices, mesh.geometry.triangles
    assert f"{len(v)} vertices, {len(t)} triangles, sum {float(np.asarray(v, np.float64).sum()):.17g}" in out.log
    assert out.extra["referenced_files"] and all(f.startswith("meshes/") for f in out.extra["referenced_files"])


def test_a_mesh_scene_from_a_cell_renders_on_a_worker_without_the_file(tmp_path):
    """The cell's digest-form TOML in a fresh interpreter (a Dask worker that never saw scenes/meshes/): the
    mesh arrives with the cell, and the program still gets its PLY."""
    import subprocess

    from harness.run.cell import CellJob, cell_meshes

    scene = load_scene(ROOT / "scenes" / "glass-mesh.toml").with_camera(width=8, height=6, samples=1)
    job = CellJob(key="k", scene_toml=scene.to_toml(), scene_label="glass-mesh", renderer="toy", settings={},
                  repeat=1, meshes=cell_meshes(scene))
    import pickle

    (tmp_path / "job.pkl").write_bytes(pickle.dumps(job))
    decl = {"command": [sys.executable, str(TOY), "meshes", "{output}", "{width}", "{height}", "{scene}"],
            "output": "pfm"}
    (tmp_path / "decl.json").write_text(json.dumps(decl))
    code = f"""
import json, pickle, sys
sys.path.insert(0, {str(HERE)!r})
from harness.engines.command.adapter import CommandAdapter
from harness.engines.command.project import parse_project
from harness.scene import mesh_store
from harness.scene import parse_scene
from harness.engines.base import RenderSettings
job = pickle.loads(open({str(tmp_path / 'job.pkl')!r}, 'rb').read())
mesh_store.install(job.meshes)
scene = parse_scene(job.scene_toml, job.scene_label)
(engine,) = parse_project({{"engines": {{"toy": json.load(open({str(tmp_path / 'decl.json')!r}))}}}}, "t.toml",
                          __import__("pathlib").Path({str(HERE)!r}))
out = CommandAdapter(**engine.to_dict()).render(scene, RenderSettings())
print(out.log)
"""
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    (_, mesh), = scene.meshes()
    assert f"{len(mesh.geometry.vertices)} vertices, {len(mesh.geometry.triangles)} triangles" in p.stdout
