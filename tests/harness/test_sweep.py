"""``rtbench sweep``: the grid, settings/cache-key sharing with compare, the budget planner, the analysis on
hand-made documents, and a tiny real sweep (reference + Mitsuba physical mode, 32×24) in which the error falls as
samples / spp rise; the report section and the CLI."""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness.engines.base import QualityKnob
from harness.scene import load_scene
from harness.suite import scale_scene
from harness.sweep import (
    Cell,
    Sweep,
    SweepOptions,
    analyse,
    drop_order,
    fit_cost,
    forward_vs_backward,
    grid_for,
    harness_knobs,
    load_scenes,
    plan_cuts,
    register_section,
    settings_for,
    time_at_error,
    to_csv,
    upscale,
    work_units,
)

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "scenes" / "hard-shadows.toml"
DEEP = ROOT / "scenes" / "whitted-1980.toml"
BASE = {"precision": "float64", "samples": None, "max_depth": None, "spp": None, "seed": 0, "threads": 1,
        "timeout_s": 600.0, "options": {}}

POV_KNOBS = [
    QualityKnob("antialias", (None, 0.3, 0.1, 0.03, 0.0), "", default=None),
    QualityKnob("antialias_method", (1, 2), "", default=1),
    QualityKnob("antialias_depth", (1, 2, 3, 4), "", default=3),
    QualityKnob("max_trace_level", (1, 2, 3, 4, 6, 8), "", default=None),
]


# -- grid ---------------------------------------------------------------------------------------------------


def test_povray_grid_one_knob_at_a_time():
    scene = load_scene(DEEP)  # max_depth 5
    cells, axes, notes = grid_for(scene, "povray", POV_KNOBS, physical_truth_spp=4096)
    labels = [" ".join(f"{k}={v}" for k, v in c.items()) for c in cells]
    assert labels[:5] == ["antialias=None", "antialias=0.3", "antialias=0.1", "antialias=0.03", "antialias=0.0"]
    assert axes[:5] == ["main"] * 5
    assert {"antialias": 0.1, "antialias_method": 2} in cells  # method around +A0.1
    assert {"antialias": 0.1, "antialias_depth": 1} in cells and {"antialias": 0.1, "antialias_depth": 3} not in cells
    depth_cells = [c for c, a in zip(cells, axes, strict=True) if a == "max_trace_level"]
    assert all(c["antialias"] is None and c["max_trace_level"] < 5 for c in depth_cells)  # below the scene depth
    assert 1 <= len(depth_cells) <= 3
    assert any("above the scene's max_depth" in n for n in notes)
    assert len({json.dumps(c, sort_keys=True) for c in cells}) == len(cells)  # no duplicates


def test_reference_grid_caps_samples_below_the_truth_and_physical_spp_at_a_quarter():
    scene = load_scene(SCENE)
    knobs = [QualityKnob("samples", (1, 2, 4, 8, 16), ""), *harness_knobs("reference")[1:]]
    cells, axes, _ = grid_for(scene, "reference", knobs, physical_truth_spp=4096)
    assert [c["samples"] for c, a in zip(cells, axes, strict=True) if a == "main"] == [1, 2, 4, 8]
    assert {"samples": 1, "precision": "float32"} in cells and {"samples": 1, "resolution_scale": 0.5} in cells
    assert not any(a == "max_depth" for a in axes)  # scene depth 1: nothing below it
    phys = [QualityKnob("spp", (1, 4, 16, 64, 256, 1024), ""), QualityKnob("max_depth", (1, 2), "")]
    cells, axes, notes = grid_for(scene, "mitsuba-physical", phys, physical_truth_spp=1024)
    assert [c["spp"] for c in cells] == [1, 4, 16, 64, 256]
    assert any("truth spp/4" in n for n in notes)


PHYS_KNOBS = [QualityKnob("spp", (1, 4, 16, 64, 256, 1024), "", default=64),
              QualityKnob("max_depth", (1, 2, 3, 4, 6, 8), "", default=None),
              QualityKnob("integrator", ("path", "ptracer"), "", default="path")]


