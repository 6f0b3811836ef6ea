"""Command engines with ``input = "nff"``: the NFF writer (harness/scene/nff_format.py ``scene_to_nff``), the
scenes NFF cannot say (``skipped`` with the reason), the NFF-reading fixture tracer (its own reader) passing an
NFF scene, and a reader mutant — NFF's angle read as edge-to-edge, planted in rtbench's reader, which every other
engine shares — that only that tracer's own reader catches."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from harness import engines
from harness.mutations.mutant import Patch
from harness.mutations.tree import child_env, mutant_tree
from harness.scene import Light, load_scene
from harness.scene.nff_format import NffInexpressible, nff_reasons, parse_nff, scene_to_nff

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[3]
TRACER = HERE / "fixtures" / "nff_lecture_tracer.py"

#: An NFF scene of everything the fixture reads: two lights (one coloured), a mirror (Ks = kr), a glass sphere
#: (T 0.8, ior 1.5), a concave polygon, a quad floor, an open cylinder and cone, a non-square image (the
#: vertical angle wins).
NFF = """# rtbench: NFF input test scene
v
from 0 1.2 5
at 0 0.6 0
up 0 1 0
angle 38
hither 1
resolution 32 24
b 0.05 0.1 0.2
l 3 5 4
l -3 4 3 1 0.7 0.4
f 0.8 0.8 0.75 0.9 0 1 0 1
p 4
-3 0 -3
-3 0 3
3 0 3
3 0 -3
f 0.9 0.3 0.2 0.7 0.3 25 0 1
s -1 0.7 -0.5 0.7
f 1 1 1 0.1 0.2 500 0.8 1.5
s 0.9 0.6 0.6 0.55
f 0.2 0.8 0.3 0.8 0 1 0 0
p 6
0.8 0.2 -1.5
2.2 0.2 -1.5
2.2 1.6 -1.5
1.5 0.9 -1.5
1.5 1.6 -1.5
0.8 1.6 -1.5
f 0.9 0.6 0.1 0.7 0.3 10 0 1
c
-2.2 0.1 -1.2 0.35
-1.6 1.1 -1.8 0.35
c -0.3 1.9 -1.0 0.4 0.1 1.3 -0.6 0
"""


def test_writer_round_trips_an_nff_scene():
    scene = parse_nff(NFF, "t.nff", default_name="t")
    again = parse_nff(scene_to_nff(scene), "w.nff", default_name="t")
    a, b = scene.to_dict(), again.to_dict()
    # NFF's angle ↔ fov goes through tan and atan: the same fov to rounding, not bit for bit
    assert b["camera"].pop("fov") == pytest.approx(a["camera"].pop("fov"), rel=1e-14)
    assert a == b  # every other number exact (repr), intensities by the colour that the rule scales back


def test_writer_round_trips_cylinders_and_cones_exactly():
    """``c`` entities: a cylinder (equal radii) and cones (one true, apex radius 0) with numbers that only ``repr``
    keeps, written in NFF.TXT's layout (keyword, base line, apex line), read back to the same content hash."""
    text = NFF + ("c\n-0.1 0.30000000000000004 -2.2 0.35\n-0.1 1.7 -2.2 0.35\n"
                  "c 1.3 0 1.1 0.45\n1.2 0.9 0.7 0.0\nc -2.1 0.5 0.2 0.1 -1.9 1.3 0.4 0.6\n")
    scene = parse_nff(text, "t.nff", default_name="t")
    assert [o.type for o in scene.objects][-3:] == ["cylinder", "cone", "cone"]
    written = scene_to_nff(scene)
    assert "c\n-0.1 0.30000000000000004 -2.2 0.35\n-0.1 1.7 -2.2 0.35\n" in written
    again = parse_nff(written, "w.nff", default_name="t")
    assert again.objects == scene.objects
    assert again.content_hash() == replace(scene, camera=again.camera).content_hash()  # the fov: to rounding
    assert again.camera.fov == pytest.approx(scene.camera.fov, rel=1e-14)
    for name in ("open-cylinders", "open-cones"):  # the canonical ones: only their materials stop NFF now
        assert not any("does not know" in r for r in nff_reasons(load_scene(ROOT / "scenes" / f"{name}.toml")))


def test_writer_refuses_a_cone_with_equal_radii():
    """A cone whose radii are equal reads back from NFF as a cylinder (another object): said, not written."""
    scene = parse_nff(NFF + "c 0 0 0 0.5 0 1 0 0.25\n", "t.nff", default_name="t")
    cone = scene.objects[-1]
    even = replace(scene, objects=(*scene.objects[:-1], replace(cone, apex_radius=cone.base_radius)))
    with pytest.raises(NffInexpressible, match="a cone with equal radii"):
        scene_to_nff(even)


