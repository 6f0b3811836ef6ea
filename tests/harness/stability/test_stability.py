"""Tests of harness.stability: generators, analytic expectations, measurements, mechanisms, envelope, runner."""

from __future__ import annotations

import json
import math
import sys
from concurrent.futures import Executor, Future
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from harness.scene import SceneError, load_scene, parse_scene
from harness.stability import analytic as A
from harness.stability import cases as C
from harness.stability import generators as G
from harness.stability.envelope import contiguous
from harness.stability.runner import Variant, register_in_results, run_stability

sys.path.insert(0, str(Path(__file__).parent))
from fake_engines import FakeStabilityEngine, analytic_image, expectation_for  # noqa: E402


class SyncExecutor(Executor):
    """Runs each task at submit time, in this process (so monkeypatched adapters are seen)."""

    def submit(self, fn, /, *args, **kwargs):
        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001
            f.set_exception(exc)
        return f


# ---------------------------------------------------------------------------------------------------------
# generators


@pytest.mark.parametrize("case", C.all_cases(), ids=lambda c: c.id)
def test_every_case_scene_is_a_valid_scene_file(case, tmp_path):
    scene = case.build()
    path = G.write_scene(scene, tmp_path)
    again = load_scene(path)
    assert again.content_hash() == scene.content_hash()


def test_scale_scales_every_length():
    a, b = G.shadow_scene(1.0), G.shadow_scene(1e-3)
    assert b.objects[0].radius == pytest.approx(1e-3 * a.objects[0].radius)
    assert np.allclose(b.camera.eye, np.multiply(a.camera.eye, 1e-3))
    assert np.allclose(b.lights[0].position, np.multiply(a.lights[0].position, 1e-3))
    assert b.lights[0].intensity == a.lights[0].intensity  # f_att ≡ 1: no rescaling
    assert G.shadow_scene(1e-3, physical_falloff=True).lights[0].intensity[0] == pytest.approx(1e-6)


def test_translation_moves_everything():
    s = G.shadow_scene(translation=1e6)
    assert np.linalg.norm(np.subtract(s.objects[0].center, G.SHADOW_SPHERE_CENTER)) == pytest.approx(1e6)


def test_coverage_geometry_gives_the_requested_disc():
    for r, D in ((1e-8, 1.0), (1.0, 1e8), (0.01, 1.0)):
        scene, g = G.coverage_scene(r, D)
        e = A.coverage_expectation(scene)
        assert e.extra["radius_px"] == pytest.approx(G.COVERAGE_RADIUS_PX, rel=1e-9)
        assert e.extra["analytic_count"] == 332
        assert abs(e.extra["analytic_count"] - e.extra["disc_area_px"]) / e.extra["disc_area_px"] < 1e-3
        assert e.extra["min_margin_px"] > 0.1


@pytest.mark.parametrize("bad", G.degenerate_inputs(), ids=lambda d: d.name)
def test_degenerate_input_is_rejected_naming_the_field(bad):
    with pytest.raises(SceneError) as info:
        parse_scene(bad.text, bad.name)
    assert bad.field in [e.field for e in info.value.errors]


def test_check_degenerate_all_pass():
    rows = C.check_degenerate()
    assert rows and all(r["status"] == "pass" for r in rows)


# ---------------------------------------------------------------------------------------------------------
# analytic


def test_shadow_expectation_is_scale_and_translation_invariant():
    e1 = A.shadow_expectation(G.shadow_scene(1.0))
    for s in (1e-6, 1e6):
        es = A.shadow_expectation(G.shadow_scene(s))
        assert np.array_equal(es.classes, e1.classes)
        assert np.allclose(es.expected, e1.expected, rtol=1e-9, atol=1e-12)
    et = A.shadow_expectation(G.shadow_scene(translation=1e6))
    assert np.array_equal(et.classes, e1.classes)
    assert np.allclose(et.expected, e1.expected, atol=1e-8)
    assert (e1.classes == 3).sum() > 50 and (e1.classes == 1).sum() > 50