def test_physical_grid_sweeps_the_whole_spp_axis_per_integrator():
    scene = load_scene(DEEP)
    cells, axes, _ = grid_for(scene, "mitsuba-physical", PHYS_KNOBS, physical_truth_spp=1024)
    main = [c for c, a in zip(cells, axes, strict=True) if a == "main"]
    assert [c["spp"] for c in main if "integrator" not in c] == [1, 4, 16, 64, 256]
    assert [c["spp"] for c in main if c.get("integrator") == "ptracer"] == [1, 4, 16, 64, 256]
    assert "integrator" not in axes  # a series knob is never a one-knob cell
    assert all("integrator" not in c for c, a in zip(cells, axes, strict=True) if a == "max_depth")
    s, _ = settings_for("mitsuba-physical", {"spp": 64, "integrator": "ptracer"}, scene, BASE,
                        {k.name: k for k in PHYS_KNOBS})
    assert s["options"] == {"integrator": "ptracer"} and s["spp"] is None  # default spp: compare's key
    s, _ = settings_for("mitsuba-physical", {"spp": 64}, scene, BASE, {k.name: k for k in PHYS_KNOBS})
    assert s["options"] == {}


def test_settings_at_the_defaults_equal_compare_settings():
    """A cell at an engine's defaults has the compare suite's settings, so its cache key is shared."""
    scene = load_scene(DEEP)
    defs = {k.name: k for k in POV_KNOBS}
    s, scale = settings_for("povray", {"antialias": None}, scene, BASE, defs)
    assert s == BASE and scale == 1.0
    s, _ = settings_for("povray", {"antialias": 0.1, "antialias_method": 1, "max_trace_level": 5}, scene, BASE, defs)
    assert s["options"] == {"antialias": 0.1}
    s, _ = settings_for("povray", {"antialias": None, "max_trace_level": 2}, scene, BASE, defs)
    assert s["options"] == {"max_trace_level": 2}
    ref = {k.name: k for k in harness_knobs("reference")}
    s, scale = settings_for("reference", {"samples": 1, "resolution_scale": 0.5}, scene, BASE, ref,
                            harness_owned={"resolution_scale"})
    assert s == BASE and scale == 0.5  # the sweep scales the scene itself
    s, scale = settings_for("reference", {"samples": 1, "resolution_scale": 0.5}, scene, BASE, ref)
    assert s["options"] == {"resolution_scale": 0.5} and scale == 1.0  # the adapter declares it: an option
    s, _ = settings_for("reference", {"samples": 4, "precision": "float32"}, scene, BASE, ref)
    assert s["samples"] == 4 and s["precision"] == "float32"


def test_work_units_and_upscale():
    scene = scale_scene(load_scene(SCENE), 0.1)  # 32×24, no reflection
    assert work_units("reference", {"samples": 2}, scene) == 32 * 24 * 4
    assert work_units("reference", {"samples": 1, "resolution_scale": 0.5}, scene) == 16 * 12
    assert work_units("mitsuba-physical", {"spp": 64}, scene) == 32 * 24 * 64
    assert work_units("povray", {"antialias": 0.0, "antialias_depth": 3}, scene) == 32 * 24 * 9
    import numpy as np

    img = np.arange(12, dtype=np.float32).reshape(2, 2, 3)
    up = upscale(img, 2)
    assert up.shape == (4, 4, 3) and (up[0:2, 0:2] == img[0, 0]).all()


# -- cost model and budget ------------------------------------------------------------------------------------


def test_fit_cost_two_points():
    m = fit_cost([(100.0, 0.2, 1.2, 0.0), (1100.0, 1.2, 2.2, 0.0)])
    assert m.b == pytest.approx(1e-3) and m.a == pytest.approx(0.1) and m.overhead_s == pytest.approx(1.0)
    assert m.run_s(2100.0) == pytest.approx(1.0 + 0.1 + 2.1)
    m = fit_cost([(100.0, 0.2, 31.2, 30.0), (1100.0, 1.2, 2.2, 0.0)])  # a JIT compile is not per-run overhead
    assert m.overhead_s == pytest.approx(1.0)
    m = fit_cost([(100.0, 0.2, 1.7, 0.5), (1100.0, 1.2, 2.7, 0.5)])  # ... unless every run pays it
    assert m.overhead_s == pytest.approx(1.5)
    m = fit_cost([(100.0, 0.5, 0.6, 0.0)])
    assert m.b == pytest.approx(0.005) and m.a == 0.0