def test_writer_says_why_nff_cannot_say_a_scene():
    scene = parse_nff(NFF, "t.nff", default_name="t")
    assert nff_reasons(scene) == []
    bad = replace(scene, ambient=(0.3, 0.3, 0.3), ray_attenuation=(1.0, 0.1, 0.0), max_depth=4,
                  lights=(Light(position=(0.0, 5.0, 0.0), intensity=(1.0, 1.0, 1.0), attenuation=(1.0, 0.1, 0.0)),))
    with pytest.raises(NffInexpressible) as info:
        scene_to_nff(bad)
    text = "; ".join(info.value.reasons)
    for part in ("ray_attenuation", "light attenuation", "max_depth 4", "ambient 0.3 × ka"):
        assert part in text, text
    assert any("infinite planes" in r for r in nff_reasons(load_scene(ROOT / "scenes" / "hard-shadows.toml")))


def _project(tmp: Path) -> Path:
    project = tmp / "engines.toml"
    command = json.dumps([sys.executable, str(TRACER), "{scene}", "{output}"])
    project.write_text(f'[engines.nff-tracer]\ncommand = {command}\ninput = "nff"\noutput = "pfm"\n')
    return project


def _compare(tree: Path, scenes: list[Path], project: Path, out: Path) -> dict[str, dict]:
    env = child_env(tree, ROOT)
    env.pop(engines.PROJECT_ENV, None)
    r = subprocess.run([sys.executable, "-m", "harness.cli", "compare", *map(str, scenes), "--engines", str(project),
                        "--renderers", "reference,nff-tracer", "--repeat", "1", "--force", "--output", str(out),
                        "--no-report"], capture_output=True, text=True, env=env, cwd=out.parent, timeout=900)
    assert r.returncode in (0, 1), r.stdout + r.stderr
    doc = json.loads((out / "results.json").read_text())
    return {x["scene"]: x for x in doc["records"] if x["renderer"] == "nff-tracer"}


@pytest.fixture(scope="module")
def setup(tmp_path_factory) -> tuple[Path, Path, Path]:
    """(NFF scene file, project file, mutant trees directory)."""
    tmp = tmp_path_factory.mktemp("nff-input")
    scene = tmp / "nff-input.nff"
    scene.write_text(NFF)
    return scene, _project(tmp), tmp_path_factory.getbasetemp() / "trees"


@pytest.mark.slow
def test_nff_tracer_passes_nff_scenes_and_skips_what_nff_cannot_say(setup, tmp_path: Path):
    """The clean tree: the NFF scene passes (the tracer got the user's own file: same size, same scene); the same
    file beside an rtbench.toml with [nff] light_intensity passes too, through the writer (the tracer reads NFF
    with the default mapping, so it is given the scene written as NFF: colours scaled to the intensities); a
    canonical scene NFF cannot say is skipped with the reason."""
    scene, project, trees = setup
    bright = tmp_path / "bright" / "nff-bright.nff"
    bright.parent.mkdir()
    bright.write_text(NFF)
    (bright.parent / "rtbench.toml").write_text("[nff]\nlight_intensity = 0.7\n")
    canonical = ROOT / "scenes" / "ambient-diffuse.toml"  # ambient·ka ≠ sqrt(L)/(2L)·kd: NFF cannot say it
    out = tmp_path / "out"
    cells = _compare(mutant_tree([], ROOT, trees), [scene, bright, canonical], project, out)
    for name, written in (("nff-input", False), ("nff-bright", True)):
        cell = cells[name]
        assert cell["status"] == "pass", (name, cell["reason"])
        text = (out / cell["engine_inputs"]["scene.nff"]).read_text()
        assert ("written by rtbench" in text) is written and ("# rtbench: NFF input test scene" in text) is not written
    assert cells["ambient-diffuse"]["status"] == "skipped"
    assert "NFF cannot say this scene" in cells["ambient-diffuse"]["reason"]


#: NFF's angle read as rtbench's edge-to-edge fov (the reader forgetting the H/(H − 1) of the pixel centres)
ANGLE_MUTANT = Patch("harness/scene/nff_format.py",
                     "fov = 2.0 * math.degrees(math.atan(half * height / (height - 1)))", "fov = angle")


@pytest.mark.slow
def test_reader_mutant_angle_edge_to_edge_is_caught_by_the_nff_tracer(setup, tmp_path: Path):
    """Every engine but the NFF tracer renders the scene as rtbench's (mutated) reader read it; the tracer reads the
    file itself, so its cell fails (the clean tree's pass is the test above)."""
    scene, project, trees = setup
    bugged = _compare(mutant_tree([ANGLE_MUTANT], ROOT, trees), [scene], project, tmp_path / "out")["nff-input"]
    assert bugged["status"] == "fail", (bugged["status"], bugged["reason"])