def test_shadow_lambert_value_by_hand():
    """The plane pixel right below the camera axis: kd O_d (n·L̂) from first principles."""
    scene = G.shadow_scene(1.0)
    e = A.shadow_expectation(scene)
    py, px = 40, 60
    assert e.classes[py, px] == 2
    d = A.primary_dirs(scene.camera)[py, px]
    eye = np.asarray(scene.camera.eye)
    t = -eye[1] / d[1]
    p = eye + t * d
    to_l = np.asarray(G.SHADOW_LIGHT) - p
    ndl = to_l[1] / np.linalg.norm(to_l)
    assert e.expected[py, px] == pytest.approx(0.8 * np.array([0.8, 0.8, 0.8]) * ndl)


def test_shadow_mp_certification_agrees_with_float64():
    c, r = (0.0, 1.0, 0.0), 0.5
    assert A.segment_blocked_mp((0.0, 0.0, 0.0), (0.0, 5.0, 0.0), c, r)
    assert not A.segment_blocked_mp((0.0, 0.0, 0.0), (5.0, 0.0, 0.0), c, r)
    assert not A.segment_blocked_mp((0.0, 0.0, 0.0), (0.0, 0.4, 0.0), c, r)  # light below the sphere


def test_tir_expectation_switches_at_the_critical_angle():
    e = A.tir_expectation(G.tir_scene(), C.TIR_BAND_RAD)
    row, dt = e.classes[4], e.extra["theta_minus_critical"][4]
    assert (row[dt < -1e-7] == 0).all() and (row[dt > 1e-7] == 1).all()
    assert (row == A.EXCLUDED).sum() >= 4


def test_exact_sphere_root():
    t = A.ray_sphere_exact([0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, -10.0], 1.0)
    assert float(t) == 9.0
    assert A.ray_sphere_exact([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -10.0], 1.0) is None


# ---------------------------------------------------------------------------------------------------------
# measurements


def test_measure_shadow_counts_leak_and_acne():
    scene = G.shadow_scene(1.0)
    e = A.shadow_expectation(scene)
    img = analytic_image(scene, e)
    ok = C.measure_shadow(img, e, None)
    assert ok.passed and ok.metrics["leak_pixels"] == 0 and ok.metrics["acne_pixels"] == 0
    leaky = img.copy()
    leaky[e.classes == 3] = e.extra["unshadowed"][e.classes == 3]
    m = C.measure_shadow(leaky, e, img)
    assert not m.passed and m.metrics["leak_pixels"] == (e.classes == 3).sum() and m.metrics["change"] > 0.1
    acne = img.copy()
    acne[e.classes == 2] *= 0.5
    m = C.measure_shadow(acne, e, None)
    assert m.metrics["acne_pixels"] >= (e.classes == 2).sum()
    nan = img.copy()
    nan[0, 0] = np.nan
    assert C.measure_shadow(nan, e, None).metrics["nan_pixels"] == 1


def test_measure_coverage_within_one_percent():
    scene, _ = G.coverage_scene(1e-3, 1.0)
    e = A.coverage_expectation(scene)
    img = analytic_image(scene, e)
    assert C.measure_coverage(img, e, None).passed
    ys, xs = np.nonzero(e.classes == 1)
    for k in range(5):  # 5 px of 332: 1.5 % > 1 %
        img[ys[k], xs[k]] = scene.background
    m = C.measure_coverage(img, e, None)
    assert not m.passed and m.metrics["covered_pixels"] == 327


def test_classify_rejects_garbage_and_nan():
    pal = {0: (0.0, 0.0, 1.0), 1: (1.0, 0.0, 0.0)}
    img = np.array([[[0, 0, 1], [1, 0, 0], [0.5, 0.5, 0], [np.nan, 0, 0]]], dtype=np.float32)
    assert C.classify(img, pal).tolist() == [[0, 1, C.OTHER, C.NAN]]


def test_eye_in_plane_accepts_either_but_not_mixed_rows():
    scene = G.plane_view_scene(0.0)
    e = A.plane_view_expectation(scene)
    img = np.zeros((scene.camera.height, scene.camera.width, 3), dtype=np.float32)
    img[:] = scene.background
    assert C.measure_plane_view(img, e, None).passed
    img[3, 5] = G.FLAT_PLANE
    assert not C.measure_plane_view(img, e, None).passed


# ---------------------------------------------------------------------------------------------------------
# envelope


