"""The suite runner with fake engines (tests/harness/fake_adapters.py, imported by the spawned workers):
statuses, files, cache reuse, robustness (missing engine, render error, crash, timeout, adapter bug, bad scene
file), diagnosis, resume after SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))  # fake_adapters (spawned workers inherit sys.path)

from harness.suite import Suite, SuiteOptions, exit_code, render_cell, summarize_timing  # noqa: E402

F = "fake_adapters:"
SCENES = [ROOT / "scenes" / "hard-shadows.toml"]


def _run(tmp_path: Path, adapters: dict[str, str], renderers=None, files=None, **kw):
    """Run the suite with fake engines (``adapters``: renderer → fake class; others are the real adapters)."""
    fakes = {"reference": F + "FakeReference", **{k: F + v for k, v in adapters.items()}}
    opts = SuiteOptions(outdir=tmp_path, renderers=renderers or ["reference", *adapters],
                        repeat=kw.pop("repeat", 2), adapters=fakes,
                        size_scale=kw.pop("size_scale", 0.1), **kw)
    doc = Suite(opts).run(files or SCENES)
    return doc, {(r["scene"], r["renderer"]): r for r in doc["records"]}


def test_statuses_files_and_warm_reuse(tmp_path):
    doc, by = _run(tmp_path, {"povray": "FakeSpecularBiasDeclared", "mitsuba": "FakeExact",
                              "mitsuba-physical": "FakeNoisy"})
    ref, pov, mit, phy = (by[("hard-shadows", r)]
                          for r in ("reference", "povray", "mitsuba", "mitsuba-physical"))
    assert ref["status"] == "reference" and ref["reason"] == "reference" and ref["metrics"] is None
    assert mit["status"] == "pass" and mit["metrics"]["identical"] is True
    assert pov["status"] == "expected-deviation" and pov["matched_deviations"] == ["fake-highlight"]
    assert [d["term"] for d in pov["diagnosis"] if d["carrier"]] == ["specular"]
    # proven: the emulated reference is named, with both distances
    emu = pov["emulation"]
    assert emu["deviations"] == ["fake-highlight"] and emu["status"] == "pass" and emu["psnr"] == float("inf")
    assert emu["psnr_lecture"] < 75 and (tmp_path / emu["images"]["exr"]).exists()
    assert emu["images"]["exr"] in pov["reason"] and "PSNR ∞ dB" in pov["reason"]
    assert pov["deviations"][0]["emulation"] and pov["deviations"][0]["scope"]["materials"]
    assert phy["status"] == "measured" and phy["reason"] == "measured, not gated" and phy["noise"]["rmse"] > 0
    assert exit_code(doc) == 0
    for rec in (pov, mit):
        for k in ("exr", "png", "flip_map", "diff_map"):
            assert (tmp_path / rec["images"][k]).exists(), k
        assert (tmp_path / rec["engine_inputs"]["scene.fake"]).exists()
        assert rec["timing"]["warm_runs"] == 1 and rec["timing"]["compile_s"]["values"] == [0.01]
        assert rec["host"] and rec["engine"]["version"] == "1.0-fake"
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["suite"]["complete"] is True and len(on_disk["records"]) == 4
    assert (tmp_path / "results.csv").read_text().count("\n") == 5
    assert set(on_disk["provenance"]["engines"]) == {"reference", "povray", "mitsuba", "mitsuba-physical"}
    # warm rerun: everything reused, no render, no metric recomputed, same statuses
    doc2, by2 = _run(tmp_path, {"povray": "FakeSpecularBiasDeclared", "mitsuba": "FakeExact",
                                "mitsuba-physical": "FakeNoisy"})
    assert doc2["suite"]["stats"]["rendered"] == 0 and doc2["suite"]["stats"]["metrics_computed"] == 0
    assert all(r["cache"]["reused"] for r in doc2["records"])
    assert {k: r["status"] for k, r in by2.items()} == {k: r["status"] for k, r in by.items()}
    # --force re-renders
    doc3, _ = _run(tmp_path, {"povray": "FakeSpecularBiasDeclared"}, renderers=["reference", "povray"],
                   force=True)
    assert doc3["suite"]["stats"]["reused"] == 0 and doc3["suite"]["stats"]["rendered"] >= 2


def test_one_nan_pixel_fails_the_cell(tmp_path):
    """Issue 13: an image exact except for NaN pixels was `pass`. Gated or not, the cell fails, its reason
    gives the count and the first pixel, the |Δ| map shows it, and the record says how to reproduce it."""
    doc, by = _run(tmp_path, {"mitsuba": "FakeOneNaN", "mitsuba-physical": "FakeOneNaNPhysical"},
                   size_scale=0.1)
    for name in ("mitsuba", "mitsuba-physical"):
        rec = by[("hard-shadows", name)]
        assert rec["status"] == "fail", (name, rec["status"], rec["reason"])
        assert "1 non-finite pixel" in rec["reason"] and "(3, 1)" in rec["reason"]
        assert rec["metrics"]["nonfinite_pixels"] == 1 and rec["metrics"]["fail_fraction"] > 0
        assert rec["worst_pixel"] == [3, 1]
        assert rec["reproduce"].startswith(f"rtbench compare {SCENES[0]} --renderers {name} --force "
                                           "--size-scale 0.1")
        assert "--adapter" in rec["reproduce"]
        from harness.images import read_image

        diff = read_image(tmp_path / rec["images"]["diff_map"])
        assert diff[1, 3].min() > 0.99 and diff[0, 0].max() < 0.01
    assert by[("hard-shadows", "reference")]["status"] == "reference"
    assert exit_code(doc) == 1


def test_non_finite_reference_image_fails_its_row(tmp_path):
    fakes = {"reference": F + "FakeReferenceInf", "povray": F + "FakeExact"}
    opts = SuiteOptions(outdir=tmp_path, renderers=["reference", "povray"], repeat=1, adapters=fakes,
                        size_scale=0.1)
    doc = Suite(opts).run(SCENES)
    by = {r["renderer"]: r for r in doc["records"]}
    assert by["reference"]["status"] == "fail" and "(0, 2)" in by["reference"]["reason"]
    assert by["povray"]["status"] == "fail"  # compared with a non-finite reference: not a pass
    assert by["reference"]["reproduce"].startswith(f"rtbench compare {SCENES[0]} --renderers reference")


def test_diagnosis_decides_fail_versus_expected_deviation(tmp_path):
    _, by = _run(tmp_path, {"povray": "FakeSpecularBiasWrongDeclared"})
    pov = by[("hard-shadows", "povray")]
    assert pov["status"] == "fail" and "specular" in pov["reason"] and pov["matched_deviations"] == []
    _, by = _run(tmp_path / "b", {"povray": "FakeSpecularBias"})
    assert by[("hard-shadows", "povray")]["status"] == "fail"
    assert "specular" in by[("hard-shadows", "povray")]["diagnosis_summary"]


@pytest.mark.parametrize("fake, says", [
    ("FakeSpecularBiasUnproven", "cannot be emulated"),  # the right term, declared, but not proven
    ("FakeSpecularBiasUnderEmulated", "against the emulated image"),  # proven too small: the size is checked
    ("FakeFloat32Note", "excuse nothing"),  # a note excuses nothing, diagnosed or not
])
def test_an_unproven_deviation_excuses_nothing(tmp_path, fake, says):
    _, by = _run(tmp_path, {"povray": fake})
    pov = by[("hard-shadows", "povray")]
    assert pov["status"] == "fail" and pov["matched_deviations"] == [], pov["reason"]
    assert says in pov["reason"]
    if fake == "FakeSpecularBiasUnproven":
        assert pov["probable_causes"] == ["fake-highlight"] and pov["emulation"] is None


def test_diagnose_all_runs_on_passing_cells(tmp_path):
    _, by = _run(tmp_path, {"mitsuba": "FakeExact"}, diagnose_all=True)
    diag = by[("hard-shadows", "mitsuba")]["diagnosis"]
    assert {d["term"] for d in diag} == {"ambient", "diffuse", "specular"}
    assert by[("hard-shadows", "mitsuba")]["status"] == "pass"


def test_robustness_unavailable_error_crash_timeout_bug(tmp_path):
    # crash kills its worker; the other cells still finish; the timeout fires on the slow one
    doc, by = _run(tmp_path,
                   {"povray": "FakeUnavailable", "mitsuba": "FakeError", "mitsuba-physical": "FakeCrash"},
                   timeout_s=0.3, repeat=1)
    assert by[("hard-shadows", "reference")]["status"] == "reference"
    pov = by[("hard-shadows", "povray")]
    assert pov["status"] == "skipped" and "apt-get install fake-engine" in pov["reason"]
    assert by[("hard-shadows", "mitsuba")]["status"] == "error"
    assert "fake parse error" in by[("hard-shadows", "mitsuba")]["reason"]
    assert by[("hard-shadows", "mitsuba-physical")]["status"] == "error"
    assert "worker process died" in by[("hard-shadows", "mitsuba-physical")]["reason"]
    assert exit_code(doc) == 1
    assert doc["provenance"]["engines"]["povray"]["available"] is False


def test_timeout_and_adapter_bug(tmp_path):
    t0 = time.perf_counter()
    doc, by = _run(tmp_path, {"povray": "FakeSlow", "mitsuba": "FakeBug"}, timeout_s=0.2, repeat=1)
    assert time.perf_counter() - t0 < 20
    assert by[("hard-shadows", "povray")]["status"] == "error"
    assert "timed out" in by[("hard-shadows", "povray")]["reason"]
    assert "ZeroDivisionError" in by[("hard-shadows", "mitsuba")]["reason"]


def test_bad_scene_file_is_reported_and_the_rest_runs(tmp_path):
    bad = tmp_path / "bad-scene.toml"
    text = (ROOT / "scenes" / "hard-shadows.toml").read_text()
    bad.write_text(text.replace("radius = 1.0", "radius = -1.0")
                   .replace('name = "hard-shadows"', 'name = "bad-scene"'))
    doc, by = _run(tmp_path / "out", {"mitsuba": "FakeExact"}, files=[bad, *SCENES])
    assert exit_code(doc) == 2
    err = doc["scene_errors"][0]
    assert err["file"] == str(bad) and err["field"] == "object[0].radius"
    assert by[("bad-scene", "mitsuba")]["status"] == "error"
    assert by[("hard-shadows", "mitsuba")]["status"] == "pass"


def test_parallel_jobs(tmp_path):
    doc, by = _run(tmp_path, {"povray": "FakeExact", "mitsuba": "FakeExact"}, jobs=2,
                   files=[ROOT / "scenes" / "hard-shadows.toml", ROOT / "scenes" / "ambient-diffuse.toml"])
    assert all(r["status"] == ("reference" if r["renderer"] == "reference" else "pass")
               for r in doc["records"]) and len(doc["records"]) == 6
    assert doc["provenance"]["render_threads"] == max(1, (os.cpu_count() or 1) // 2)


def test_render_cell_is_plain_data_in_and_out():
    import pickle

    from harness.cache import render_key
    from harness.scene import load_scene
    from harness.suite import CellJob

    scene = load_scene(SCENES[0]).with_camera(width=8, height=6)
    job = CellJob(key=render_key(scene.content_hash(), "reference", {}, 2), scene_toml=scene.to_toml(),
                  scene_label="x", renderer="reference", settings={"threads": 1}, repeat=2,
                  adapter=F + "FakeReference")
    res = render_cell(pickle.loads(pickle.dumps(job)))
    assert res.outcome == "ok" and res.image.shape == (6, 8, 3) and res.host
    pickle.dumps(res)


def test_summarize_timing_never_mixes_cold_and_warm():
    t = summarize_timing([{"render_s": 5.0, "compile_s": 4.0}, {"render_s": 1.0}, {"render_s": 3.0}])
    assert t["render_s"]["values"] == [1.0, 3.0] and t["render_s"]["median"] == 2.0
    assert t["compile_s"]["values"] == [4.0] and t["cold"]["render_s"] == 5.0 and not t["cold_only"]
    one = summarize_timing([{"render_s": 5.0}])
    assert one["cold_only"] and one["render_s"]["values"] == [5.0] and one["compile_s"] is None


KILL_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {here!r})
    from pathlib import Path
    from harness.suite import Suite, SuiteOptions
    if __name__ == "__main__":
        F = "fake_adapters:"
        fakes = {{"reference": F + "FakeReference", "povray": F + {slow!r}}}
        opts = SuiteOptions(outdir=Path({out!r}), renderers=["reference", "povray"], repeat=1, size_scale=0.1,
                            adapters=fakes, timeout_s=60)
        Suite(opts).run([Path(p) for p in {files!r}])
""")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_killed_run_keeps_finished_cells_and_resumes(tmp_path, sig):
    files = [str(ROOT / "scenes" / n) for n in ("hard-shadows.toml", "ambient-diffuse.toml")]
    script = tmp_path / "run.py"
    out = str(tmp_path / "out")
    script.write_text(KILL_SCRIPT.format(here=str(HERE), out=out, slow="FakeSlow", files=files))
    p = subprocess.Popen([sys.executable, str(script)], start_new_session=True)
    results = tmp_path / "out" / "results.json"
    deadline = time.time() + 60
    while time.time() < deadline:  # wait for the reference records (the povray cells sleep 30 s)
        if results.exists() and len(json.loads(results.read_text())["records"]) >= 2:
            break
        time.sleep(0.2)
    os.killpg(p.pid, sig)
    p.wait(timeout=30)
    doc = json.loads(results.read_text())  # a complete, valid JSON document
    assert doc["suite"]["complete"] is False and len(doc["records"]) >= 2
    leftovers = [f for f in os.listdir(tmp_path / "out") if f.startswith(".") and f != ".cache"]
    assert leftovers == []
    # resume with a fast engine: the finished reference renders are reused
    script.write_text(KILL_SCRIPT.format(here=str(HERE), out=out, slow="FakeExact", files=files))
    subprocess.run([sys.executable, str(script)], check=True, timeout=120)
    doc = json.loads(results.read_text())
    assert doc["suite"]["complete"] is True
    refs = [r for r in doc["records"] if r["renderer"] == "reference"]
    assert len(refs) == 2 and all(r["cache"]["reused"] for r in refs)


