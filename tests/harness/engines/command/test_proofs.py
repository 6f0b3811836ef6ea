"""Proofs of the command engine with programs nobody here wrote into rtbench, through ``rtbench compare`` on
the whole canonical suite (at 1/4 size, one render per cell):

* POV-Ray declared as a command engine (``input = "pov"``, the flags the built-in adapter passes) gives
  bit-identical images to the built-in POV-Ray adapter, with the same deviations and statuses: the same SDL
  (the converter through the registry), the same n·W × n·H render and the same box filter;
* the standalone numpy tracer ``fixtures/lecture_tracer.py`` (JSON in, PFM out) passes every canonical scene;
* a copy of it with one planted bug fails on exactly the scenes that exercise that term and passes the others,
  for four bugs: f_att ignored (the scenes with attenuated lights, ``Scene.uses_attenuation``), kr ignored
  (``uses_reflection``), Snell's ratio inverted (``uses_refraction``), vertex normals interpolated without
  normalising each (``uses_smooth_shading``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness import engines
from harness.images import read_image
from harness.scene import load_scene

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[3]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
TRACER = HERE / "fixtures" / "lecture_tracer.py"
SIZE = "0.25"  # 80×60: the canonical scenes are 320×240


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    """One output directory for every run here: the reference renders are cached once and reused."""
    return tmp_path_factory.mktemp("proofs")


def compare(project: Path, renderers: str, out: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != engines.PROJECT_ENV}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    r = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(ROOT / "scenes"), "--engines",
                        str(project), "--renderers", renderers, "--repeat", "1", "--size-scale", SIZE,
                        "--output", str(out), "--no-report"], capture_output=True, text=True, env=env, cwd=ROOT,
                       timeout=1800)
    assert r.returncode in (0, 1), r.stdout + r.stderr
    return json.loads((out / "results.json").read_text())


def by_scene(doc: dict, renderer: str) -> dict[str, dict]:
    return {r["scene"]: r for r in doc["records"] if r["renderer"] == renderer}


POV_COMMAND = ["povray", "-D", "-A", "+FE", "+W{width}", "+H{height}", "+WT{threads}", "+V", "-P", "-UA",
               "+I{scene}", "+O{output}"]


@pytest.mark.skipif(shutil.which("povray") is None, reason="povray not installed")
def test_povray_as_a_command_engine_equals_the_builtin_adapter(tmp_path, out):
    project = tmp_path / "rtbench.toml"
    project.write_text("[engines.povray-cmd]\ncommand = " + json.dumps(POV_COMMAND) + "\n"
                       'input = "pov"\noutput = "exr"\nsupersample = true\nversion = ["povray", "--version"]\n')
    doc = compare(project, "reference,povray,povray-cmd", out)
    builtin, command = by_scene(doc, "povray"), by_scene(doc, "povray-cmd")
    assert set(command) == {load_scene(p).name for p in SCENES}
    for name, rec in command.items():
        a = read_image(out / builtin[name]["images"]["exr"])
        b = read_image(out / rec["images"]["exr"])
        assert np.array_equal(a, b), f"{name}: max |Δ| {np.abs(a - b).max()}"
        assert rec["status"] == builtin[name]["status"], (name, rec["reason"], builtin[name]["reason"])
        assert rec["deviations"] == builtin[name]["deviations"]
        assert rec["engine_inputs"] and rec["timing"]["wall_s"]["median"] > 0
    assert any(r["deviations"] for r in command.values())  # facing-mirrors-attenuated's ray-attenuation


def tracer_project(tmp_path: Path, name: str, source: Path) -> Path:
    project = tmp_path / f"{name}.toml"
    project.write_text(f"[engines.{name}]\ncommand = " + json.dumps([sys.executable, str(source), "{scene}",
                                                                      "{output}", "--threads", "{threads}"])
                       + '\ninput = "json"\noutput = "pfm"\nversion = ' + json.dumps([sys.executable,
                                                                                     "--version"]) + "\n")
    return project


def test_standalone_tracer_passes_the_canonical_suite(tmp_path, out):
    doc = compare(tracer_project(tmp_path, "numpy-tracer", TRACER), "reference,numpy-tracer", out)
    recs = by_scene(doc, "numpy-tracer")
    assert set(recs) == {load_scene(p).name for p in SCENES}
    bad = {n: (r["status"], r["reason"]) for n, r in recs.items() if r["status"] != "pass"}
    assert not bad, bad
    for r in recs.values():
        assert r["thresholds"]["psnr"] == 60.0  # the float-output default
        assert r["timing"]["render_s"]["median"] < r["timing"]["wall_s"]["median"]  # its own figure


def uses_bending_refraction(scene) -> bool:
    """Refraction through an ior ≠ 1 (at ior 1 Snell's ratio is 1 both ways: open-cylinders' ior-1 glass)."""
    return scene.uses_refraction and any(m.kt > 0 and m.ior != 1.0 for m in scene.used_materials())


#: planted bugs: (name, exact text of the tracer, its replacement, the Scene property (or predicate) naming the
#: scenes that exercise the term, the per-term diagnosis's term that must carry the difference)
BUGS = [
    ("no-fatt", "f_att = np.minimum(1.0, 1.0 / denom)", "f_att = np.ones_like(denom)", "uses_attenuation",
     "attenuation"),
    ("no-kr", "mirror = (kr > 0) | tir", "mirror = tir", "uses_reflection", "reflection"),
    ("snell-inverted", "eta = np.where(entering, 1.0 / ior, ior)", "eta = np.where(entering, ior, 1.0 / ior)",
     uses_bending_refraction, "refraction"),
    # vertex normals interpolated as given: the JSON carries them raw (README "Smooth patches"), so a reader that
    # forgets to normalise each is wrong exactly on the smooth patches (the canonical one has unequal lengths)
    ("raw-normals", "vn = vn / np.linalg.norm(vn, axis=1, keepdims=True)", "vn = vn * 1.0", "uses_smooth_shading",
     "diffuse"),
]


@pytest.mark.parametrize("name, old, new, exercises, term", BUGS, ids=[b[0] for b in BUGS])
def test_planted_bug_fails_exactly_the_scenes_that_exercise_its_term(tmp_path, out, name, old, new, exercises,
                                                                      term):
    source = TRACER.read_text()
    assert source.count(old) == 1
    bugged = tmp_path / f"lecture_tracer_{name}.py"
    bugged.write_text(source.replace(old, new))
    doc = compare(tracer_project(tmp_path, name, bugged), f"reference,{name}", out)
    recs = by_scene(doc, name)
    exercised = {load_scene(p).name for p in SCENES
                 if (exercises(load_scene(p)) if callable(exercises) else getattr(load_scene(p), exercises))}
    assert exercised and len(exercised) < len(SCENES)  # the property splits the suite
    failed = {n for n, r in recs.items() if r["status"] == "fail"}
    assert failed == exercised, {n: (r["status"], r["reason"]) for n, r in recs.items()}
    assert all(r["status"] == "pass" for n, r in recs.items() if n not in exercised)
    for n in failed:  # the diagnosis names the term: its variant fails, or it carries the difference (f_att)
        diagnosis = recs[n]["diagnosis"] or []
        assert any(e["term"] == term and (e["status"] == "fail" or e["carrier"]) for e in diagnosis), \
            (n, [(e["term"], e["status"], e["carrier"]) for e in diagnosis])