def test_contiguous_run_around_the_pivot():
    st = {1e-6: "fail", 1e-4: "pass", 1.0: "pass", 1e4: "pass", 1e6: "fail"}
    run = contiguous(st, 1.0)
    assert (run["lo"], run["hi"], run["fail_below"], run["fail_above"]) == (1e-4, 1e4, 1e-6, 1e6)
    assert contiguous({1.0: "fail"}, 1.0) is None


# ---------------------------------------------------------------------------------------------------------
# runner + mechanisms with fake engines


@pytest.fixture
def fake_adapters(monkeypatch):
    import harness.engines as adapters

    defects = {"povray": "thc2", "mitsuba": "clipper", "mitsuba-physical": "leaky", "reference": "perfect"}

    def get_adapter(name):
        return FakeStabilityEngine(name, defects[name])

    monkeypatch.setattr(adapters, "get_adapter", get_adapter)
    return defects


def _mech(doc, engine):
    return {m["mechanism"]: m for m in doc["mechanisms"] if m["engine"] == engine}


def test_runner_finds_each_fake_defect_and_its_mechanism(fake_adapters, tmp_path):
    doc = run_stability(
        tmp_path,
        ["reference", "povray", "mitsuba", "mitsuba-physical"],
        quick=False,
        executor=SyncExecutor(),
        variants=[Variant(e) for e in fake_adapters],
        write_images=False,
    )
    data = json.loads((tmp_path / "stability.json").read_text())
    assert data["schema"] == "rtbench.stability" and data["schema_version"] == 1
    assert (tmp_path / data["scenes"]["scale-1e-06"]).is_file()
    res = {(r["engine"], r["case"]): r for r in data["results"]}
    assert all(r["status"] == "pass" for (e, _), r in res.items() if e == "reference")

    clip = _mech(doc, "mitsuba")
    assert set(clip) == {"clip distance"}
    assert "(1e+03, 10000]" in clip["clip distance"]["figure"]
    env = {e["engine"]: e for e in doc["envelope"]}
    assert env["mitsuba"]["coverage_far"]["min_ratio"] == pytest.approx(1e-3)
    assert env["mitsuba"]["coverage_tiny"]["min_ratio"] == pytest.approx(1e-8)

    thc = _mech(doc, "povray")
    assert set(thc) == {"absolute thc² threshold"}
    assert "1e-10" in thc["absolute thc² threshold"]["figure"]
    assert env["povray"]["coverage_tiny"]["min_ratio"] == pytest.approx(1e-4)

    leak = _mech(doc, "mitsuba-physical")
    assert set(leak) == {"fixed epsilon"}
    assert "100 % of the cast shadow leaks" in leak["fixed epsilon"]["figure"]
    assert env["mitsuba-physical"]["scale"]["lo"] == pytest.approx(1e-3)
    assert env["mitsuba-physical"]["scale"]["fail_below"] == pytest.approx(1e-4)
    assert env["reference"]["scale"]["lo"] == 1e-6 and env["reference"]["scale"]["hi"] == 1e6
    assert env["reference"]["translation"]["hi"] == 1e6


def test_runner_marks_an_unavailable_engine_skipped(monkeypatch, tmp_path):
    import harness.engines as adapters
    from harness.engines.base import EngineInfo

    class Missing(FakeStabilityEngine):
        def probe(self):
            return EngineInfo(name=self.name, available=False, reason="not installed", install_command="apt")

    monkeypatch.setattr(adapters, "get_adapter", lambda name: Missing(name))
    doc = run_stability(tmp_path, ["povray"], quick=True, executor=SyncExecutor(), write_images=False)
    assert {r["status"] for r in doc["results"]} == {"skipped"}
    assert doc["results"][0]["reason"] == "not installed"


def test_register_in_results(tmp_path):
    assert not register_in_results(tmp_path)
    (tmp_path / "results.json").write_text(json.dumps({"schema": "rtbench.results", "sections": {"x": "y"}}))
    assert register_in_results(tmp_path)
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["sections"] == {"x": "y", "stability": "stability.json"}


# ---------------------------------------------------------------------------------------------------------
# the real reference tracer