# -- the real POV-Ray (the baseline is the fake reference: these cells test the engine's failure modes) -----

needs_povray = pytest.mark.skipif(__import__("shutil").which("povray") is None, reason="povray not installed")


@pytest.mark.povray
@needs_povray
def test_real_povray_parse_error_and_timeout(tmp_path):
    doc, by = _run(tmp_path, {}, renderers=["reference", "povray"], repeat=1,
                   render_options={"povray": {"extra_sdl": "sphere { <0, 0, 0> 1 pigment { colour Nope } }"}})
    pov = by[("hard-shadows", "povray")]
    assert pov["status"] == "error" and "POV-Ray failed" in pov["reason"], pov["reason"]
    assert exit_code(doc) == 1
    doc, by = _run(tmp_path / "t", {}, renderers=["reference", "povray"], repeat=1, timeout_s=0.01,
                   size_scale=0.5)
    pov = by[("hard-shadows", "povray")]
    assert pov["status"] == "error" and "timed out" in pov["reason"], pov["reason"]
    assert by[("hard-shadows", "reference")]["status"] == "reference"


@pytest.mark.povray
def test_real_povray_missing_binary_is_skipped(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent))  # python, but no povray
    doc, by = _run(tmp_path, {}, renderers=["reference", "povray"], repeat=1)
    pov = by[("hard-shadows", "povray")]
    assert pov["status"] == "skipped" and "apt-get install povray" in pov["reason"], pov["reason"]
    assert exit_code(doc) == 0