def _cell(scene: str, renderer: str, label: str, est: float, axis: str = "main") -> Cell:
    c = Cell(scene=scene, renderer=renderer, knobs={}, axis=axis, label=label)
    c.est_s = est
    return c


def test_each_series_keeps_its_cheapest_cell():
    cells = [_cell("a", "mitsuba-physical", "spp=1", 1), _cell("a", "mitsuba-physical", "spp=64", 20)]
    fwd = [_cell("a", "mitsuba-physical", "spp=1 integrator=ptracer", 1.5),
           _cell("a", "mitsuba-physical", "spp=64 integrator=ptracer", 25)]
    for c in fwd:
        c.series = "ptracer"
    plan_cuts(cells + fwd, budget_s=3)
    assert [c.label for c in cells + fwd if c.status != "cut"] == ["spp=1", "spp=1 integrator=ptracer"]


def test_plan_cuts_most_expensive_first_and_keeps_each_curve_alive():
    cells = [_cell("a", "mitsuba", "s1", 10), _cell("a", "mitsuba", "s2", 11),
             _cell("a", "mitsuba", "d2", 10, "max_depth"), _cell("a", "povray", "off", 1),
             _cell("a", "povray", "0", 3), _cell("b", "mitsuba", "s1", 10)]
    cut = plan_cuts(cells, budget_s=25)
    # the heaviest group (a/mitsuba, 31 s) loses its one-knob cell, then its most expensive main-axis cell
    assert [c.label for c in cut][:2] == ["d2", "s2"]
    kept = [c for c in cells if c.status != "cut"]
    assert sum(c.est_s for c in kept) <= 25
    assert {(c.scene, c.renderer) for c in kept} == {("a", "mitsuba"), ("a", "povray"), ("b", "mitsuba")}
    assert all("budget" in c.reason for c in cut)
    # the run order is the reverse: every group's cheapest main-axis cell before any other cell
    fresh = [_cell("a", "m", "s1", 10), _cell("a", "m", "s2", 11), _cell("a", "m", "d2", 10, "max_depth"),
             _cell("a", "p", "off", 1), _cell("a", "p", "0", 3), _cell("b", "m", "s1", 10)]
    run_order = [(c.scene, c.renderer, c.label) for c in reversed(drop_order(fresh))]
    assert set(run_order[:3]) == {("a", "m", "s1"), ("a", "p", "off"), ("b", "m", "s1")}
    assert run_order[-1] == ("a", "m", "d2")
    # a budget too small even for the protected cells still cuts down to it
    cells = [_cell("a", "x", "1", 5), _cell("b", "x", "1", 6)]
    cut = plan_cuts(cells, budget_s=5)
    assert [c.label for c in cut] == ["1"] and cut[0].scene == "b"


# -- analysis on a hand-made document -------------------------------------------------------------------------


def _doc_cell(cid: str, renderer: str, t: float, lecture: float | None, physical: float | None,
              axis: str = "main") -> dict:
    return {"id": cid, "renderer": renderer, "label": cid, "axis": axis, "role": "cell", "status": "ok",
            "time": {"median": t, "min": t * 0.9, "max": t * 1.1},
            "errors": {"lecture": None if lecture is None else {"flip_mean": lecture, "rmse": lecture,
                                                                "delta_e2000_mean": lecture},
                       "physical": None if physical is None else {"flip_mean": physical, "rmse": physical,
                                                                  "delta_e2000_mean": physical}},
            "on_front": {}}


def test_analyse_fronts_time_to_reach_and_lecture_vs_path():
    cells = [_doc_cell("r1", "reference", 0.01, 0.2, 0.5), _doc_cell("r4", "reference", 0.04, 0.04, 0.45),
             _doc_cell("p0", "povray", 0.02, 0.3, 0.5), _doc_cell("p1", "povray", 0.03, 0.008, 0.46),
             _doc_cell("m1", "mitsuba-physical", 0.05, None, 0.6),
             _doc_cell("m16", "mitsuba-physical", 0.5, None, 0.3)]
    truth = {**_doc_cell("truth", "reference", 1.0, None, 0.44), "role": "truth-lecture"}
    doc = {"scenes": {"s": {"cells": cells, "truths": {"lecture": truth}}}}
    analyse(doc)
    s = doc["scenes"]["s"]
    assert s["fronts"]["lecture"]["flip_mean"] == ["r1", "p1"]  # r4 (0.04, 0.04) is dominated by p1
    assert set(s["fronts"]["physical"]["flip_mean"]) == {"r1", "p1", "r4", "m16"}  # the truth (1.0, 0.44) by m16
    ttr = s["time_to_reach"]["lecture"]
    assert ttr["reference"]["0.05"]["label"] == "r4" and ttr["reference"]["0.01"] is None
    assert ttr["povray"]["0.01"]["label"] == "p1"
    lv = s["lecture_vs_path"]
    assert lv["lecture_best"]["label"] == "truth" and lv["path_beats_it"]["label"] == "m16"
    counts = {(d["renderer"], d["label"]): d["count"] for d in doc["front_counts"]["lecture"]}
    assert counts == {("reference", "r1"): 1, ("povray", "p1"): 1}
    assert cells[3]["on_front"]["lecture"] is True and cells[1]["on_front"]["lecture"] is False