def test_reference_float64_passes_every_case(tmp_path):
    """The contract: float64 (robust, scale-aware) passes every case from 1e-6 to 1e6, coverage to r/D = 1e-8,
    zero acne, zero leak, no NaN."""
    pytest.importorskip("reference_tracer")
    v = Variant("reference", "float64/robust/scale-aware", "float64", "robust", "scale-aware")
    doc = run_stability(tmp_path, ["reference"], executor=SyncExecutor(), variants=[v], write_images=False)
    bad = [f"{r['case']}: {r['summary'] or r['reason']}" for r in doc["results"] if r["status"] != "pass"]
    assert not bad, "\n".join(bad)
    for r in doc["results"]:
        m = r["metrics"]
        assert m.get("nan_pixels", 0) == 0
        assert m.get("leak_pixels", 0) == 0 and m.get("acne_pixels", 0) == 0
    assert len(doc["results"]) == len(C.all_cases())


def test_reference_float32_envelope_is_measured_not_hidden(tmp_path):
    """float32 runs and its failures are reported (translation 1e6 is beyond float32 for a 0.5-unit gap)."""
    pytest.importorskip("reference_tracer")
    v = Variant("reference", "float32/robust/scale-aware", "float32", "robust", "scale-aware")
    doc = run_stability(tmp_path, ["reference"], quick=True, executor=SyncExecutor(), variants=[v], write_images=False)
    res = {r["case"]: r for r in doc["results"]}
    assert res["scale-1e+00"]["status"] == "pass"
    assert res["translation-1e+06"]["status"] == "fail"
    assert res["translation-1e+06"]["mechanism"]["name"]
    assert math.isfinite(doc["envelope"][0]["translation"]["hi"])


@pytest.mark.slow
def test_command_quick_writes_json_and_registers(tmp_path):
    pytest.importorskip("reference_tracer")
    from harness.cli import main

    (tmp_path / "results.json").write_text(
        json.dumps(
            {
                "schema": "rtbench.results",
                "schema_version": 1,
                "provenance": {},
                "scenes": {},
                "renderers": [],
                "records": [],
            }
        )
    )
    code = main(["stability", "--quick", "--renderers", "reference", "--output", str(tmp_path), "--jobs", "1"])
    assert code == 0
    data = json.loads((tmp_path / "stability.json").read_text())
    assert data["provenance"]["quick"] is True
    assert json.loads((tmp_path / "results.json").read_text())["sections"]["stability"] == "stability.json"


def test_command_rejects_unknown_renderer(tmp_path, capsys):
    from harness.cli import main

    assert main(["stability", "--renderers", "nope", "--output", str(tmp_path)]) == 2
    assert "unknown renderer 'nope'" in capsys.readouterr().err


def test_ray_attenuation_expectation_by_hand():
    """Centre pixel of the 48×36 view (between pixel centres: use the 4 around it): d = s/|d_z|; at s = 1 the
    mirror ray of the pixel nearest the axis is ~1 long: w ≈ 1/(1 + 0.1 + 0.02)."""
    from harness.stability.generators import FLAT_BACK, RAY_ATTENUATION, ray_attenuation_scene

    for s in (1e-6, 1.0, 1e6):
        sc = ray_attenuation_scene(s)
        e = A.ray_attenuation_expectation(sc)
        seg = e.extra["segment"]
        assert seg.min() >= s and seg.max() < 1.2 * s  # fov 40°: |d_z| ≥ cos of the corner angle
        c1, c2, c3 = RAY_ATTENUATION
        d = float(seg[18, 24])
        w = min(1.0, 1.0 / (c1 + c2 * d + c3 * d * d))
        np.testing.assert_allclose(e.expected[18, 24], np.array(FLAT_BACK) * w, rtol=1e-12)
    assert A.ray_attenuation_expectation(ray_attenuation_scene(1e6)).extra["w"].max() < 1e-10