WARM_SCRIPT = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {here!r})
    from pathlib import Path
    from harness.suite import Suite, SuiteOptions
    if __name__ == "__main__":
        F = "fake_adapters:"
        fakes = {{"reference": F + "FakeReference", "povray": F + "FakeSpecularBias", "mitsuba": F + "FakeExact"}}
        opts = SuiteOptions(outdir=Path({out!r}), renderers=["reference", "povray", "mitsuba"], repeat=1,
                            size_scale=0.1, adapters=fakes)
        t0 = time.perf_counter()
        doc = Suite(opts).run([Path({scene!r})])
        heavy = sorted(m for m in ("mitsuba", "drjit", "numba", "colour", "skimage", "flip_evaluator",
                                   "matplotlib", "OpenImageIO") if m in sys.modules)
        print("HEAVY", heavy, "RENDERED", doc["suite"]["stats"]["rendered"], "T", time.perf_counter() - t0)
""")


def test_warm_run_imports_no_engine_and_no_metric_library(tmp_path):
    script = tmp_path / "warm.py"
    script.write_text(WARM_SCRIPT.format(here=str(HERE), out=str(tmp_path / "out"), scene=str(SCENES[0])))
    subprocess.run([sys.executable, str(script)], check=True, timeout=120, capture_output=True)  # cold
    out = subprocess.run([sys.executable, str(script)], check=True, timeout=120, capture_output=True, text=True)
    line = [x for x in out.stdout.splitlines() if x.startswith("HEAVY")][0]
    assert "HEAVY [] RENDERED 0" in line, line  # the failing povray cell's diagnosis is reused too


@pytest.mark.povray
@pytest.mark.mitsuba
@pytest.mark.skipif(not (ROOT / "harness" / "engines" / "reference" / "adapter.py").exists(),
                    reason="no reference adapter")
def test_real_engines_small(tmp_path):
    """The real reference tracer against the real engines on one small scene (32×24, one render each)."""
    opts = SuiteOptions(outdir=tmp_path, repeat=1, size_scale=0.1)
    doc = Suite(opts).run(SCENES)
    by = {r["renderer"]: r for r in doc["records"]}
    assert by["reference"]["status"] == "reference" and by["reference"]["timing"]["render_s"]["median"] > 0
    for name in ("povray", "mitsuba"):
        rec = by[name]
        assert rec["status"] in ("pass", "warn", "expected-deviation", "skipped"), (name, rec["reason"])
        if rec["status"] != "skipped":
            assert rec["metrics"]["rmse"] is not None and rec["engine"]["version"]
            assert rec["engine_inputs"]
    phy = by["mitsuba-physical"]
    if phy["status"] != "skipped":
        assert phy["reason"] == "measured, not gated" and phy["noise"] and phy["noise_vs_error"]


def test_ray_counts_by_the_reference_rules_are_gated(tmp_path):
    """Issue 13: rays are part of the verdict for an engine that counts by the reference's rules; the same
    image with reflection rays spawned where kr = 0 fails."""
    _, by = _run(tmp_path, {"mitsuba": "FakeReferenceRules"})
    ok = by[("hard-shadows", "mitsuba")]
    assert ok["status"] == "pass" and ok["ray_check"]["status"] == "pass"
    _, by = _run(tmp_path / "b", {"mitsuba": "FakeRaysWhereKrIsZero"})
    bad = by[("hard-shadows", "mitsuba")]
    assert bad["status"] == "fail" and "reflected 17 ≠ 0" in bad["reason"] and bad["metrics"]["identical"]
    assert bad["ray_check"]["status"] == "fail"
    _, by = _run(tmp_path / "c", {"povray": "FakeExact"})  # counts by its own rules: information only
    assert by[("hard-shadows", "povray")]["ray_check"] is None


def test_reference_kernels_compile_once_in_the_parent_with_progress(tmp_path, monkeypatch) -> None:
    """Before the first reference render goes to the local pool the suite compiles the kernels itself (so the
    workers load them instead of compiling side by side) and forwards the compile notices as progress."""
    import reference_tracer
    from harness.suite import CellJob, Suite, SuiteOptions

    calls: list[tuple[str, dict]] = []

    def fake_compile(precision: str, **kwargs) -> float:
        calls.append((precision, kwargs))
        kwargs["notify"]("compiling the reference render kernel (float32)")
        return 0.0

    monkeypatch.setattr(reference_tracer, "compile_kernels", fake_compile)
    events: list[tuple[str, dict]] = []
    suite = Suite(SuiteOptions(outdir=tmp_path, jobs=2), progress=lambda e, **i: events.append((e, i)))
    job = CellJob(key="k", scene_toml="", scene_label="s", renderer="reference", settings={"precision": "float32"})
    suite._compile_reference(job)
    suite._compile_reference(job)  # once per run
    assert [(p, k.get("bvh")) for p, k in calls] == [("float32", True)]
    assert events == [("compile", {"message": "compiling the reference render kernel (float32)"})]
    dask = Suite(SuiteOptions(outdir=tmp_path, executor="dask", jobs=2), progress=lambda e, **i: events.append((e, i)))
    dask._compile_reference(job)
    Suite(SuiteOptions(outdir=tmp_path, jobs=1))._compile_reference(job)
    substitute = CellJob(key="k", scene_toml="", scene_label="s", renderer="reference", settings={},
                         adapter="tests.harness.fake_adapters:Fake")
    Suite(SuiteOptions(outdir=tmp_path, jobs=2))._compile_reference(substitute)
    assert len(calls) == 1  # not for Dask workers, one local worker, or a substitute reference adapter


def test_mesh_scene_through_spawned_workers(tmp_path):
    """A mesh scene runs through the local pool's spawned workers (the cell carries the mesh, not its file):
    results.json names its geometry and the reference's acceleration path, and the report shows them."""
    doc, by = _run(tmp_path, {"reference": "FakeMeshReference", "povray": "FakeMeshExact"},
                   renderers=["reference", "povray"], files=[ROOT / "scenes" / "mirror-mesh.toml"], repeat=1)
    assert by["mirror-mesh", "povray"]["status"] == "pass", by["mirror-mesh", "povray"]["reason"]
    info = doc["scenes"]["mirror-mesh"]
    assert info["geometry"]["triangles"] == 3200 and info["geometry"]["by_type"]["mesh"] == 1
    assert info["geometry"]["meshes"][0]["file"] == "meshes/ripples-40.ply"
    assert info["acceleration"] == {"bvh": True, "bvh_nodes": 7}
    from harness.report import build_report

    html = build_report(tmp_path).read_text(encoding="utf-8")
    assert "3\u202f200 mesh triangles" in html and "reference: BVH, 7 nodes" in html