def _fvb_cell(integrator: str, spp: int, t: float, rmse: float, axis: str = "main") -> dict:
    knobs = {"spp": spp} if integrator == "path" else {"spp": spp, "integrator": integrator}
    c = _doc_cell(f"{integrator}{spp}", "mitsuba-physical", t, None, rmse, axis)
    return {**c, "knobs": knobs}


def test_time_at_error_interpolates_log_log():
    pts = [{"error": 0.4, "time": {"median": 1.0}}, {"error": 0.1, "time": {"median": 16.0}}]
    assert time_at_error(pts, 0.2) == pytest.approx(4.0)  # error ∝ t^(-1/2): half the error at 4× the time
    assert time_at_error(pts, 0.5) == 1.0 and time_at_error(pts, 0.05) is None


def test_forward_vs_backward_ratio_reason_and_missing():
    # backward error ∝ 1/sqrt(t); forward needs 4× the time for the same error: ratio 4 at every error
    bwd = [_fvb_cell("path", 4, 1.0, 0.4), _fvb_cell("path", 16, 4.0, 0.2), _fvb_cell("path", 64, 16.0, 0.1)]
    fwd = [_fvb_cell("ptracer", 4, 1.0, 0.8), _fvb_cell("ptracer", 16, 4.0, 0.4),
           _fvb_cell("ptracer", 64, 16.0, 0.2)]
    other = _fvb_cell("path", 64, 8.0, 0.01, axis="max_depth")  # another depth: not on the curve
    scene = {"cells": [*bwd, *fwd, other], "truths": {}, "delta_bsdfs": []}
    r = forward_vs_backward(scene)
    assert r["status"] == "ratio" and r["target"] == pytest.approx(0.2)
    assert r["ratio"] == pytest.approx(4.0)
    lo, hi = r["spread"]  # times ±10 %: 0.9/1.1 … 1.1/0.9 of the ratio
    assert lo == pytest.approx(4.0 * 0.9 / 1.1) and hi == pytest.approx(4.0 * 1.1 / 0.9)
    assert r["bound"] is None and r["note"] == ""  # both times interpolated: a time-to-equal-error ratio
    delta = forward_vs_backward({**scene, "delta_bsdfs": ["mirror"]})
    assert delta["status"] == "no-ratio" and delta["ratio"] is None and "mirror" in delta["reason"]
    assert delta["plateau"]["forward_last"]["spp"] == 64 and delta["plateau"]["backward_best"]["error"] == 0.1
    assert "no plateau" not in delta["reason"]
    # 0.8 → 0.4 → 0.2 over spp 4, 16, 64: exactly the 1/√spp fall, so no plateau reached yet
    assert delta["plateau"]["reached"] is False and delta["plateau"]["fall"] == pytest.approx(1.0)
    flat = forward_vs_backward({"cells": [*bwd, *fwd[:2], _fvb_cell("ptracer", 64, 16.0, 0.38)], "truths": {},
                                "delta_bsdfs": ["mirror"]})
    assert flat["plateau"]["reached"] is True and flat["plateau"]["fall"] < 0.1
    # every forward cell cut: still the delta reason, and it says why no plateau is shown
    cut = forward_vs_backward({"cells": bwd, "truths": {}, "delta_bsdfs": ["mirror"]})
    assert cut["status"] == "no-ratio" and cut["plateau"] is None
    assert "mirror" in cut["reason"] and "no plateau to show: no measured ptracer cell" in cut["reason"]
    missing = forward_vs_backward({"cells": bwd, "truths": {}, "delta_bsdfs": []})
    assert missing["status"] == "missing" and "ptracer" in missing["reason"]
    doc = {"scenes": {"s": scene}}
    analyse(doc)
    assert doc["scenes"]["s"]["forward_vs_backward"]["ratio"] == pytest.approx(4.0)