def test_ray_attenuation_family_reference_both_precisions_and_declared_pov(tmp_path, monkeypatch):
    """The reference passes the family in float64 and float32; an engine that declares the deviation and renders
    the setting off (a fake POV-Ray: the image without w) is reported skipped with the declared deviation."""
    pytest.importorskip("reference_tracer")
    cases = [c for c in C.all_cases() if c.family == "ray-attenuation"]
    assert [c.param for c in cases] == [1e-6, 1e-3, 1.0, 1e3, 1e6]
    variants = [Variant("reference", "float64/robust/scale-aware", "float64", "robust", "scale-aware"),
                Variant("reference", "float32/robust/scale-aware", "float32", "robust", "scale-aware")]
    monkeypatch.setattr(C, "all_cases", lambda: cases)
    doc = run_stability(tmp_path, ["reference"], executor=SyncExecutor(), variants=variants, write_images=False)
    bad = [f"{r['variant']} {r['case']}: {r['summary']}" for r in doc["results"] if r["status"] != "pass"]
    assert not bad, "\n".join(bad)

    import harness.engines as adapters

    class Unattenuated(FakeStabilityEngine):
        def render(self, scene, settings):
            out = super().render(scene, settings)
            w = expectation_for(scene).extra["w"][..., None]
            return replace(out, image=(out.image / w).astype(np.float32))

    monkeypatch.setattr(adapters, "get_adapter", lambda name: Unattenuated(name))
    doc = run_stability(tmp_path / "pov", ["povray"], executor=SyncExecutor(), variants=[Variant("povray")],
                        write_images=False)
    res = {r["case"]: r for r in doc["results"]}
    assert res["ray-attenuation-1e-06"]["status"] == "pass"  # w = 1 − 1e-7: nothing to see
    assert res["ray-attenuation-1e+00"]["status"] == "skipped"
    assert "declared deviation ray-attenuation" in res["ray-attenuation-1e+00"]["reason"]


# ---------------------------------------------------------------------------------------------------------
# ray-attenuation failures: an engine limit is named and proven, never "unexplained"


def _ray_att_result(engine: str, seg: float, image: np.ndarray) -> dict:
    """The runner's result dict for one ray-attenuation case rendered as ``image``."""
    case = next(c for c in C.all_cases() if c.id == f"ray-attenuation-{seg:.0e}")
    m = case.measure(image, case.expect(case.build()), None)
    return {"case": case.id, "family": case.family, "param": seg, "engine": engine, "variant": "default",
            "precision": "float64", "status": "pass" if m.passed else "fail", "metrics": m.metrics,
            "summary": m.summary}


def _pov_scale_drop() -> dict:
    """POV-Ray's measured scale-1e-05 result (its 1e-4 minimum hit distance: lit plane hits up to t = 9.996e-05
    dropped, from t = 1.003e-4 drawn)."""
    return {"case": "scale-1e-05", "family": "scale", "param": 1e-5, "engine": "povray", "variant": "default",
            "precision": "float64", "status": "fail",
            "metrics": {"leak_pixels": 0, "shadow_pixels": 73, "acne_pixels": 1930, "lit_pixels": 2873,
                        "dark_lit_pixels": 1891, "lit_plane_pixels": 2834, "sphere_lost_fraction": 0.0,
                        "dark_t_range": [3.956e-05, 9.996e-05], "drawn_t_range": [1.0027e-4, 3.727e-4]},
            "summary": "acne"}


def test_ray_attenuation_primary_lost_is_the_engines_minimum_hit_distance():
    """All background at segment 1e-6 (POV-Ray: the mirror is 5e-7 from the eye, under its 1e-4 minimum hit
    distance): fail, mechanism fixed epsilon, proven by the same engine's scale-family drop; without that
    evidence still fixed epsilon at a small scale but marked not cross-checked."""
    from harness.stability.mechanisms import FIXED_EPSILON, attach_mechanisms

    sc = G.ray_attenuation_scene(1e-6)
    bg = np.broadcast_to(np.asarray(sc.background, dtype=np.float32), (36, 48, 3)).copy()
    r = _ray_att_result("povray", 1e-6, bg)
    assert r["status"] == "fail" and r["metrics"]["primary_lost_pixels"] == 36 * 48
    assert r["metrics"]["primary_t_range"][1] < 6e-7
    doc = {"results": [r, _pov_scale_drop()]}
    attach_mechanisms(doc)
    mech = r["mechanism"]
    assert mech["name"] == FIXED_EPSILON
    assert "scale-1e-05" in mech["evidence"] and "9.996e-05" in mech["evidence"]
    assert "minimum hit distance in (9.996e-05, 0.0001003]" in mech["figure"]
    group = next(g for g in doc["mechanisms"] if g["mechanism"] == FIXED_EPSILON)
    assert "ray-attenuation-1e-06" in group["cases"] and "ray-attenuation:" in group["figure"]

    alone = {"results": [_ray_att_result("povray", 1e-6, bg)]}
    attach_mechanisms(alone)
    assert alone["results"][0]["mechanism"]["name"] == FIXED_EPSILON
    assert "not cross-checked" in alone["results"][0]["mechanism"]["evidence"]


