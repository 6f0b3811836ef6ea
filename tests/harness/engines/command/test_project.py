"""The project file: every bad field named with what was expected (exit 2, no traceback), discovery beside the
scenes, the registry's command engines (child processes see them), and the cache fingerprint covering the
program."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness import engines
from harness.engines.command.project import ProjectError, load_project

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[3]


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "rtbench.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, field, expected", [
    ('[engines.t]\ninput = "json"\n', "engines.t.command", "missing; expected an array of strings"),
    ('[engines.t]\ncommand = "tracer {scene}"\n', "engines.t.command", "expected a non-empty array of strings"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}"]\ninput = "obj"\n', "engines.t.input",
     "expected one of 'json', 'toml', 'nff', 'pov', 'mitsuba-xml'"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}"]\noutput = "jpg"\n', "engines.t.output",
     "expected one of 'exr', 'pfm', 'hdr', 'png'"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}", "{spp}"]\n', "engines.t.command[3]",
     "unknown placeholder {spp}"),
    ('[engines.t]\ncommand = ["t", "{scene}"]\n', "engines.t.command", "expected the placeholder {output}"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}"]\ntimeout_s = -1\n', "engines.t.timeout_s",
     "expected a positive number of seconds"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}"]\nthresholds = { psnr = "high" }\n',
     "engines.t.thresholds.psnr", "expected a number"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}"]\nthresholds = { sharpness = 1 }\n',
     "engines.t.thresholds.sharpness", "unknown threshold"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}"]\nsupersample = "yes"\n', "engines.t.supersample",
     "expected true or false"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}"]\ncolour = 1\n', "engines.t.colour", "unknown key"),
    ('[engines.povray]\ncommand = ["t", "{scene}", "{output}"]\n', "engines.povray", "is a built-in engine"),
    ('[engine.t]\ncommand = ["t"]\n', "engine", "unknown table"),
    ('[engines.t]\ncommand = ["t", "{scene}", "{output}"]\nknobs = { depth = [1, 2] }\n', "engines.t.knobs.depth",
     "does not use the placeholder {depth}"),
])
def test_bad_fields_are_named_with_what_was_expected(tmp_path, text, field, expected):
    p = write(tmp_path, text)
    with pytest.raises(ProjectError) as exc:
        load_project(p, reserved=engines.RENDERERS)
    line = next(str(e) for e in exc.value.errors if e.field == field)
    assert line.startswith(f"{p}: {field}: ") and expected in line, str(exc.value)


def test_not_toml_names_the_file(tmp_path):
    p = write(tmp_path, "[engines.t\n")
    with pytest.raises(ProjectError, match=f"{p}: not valid TOML"):
        load_project(p)


def rtbench(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != engines.PROJECT_ENV}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)


def test_cli_bad_project_file_exits_2_without_traceback(tmp_path):
    p = write(tmp_path, '[engines.t]\ncommand = ["t", "{scene}", "{output}"]\noutput = "jpg"\n')
    for verb in ("compare", "doctor"):
        r = rtbench(verb, "--engines", str(p))
        assert r.returncode == 2, r.stdout + r.stderr
        assert f"{p}: engines.t.output: expected one of" in r.stderr and "Traceback" not in r.stderr


def test_rtbench_toml_beside_the_scenes_is_found_and_is_no_scene(tmp_path):
    (tmp_path / "hard-shadows.toml").write_text((ROOT / "scenes" / "hard-shadows.toml").read_text())
    write(tmp_path, '[engines.mine]\ncommand = ["./no-such-tracer", "{scene}", "{output}"]\n')
    r = rtbench("compare", str(tmp_path), "--renderers", "reference,mine", "--size-scale", "0.05", "--repeat",
                "1", "--output", str(tmp_path / "out"), "--no-report")
    doc = json.loads((tmp_path / "out" / "results.json").read_text())
    assert list(doc["scenes"]) == ["hard-shadows"]  # rtbench.toml was not read as a scene
    (rec,) = [r for r in doc["records"] if r["renderer"] == "mine"]
    assert rec["status"] == "skipped" and "./no-such-tracer" in rec["reason"], rec
    r = rtbench("compare", "--help", cwd=tmp_path)
    assert "mine" in r.stdout  # ./rtbench.toml: the default --renderers name the command engine
    r = rtbench("validate", str(tmp_path))
    assert r.returncode == 0 and "hard-shadows" in r.stdout


def test_doctor_checks_the_program(tmp_path):
    p = write(tmp_path, f'[engines.there]\ncommand = ["{sys.executable}", "{{scene}}", "{{output}}"]\n'
                        f'version = ["{sys.executable}", "--version"]\n'
                        '[engines.gone]\ncommand = ["./no-such-tracer", "{scene}", "{output}"]\n')
    r = rtbench("doctor", "--engines", str(p), "--json")
    items = {i["name"]: i for i in json.loads(r.stdout)["items"]}
    assert items["there"]["found"] and items["there"]["version"].startswith("Python ")
    assert not items["gone"]["found"] and "engines.gone.command" in items["gone"]["install"]


@pytest.fixture
def project(tmp_path, monkeypatch):
    """Register a project in this process (restored afterwards)."""
    monkeypatch.delenv(engines.PROJECT_ENV, raising=False)
    prog = tmp_path / "tracer.py"
    prog.write_text("print('v1')\n")
    p = write(tmp_path, f'[engines.mine]\ncommand = ["{sys.executable}", "tracer.py", "{{scene}}", '
                        f'"{{output}}", "{{samples}}"]\noutput = "png"\n')
    yield p, prog
    os.environ.pop(engines.PROJECT_ENV, None)  # not monkeypatch: it would record (and restore) this value
    engines.reload()


def test_registered_engine_is_a_normal_registry_engine(project):
    p, _ = project
    assert engines.use_project(p) == ("mine",)
    assert engines.names()[-1] == "mine" and engines.project_engines() == ("mine",)
    s = engines.spec("mine")
    assert s.thresholds["psnr"] == 40.0  # png's floor
    assert s.sweep.axis is not None and s.sweep.axis.main == "samples"
    assert engines.get_adapter("mine").quality_knobs()[0].name == "samples"
    child = subprocess.run([sys.executable, "-c", "from harness import engines; print(engines.names())"],
                           capture_output=True, text=True, cwd=ROOT,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert "'mine'" in child.stdout, child.stderr  # spawned workers see the same engines


def test_cache_fingerprint_covers_the_program_file(project):
    from harness import cache

    p, prog = project
    engines.use_project(p)
    cache._engine_fingerprint.cache_clear()
    before = cache.engine_fingerprint("mine")
    prog.write_text("print('v2')\n")
    engines.use_project(p)
    cache._engine_fingerprint.cache_clear()
    assert cache.engine_fingerprint("mine") != before
    files = {Path(f).name for f in cache.engine_source_files("mine")}
    assert {"adapter.py", "outputs.py", "scene_json.py"} <= files
    cache._engine_fingerprint.cache_clear()


def test_declared_thresholds_override_the_defaults_and_keep_the_warn_margin(tmp_path, monkeypatch):
    from harness.engines.command import spec_for

    p = write(tmp_path, '[engines.a]\ncommand = ["t", "{scene}", "{output}"]\nthresholds = { psnr = 50 }\n'
                        '[engines.b]\ncommand = ["t", "{scene}", "{output}"]\noutput = "png"\n'
                        'thresholds = { psnr = 30, psnr_warn = 31, flip_mean = 0.05 }\n')
    a, b = (spec_for(e).thresholds for e in load_project(p))
    assert (a["psnr"], a["psnr_warn"]) == (50.0, 60.0)
    assert (b["psnr"], b["psnr_warn"], b["flip_mean"]) == (30.0, 31.0, 0.05)


def test_nff_table_is_allowed_and_may_stand_alone(tmp_path):
    """The project file's [nff] table holds the NFF reader's options (harness.scene.nff_format.read_options)."""
    f = tmp_path / "rtbench.toml"
    f.write_text("[nff]\nambient = 0.2\n")
    assert load_project(f) == []
    f.write_text('[nff]\nambient = 0.2\n[engines.t]\ncommand = ["t", "{scene}", "{output}"]\n')
    assert [e.name for e in load_project(f)] == ["t"]