# -- files -----------------------------------------------------------------------------------------------------


def test_register_section(tmp_path):
    assert register_section(tmp_path) is False
    (tmp_path / "results.json").write_text(json.dumps({"schema": "rtbench.results", "sections": {"bench": "b.json"}}))
    assert register_section(tmp_path) is True
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["sections"] == {"bench": "b.json", "sweep": "sweep.json"}


# -- a tiny real sweep ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """One scene at 32×24: reference samples 1, 2, 4 (truth 16) and Mitsuba physical spp 1, 4, 16, 64 (truth
    1024), main axes only, one run per cell, no budget."""
    pytest.importorskip("harness.engines.reference.adapter")
    out = tmp_path_factory.mktemp("sweep")
    opts = SweepOptions(outdir=out, renderers=["reference", "mitsuba-physical"], budget_s=None, repeat=1,
                        size_scale=0.1, physical_truth_spp=1024, one_at_a_time=False,
                        axes={"reference": {"samples": (1, 2, 4)}, "mitsuba-physical": {"spp": (1, 4, 16, 64)}})
    doc = Sweep(opts).run(load_scenes([SCENE], 0.1))
    return out, doc


def _series(doc: dict, renderer: str, plane: str, metric: str, series: str = "") -> list[float]:
    cells = [c for c in doc["scenes"]["hard-shadows"]["cells"] if c["renderer"] == renderer
             and c["series"] == series]
    assert all(c["status"] == "ok" for c in cells), [(c["label"], c["reason"]) for c in cells]
    return [c["errors"][plane][metric] for c in cells]


@pytest.mark.mitsuba
@pytest.mark.slow
def test_error_falls_as_samples_rise(tiny_sweep):
    _, doc = tiny_sweep
    s = doc["scenes"]["hard-shadows"]
    if s["truths"].get("physical", {}).get("status") != "ok":
        pytest.skip(f"physical truth not rendered: {s['truths'].get('physical', {}).get('reason')}")
    for metric in ("flip_mean", "rmse"):
        ref = _series(doc, "reference", "lecture", metric)
        assert len(ref) == 3 and ref[0] > ref[1] > ref[2], (metric, ref)
    rmse = _series(doc, "mitsuba-physical", "physical", "rmse")
    assert len(rmse) == 4 and all(a > b for a, b in zip(rmse, rmse[1:], strict=False)), rmse
    flip = _series(doc, "mitsuba-physical", "physical", "flip_mean")
    assert flip[0] > flip[-1], flip
    # physical mode is never measured against the lecture truth; the lecture model is a point on the physical plane
    assert all(c["errors"]["lecture"] is None for c in s["cells"] if c["renderer"] == "mitsuba-physical")
    assert s["truths"]["lecture"]["errors"]["physical"]["flip_mean"] is not None
    assert s["fronts"]["lecture"]["flip_mean"] and s["fronts"]["physical"]["flip_mean"]
    assert doc["truths"]["physical"]["spp"] == 1024 and doc["truths"]["lecture"]["samples"] == 16
    # forward (ptracer) on the same spp axis: its error falls too, and this diffuse scene has a ratio
    fwd = _series(doc, "mitsuba-physical", "physical", "rmse", "ptracer")
    assert len(fwd) == 4 and fwd[0] > fwd[-1], fwd
    fvb = s["forward_vs_backward"]
    assert fvb["status"] == "ratio" and fvb["ratio"] > 0 and fvb["spread"][0] <= fvb["ratio"] <= fvb["spread"][1]


@pytest.mark.mitsuba
@pytest.mark.slow
def test_files_cache_and_report(tiny_sweep):
    out, doc = tiny_sweep
    on_disk = json.loads((out / "sweep.json").read_text())
    assert on_disk["schema"] == "rtbench.sweep" and on_disk["schema_version"] == 1
    rows = list(csv.DictReader(io.StringIO((out / "sweep.csv").read_text())))
    assert rows and {r["plane"] for r in rows} >= {"lecture", "physical"}
    assert to_csv(doc) == (out / "sweep.csv").read_text()
    assert (out / "sweep" / "hard-shadows" / "truth-lecture.png").exists()
    # a second run reuses every render and every metric from the cache
    opts = SweepOptions(outdir=out, renderers=["reference", "mitsuba-physical"], budget_s=None, repeat=1,
                        size_scale=0.1, physical_truth_spp=1024, one_at_a_time=False,
                        axes={"reference": {"samples": (1, 2, 4)}, "mitsuba-physical": {"spp": (1, 4, 16, 64)}})
    again = Sweep(opts).run(load_scenes([SCENE], 0.1))
    assert again["run"]["rendered"] == 0 and again["run"]["metrics_computed"] == 0
    # the report shows the section
    from harness import results as res
    from harness.report import build_report

    res.write_results(out, res.new_document(res.provenance(["test"], 1, 1, "local"), ["reference"]))
    assert register_section(out)
    index = build_report(out, strict=True)
    html = index.read_text()
    assert 'id="sec-sweep"' in html and "comparable only inside this one run" in html
    assert "Forward vs backward" in html and "t_forward / t_backward" in html
    svgs = list(out.glob("plot-*sweep-hard-shadows.svg"))
    assert svgs and "<svg" in svgs[0].read_text()


# -- CLI -----------------------------------------------------------------------------------------------------------


def _rtbench(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "tests" / "harness"), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "harness.cli", "sweep", *args], capture_output=True, text=True,
                          env=env, timeout=300, cwd=ROOT)


@pytest.mark.parametrize("args", [["--renderers", "nope"], ["--repeat", "0"], ["--budget-s", "-1"],
                                  ["--size-scale", "0"], ["does-not-exist.toml"], ["--physical-spp", "1"]])
def test_cli_usage_errors(args):
    p = _rtbench(*args, "--no-report")
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr


def test_cli_with_fake_engines(tmp_path):
    """Fake engines declare no knobs: one cell at the defaults each; the fakes render the same image, so the
    lecture error is 0 and the files are written."""
    p = _rtbench(str(SCENE), "--renderers", "reference,povray", "--output", str(tmp_path), "--size-scale", "0.1",
                 "--repeat", "1", "--adapter=reference=fake_adapters:FakeReference",
                 "--adapter=povray=fake_adapters:FakeExact", "--adapter=mitsuba-physical=fake_adapters:FakeExact",
                 "--no-report")
    assert p.returncode == 0, p.stdout + p.stderr
    doc = json.loads((tmp_path / "sweep.json").read_text())
    cells = doc["scenes"]["hard-shadows"]["cells"]
    assert {c["renderer"] for c in cells} == {"reference", "povray"}
    assert all(c["status"] == "ok" for c in cells)
    assert "time (render_s, median) to reach FLIP" in p.stdout


def test_time_metrics_leaves_out_the_first_calls_set_up():
    """The first metrics call of a process pays imports and FLIP's set-up (seconds); the planner charges the
    per-pair cost to every grid cell, so that one-off must not be in it."""
    import time as _time

    from harness.sweep import time_metrics

    calls = []

    def fake(ref, test):
        calls.append(1)
        _time.sleep(0.5 if len(calls) == 1 else 0.001)

    times = time_metrics(None, [None, None], fn=fake)
    assert len(calls) == 3 and len(times) == 2 and max(times) < 0.1


def test_calibration_charges_warm_metrics(tmp_path, monkeypatch):
    """In a real (in-process) sweep with fake engines, a metrics function whose first call costs 1 s is charged
    at its warm cost (the plan records it): with the one-off in the median every cell looked seconds dearer and the
    default budget cut the forward-vs-backward curves down to one spp each."""
    import time as _time
    from concurrent.futures import Executor, Future

    import numpy as np

    import harness.sweep.measure as sw  # where time_metrics looks sweep_metrics up

    monkeypatch.syspath_prepend(str(ROOT / "tests" / "harness"))

    class Sync(Executor):
        def submit(self, fn, /, *args, **kwargs):
            f: Future = Future()
            f.set_result(fn(*args, **kwargs))
            return f

    real, calls = sw.sweep_metrics, []

    def slow_first(ref, test):
        calls.append(1)
        if len(calls) == 1:
            _time.sleep(1.0)
        return real(ref, test)

    real(*(np.zeros((4, 4, 3), dtype=np.float32),) * 2)  # this process's own one-off, outside the measurement
    monkeypatch.setattr(sw, "sweep_metrics", slow_first)
    fakes = {"reference": "fake_adapters:FakeReference", "povray": "fake_adapters:FakeExact",
             "mitsuba-physical": "fake_adapters:FakeExact"}
    opts = SweepOptions(outdir=tmp_path, renderers=["reference", "povray"], repeat=1, size_scale=0.1,
                        adapters=fakes, executor_factory=lambda spec, jobs: Sync())
    doc = Sweep(opts).run(load_scenes([SCENE], 0.1))
    assert calls, "the calibration timed no metrics"
    assert doc["plan"]["metrics_s_per_pair"] < 0.4, doc["plan"]["metrics_s_per_pair"]


def test_forward_vs_backward_without_overlap_is_a_bound():
    """The default-budget sweep of ambient-diffuse (80×60): path at 1 spp (rmse 0.0208) already beats ptracer
    at 4 spp (0.219, its best). Backward's time is then only an upper bound: the ratio is 'at least', not an
    equal-error ratio; the mirror case (forward's cheapest cell already at the target) is 'at most'."""
    bwd = [_fvb_cell("path", 1, 0.06, 0.0208), _fvb_cell("path", 4, 0.08, 0.0115)]
    fwd = [_fvb_cell("ptracer", 1, 0.20, 0.312), _fvb_cell("ptracer", 4, 0.70, 0.2194)]
    r = forward_vs_backward({"cells": [*bwd, *fwd], "truths": {}, "delta_bsdfs": []})
    assert r["status"] == "ratio" and r["target"] == pytest.approx(0.2194)
    assert r["ratio"] == pytest.approx(0.70 / 0.06) and r["bound"] == "lower"
    assert "path's cheapest cell (spp=1, rmse 0.0208)" in r["note"] and "at least" in r["note"]
    up = forward_vs_backward({"cells": [_fvb_cell("path", 1, 0.2, 0.3), _fvb_cell("path", 4, 0.7, 0.2),
                                        _fvb_cell("ptracer", 1, 0.06, 0.02), _fvb_cell("ptracer", 4, 0.08, 0.01)],
                              "truths": {}, "delta_bsdfs": []})
    assert up["bound"] == "upper" and up["ratio"] == pytest.approx(0.06 / 0.7)


def test_report_row_carries_bound_note_and_plateau_state():
    from harness.report.sections.sweep import _fvb_row

    bwd = [_fvb_cell("path", 1, 0.06, 0.0208), _fvb_cell("path", 4, 0.08, 0.0115)]
    fwd = [_fvb_cell("ptracer", 1, 0.20, 0.312), _fvb_cell("ptracer", 4, 0.70, 0.2194)]
    row = _fvb_row("s", forward_vs_backward({"cells": [*bwd, *fwd], "truths": {}, "delta_bsdfs": []}))
    assert row["bound"] == "lower" and "at least" in row["note"]
    delta = _fvb_row("d", forward_vs_backward({"cells": [*bwd, *fwd], "truths": {}, "delta_bsdfs": ["mirror"]}))
    assert delta["plateau"]["reached"] is False and delta["plateau"]["fall"] == pytest.approx(0.50, abs=0.01)


def test_console_line_per_scene():
    from harness.commands.sweep import _fvb_line

    bwd = [_fvb_cell("path", 1, 0.06, 0.0208), _fvb_cell("path", 4, 0.08, 0.0115)]
    fwd = [_fvb_cell("ptracer", 1, 0.20, 0.312), _fvb_cell("ptracer", 4, 0.70, 0.2194)]
    line = _fvb_line(forward_vs_backward({"cells": [*bwd, *fwd], "truths": {}, "delta_bsdfs": []}))
    assert line.startswith("t_forward / t_backward ≥ ×11.7") and "at rmse 0.219" in line
    line = _fvb_line(forward_vs_backward({"cells": [*bwd, *fwd], "truths": {}, "delta_bsdfs": ["mirror", "glass"]}))
    assert line.startswith("no ratio: delta BSDFs (mirror, glass); forward rmse 0.312 → 0.219 (spp 1 → 4)")
    assert "still falling" in line