def test_ray_attenuation_reflected_ray_lost_is_named():
    """Black at segment 1e6 (the mirror ray's miss value w(∞)·background = 0, what Mitsuba rendered while its
    stand-in rectangle had no normal): 'reflected ray lost', not float32 precision or unexplained — although
    the expected pixels (~4e-11) are themselves within the black palette tolerance."""
    from harness.stability.mechanisms import RAY_LOST, attach_mechanisms

    r = _ray_att_result("mitsuba", 1e6, np.zeros((36, 48, 3), dtype=np.float32))
    r["precision"] = "float32"
    assert r["status"] == "fail" and r["metrics"]["reflected_lost_pixels"] == 36 * 48
    attach_mechanisms({"results": [r]})
    assert r["mechanism"]["name"] == RAY_LOST
    ok = _ray_att_result("mitsuba", 1e6, A.ray_attenuation_expectation(G.ray_attenuation_scene(1e6))
                         .expected.astype(np.float32))
    assert ok["status"] == "pass" and ok["metrics"]["reflected_lost_pixels"] == 0


@pytest.mark.povray
@pytest.mark.skipif(__import__("shutil").which("povray") is None, reason="povray not installed")
def test_real_povray_ray_attenuation_1e_6_is_its_minimum_hit_distance(tmp_path, monkeypatch):
    """Real POV-Ray: ray-attenuation at segment 1e-6 fails (every pixel background) and is explained by the
    minimum hit distance its own scale-1e-05 case shows — an explicit, proven engine limit."""
    cases = [c for c in C.all_cases() if c.id in ("scale-1e-05", "ray-attenuation-1e-06")]
    monkeypatch.setattr(C, "all_cases", lambda: cases)
    doc = run_stability(tmp_path, ["povray"], executor=SyncExecutor(), variants=[Variant("povray")],
                        write_images=False)
    res = {r["case"]: r for r in doc["results"]}
    r = res["ray-attenuation-1e-06"]
    assert r["status"] == "fail", r["summary"]
    assert r["metrics"]["primary_lost_pixels"] == r["metrics"]["pixels"]
    assert r["mechanism"]["name"] == "fixed epsilon", r["mechanism"]
    assert "scale-1e-05" in r["mechanism"]["evidence"]


def test_a_rerun_renders_only_what_is_missing(fake_adapters, tmp_path):
    """Every finished render is kept in OUT/.cache as it arrives: a second run renders nothing and gives the same
    results; a run that lost one case's render (an interrupted run) renders exactly that one again."""
    from harness.cache import Cache

    def run():
        return run_stability(tmp_path, ["reference", "povray"], quick=True, executor=SyncExecutor(),
                             variants=[Variant("reference"), Variant("povray")], write_images=False)

    def verdicts(doc):
        return [(r["engine"], r["case"], r["status"], r["reason"], r["summary"]) for r in doc["results"]]

    first = run()
    n = len(first["results"])
    assert first["provenance"]["cache"] == {"rendered": n, "reused": 0}
    second = run()
    assert second["provenance"]["cache"] == {"rendered": 0, "reused": n}
    assert verdicts(second) == verdicts(first)
    entries = sorted((tmp_path / ".cache" / "render").iterdir())
    assert len(entries) == n
    import shutil

    shutil.rmtree(entries[0])  # as if the run had been killed before this render came back
    third = run()
    assert third["provenance"]["cache"] == {"rendered": 1, "reused": n - 1}
    assert verdicts(third) == verdicts(first)
    assert Cache(tmp_path / ".cache").load_render(entries[0].name) is not None
    forced = run_stability(tmp_path, ["reference"], quick=True, executor=SyncExecutor(),
                           variants=[Variant("reference")], write_images=False, force=True)
    assert forced["provenance"]["cache"]["reused"] == 0
