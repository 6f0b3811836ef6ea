"""PovRayAdapter against the real POV-Ray 3.7 binary (small images; no mocks)."""

from __future__ import annotations

import copy
import importlib.util
import os
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from harness.engines.base import EngineUnavailable, RenderError, RenderSettings
from harness.engines.povray import converter as povray_sdl
from harness.engines.povray.adapter import PovRayAdapter, parse_rays, parse_times
from harness.scene import Scene, load_scene, scene_from_dict

pytestmark = [pytest.mark.povray,
              pytest.mark.skipif(shutil.which("povray") is None, reason="povray not installed")]

BASE = {
    "scene": {"name": "x", "max_depth": 1, "ambient": [0.2, 0.2, 0.2], "background": [0.05, 0.1, 0.2]},
    "camera": {"eye": [1.0, 2.0, 7.0], "look_at": [0.3, 0.6, 0.0], "up": [0.0, 1.0, 0.0], "fov": 38.0,
               "width": 64, "height": 40, "samples": 1},
    "light": [{"position": [4.0, 7.0, 5.0], "intensity": [1.0, 0.95, 0.9]}],
    "material": {"red": {"color": [0.8, 0.15, 0.1], "ka": 0.2, "kd": 0.7, "ks": 0.0},
                 "floor": {"color": [0.6, 0.65, 0.7], "ka": 0.1, "kd": 0.8, "ks": 0.0},
                 "blue": {"color": [0.1, 0.2, 0.8], "ka": 0.3, "kd": 0.6, "ks": 0.0}},
    "object": [{"type": "sphere", "center": [-1.2, 1.0, 0.0], "radius": 1.0, "material": "red"},
               {"type": "sphere", "center": [1.4, 0.6, 0.8], "radius": 0.6, "material": "blue"},
               {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "floor"}],
}
GLASS = {"color": [0.9, 0.95, 1.0], "ka": 0.05, "kd": 0.1, "ks": 0.5, "n": 60.0, "kr": 0.1, "kt": 0.8,
         "ior": 1.5}


def feature_scene(name: str) -> Scene:
    """Small asymmetric, non-square scenes, one lecture feature each."""
    d = copy.deepcopy(BASE)
    d["scene"]["name"] = name
    m, objs = d["material"], d["object"]
    if name == "specular":
        m["red"].update(ks=0.6, n=30.0, kr=0.0)
        m["blue"].update(ks=0.3, n=8.0, kr=0.0)
    elif name == "shadows":
        d["light"].append({"position": [-5.0, 4.0, 2.0], "intensity": [0.4, 0.5, 0.6]})
    elif name == "reflection":
        d["scene"]["max_depth"] = 4
        m["red"].update(kr=0.6, ks=0.3, n=40.0)
        m["floor"].update(kr=0.3)
    elif name == "refraction":
        d["scene"]["max_depth"] = 6
        m["glass"] = dict(GLASS)
        objs[1] = {"type": "sphere", "center": [0.6, 0.9, 1.5], "radius": 0.9, "material": "glass"}
    elif name == "transparent-shadow":
        m["glass"] = dict(GLASS, ks=0.0, kd=0.3, kr=0.0, kt=0.5)
        objs[1] = {"type": "sphere", "center": [0.8, 1.2, 1.0], "radius": 0.8, "material": "glass"}
    elif name == "polygons":
        objs[1] = {"type": "polygon", "material": "blue",  # concave L
                   "vertices": [[0.2, 0.0, 1.5], [2.2, 0.0, 1.5], [2.2, 0.6, 1.5], [0.9, 0.6, 1.5],
                                [0.9, 1.8, 1.5], [0.2, 1.8, 1.5]]}
        objs.append({"type": "polygon", "material": "red",
                     "vertices": [[-2.5, 0.01, 2.0], [-0.5, 0.01, 2.5], [-1.0, 0.01, 3.5]]})
    elif name == "attenuation":
        d["light"][0].update(attenuation=[1.0, 0.0, 0.02], intensity=[2.0, 2.0, 2.0])
    elif name == "glass-kt1-ior1":
        d["scene"]["max_depth"] = 2
        m["glass"] = dict(GLASS, ka=0.05, kd=0.2, ks=0.2, n=20.0, kr=0.0, kt=1.0, ior=1.0)
        objs[1] = {"type": "sphere", "center": [0.6, 0.9, 1.5], "radius": 0.9, "material": "glass"}
    elif name == "supersampled":
        d["camera"]["samples"] = 2
    return scene_from_dict(d, name)


FEATURES = ["ambient-diffuse", "specular", "shadows", "reflection", "refraction", "transparent-shadow",
            "polygons", "attenuation", "glass-kt1-ior1", "supersampled"]


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)


@pytest.fixture(scope="module")
def pov() -> PovRayAdapter:
    return PovRayAdapter()


def test_probe(pov):
    info = pov.probe()
    assert info.available and info.version.startswith("3.7")
    assert info.details["path"].endswith("povray")


def test_missing_binary_by_path(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    ad = PovRayAdapter()
    info = ad.probe()
    assert not info.available and info.install_command == "apt-get install povray"
    with pytest.raises(EngineUnavailable) as e:
        ad.render(feature_scene("ambient-diffuse"), RenderSettings(threads=1))
    assert "apt-get install povray" in e.value.install_command


def test_render_output_contract(pov):
    s = feature_scene("shadows")
    out = pov.render(s, RenderSettings(threads=1))
    assert out.image.shape == (40, 64, 3) and out.image.dtype == np.float32
    assert set(out.timing) == {"render_s", "wall_s", "startup_s"}
    assert out.timing["wall_s"] >= out.timing["render_s"] >= 0.0
    assert out.rays is not None and out.rays["primary"] == 64 * 40 and out.rays["shadow"] > 0
    assert "scene.pov" in out.engine_inputs and "light_source" in out.engine_inputs["scene.pov"]
    assert out.deviations == []


def test_orientation_asymmetric_non_square(pov):
    """A bright red sphere left-top, a green one right-bottom, on black: catches mirrored/flipped images."""
    d = copy.deepcopy(BASE)
    d["scene"].update(name="orient", ambient=[1.0, 1.0, 1.0], background=[0.0, 0.0, 0.0])
    d["camera"].update(eye=[0.0, 0.0, 5.0], look_at=[0.0, 0.0, 0.0], width=72, height=40)
    d["light"] = []
    d["material"] = {"r": {"color": [1.0, 0.0, 0.0], "ka": 1.0, "kd": 0.0},
                     "g": {"color": [0.0, 1.0, 0.0], "ka": 1.0, "kd": 0.0}}
    d["object"] = [{"type": "sphere", "center": [-1.8, 0.6, 0.0], "radius": 0.3, "material": "r"},
                   {"type": "sphere", "center": [1.0, -0.5, 1.0], "radius": 0.25, "material": "g"}]
    img = pov.render(scene_from_dict(d, "orient"), RenderSettings(threads=1)).image
    ys, xs = np.nonzero(img[:, :, 0] > 0.5)
    assert xs.mean() < 72 / 2 - 10 and ys.mean() < 40 / 2 - 3          # red: left, top
    ys, xs = np.nonzero(img[:, :, 1] > 0.5)
    assert xs.mean() > 72 / 2 + 3 and ys.mean() > 40 / 2 + 2           # green: right, bottom
    # analytic projection of the red centre (pixel centre convention (px + ½))
    t = np.tan(np.radians(38.0) / 2)
    px = ((-1.8 / 5.0) / (t * 72 / 40) + 1) / 2 * 72 - 0.5
    py = (1 - (0.6 / 5.0) / t) / 2 * 40 - 0.5
    ys, xs = np.nonzero(img[:, :, 0] > 0.5)
    assert abs(xs.mean() - px) < 0.6 and abs(ys.mean() - py) < 0.6


def _reference():
    if importlib.util.find_spec("harness.engines.reference.adapter") is None:
        pytest.skip("harness/engines/reference/adapter.py not written yet")
    from harness.engines import get_adapter

    ref = get_adapter("reference")
    if not ref.probe().available:
        pytest.skip("reference tracer unavailable")
    return ref


@pytest.mark.slow
@pytest.mark.parametrize("name", FEATURES)
def test_agreement_with_reference(pov, name):
    ref = _reference()
    s = feature_scene(name)
    a = pov.render(s, RenderSettings(threads=1))
    b = ref.render(s, RenderSettings(threads=1))
    assert a.deviations == []
    assert psnr(a.image, b.image) >= 75.0


SCENES = Path(__file__).resolve().parents[4] / "scenes"
CANONICAL = sorted(p.stem for p in SCENES.glob("*.toml"))
#: canonical scenes are checked at a reduced, still non-square size (POV-Ray's start-up dominates the cost)
AGREE_W, AGREE_H = 64, 48
AGREE_DB = 75.0


def canonical_scene(name: str) -> Scene:
    return load_scene(SCENES / f"{name}.toml").with_camera(width=AGREE_W, height=AGREE_H)


def neutralise(scene: Scene, deviations) -> Scene:
    """The scene with every declared deviation's cause removed, so that what remains is exactly expressible.
    A deviation feature without a neutraliser here fails the agreement test: each one must be explained."""
    lights = list(scene.lights)
    for dev in deviations:
        if dev.feature == "ray-attenuation":
            # not converted: POV-Ray renders the scene without it (povray_sdl.ray_attenuation_deviation)
            scene = replace(scene, ray_attenuation=None)
            continue
        if dev.feature != "attenuation":
            raise AssertionError(f"no neutraliser for deviation {dev.feature!r}: explain it in this test")
        i = int(re.match(r"light\[(\d+)\]", dev.why).group(1))
        c1, c2, c3 = lights[i].attenuation
        # c1 >= 1 switches the min(1, ·) clamp off; one distance term is what a fade can express
        lights[i] = replace(lights[i], attenuation=(max(c1, 1.0), c2, 0.0) if c2 else (max(c1, 1.0), 0.0, c3))
    return replace(scene, lights=tuple(lights))


def reference_tir_weight(ref) -> float:
    """The weight the reference gives the mirror ray on total internal reflection, from one pixel: the camera
    inside a glass sphere (ior 1.5, kt 0.75, kr 0) looks at its wall with sin θ·ior = 1.35 > 1 (TEAM.md: 1)."""
    d = {"scene": {"name": "tir-probe", "max_depth": 2, "ambient": [0.5, 0.5, 0.5], "background": [0.9, 0.1, 0.3]},
         "camera": {"eye": [0.0, 0.0, 9.0], "look_at": [1.0, 0.0, 9.0], "up": [0.0, 1.0, 0.0], "fov": 10.0,
                    "width": 1, "height": 1, "samples": 1},
         "light": [],
         "material": {"glass": {"color": [0.4, 0.6, 0.8], "ka": 1.0, "kd": 0.0, "ks": 0.0, "kr": 0.0,
                                "kt": 0.75, "ior": 1.5}},
         "object": [{"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 10.0, "material": "glass"}]}
    img = ref.render(scene_from_dict(d, "tir-probe"), RenderSettings(threads=1)).image
    local = 0.5 * 0.8
    return float(img[0, 0, 2]) / local - 1.0


def without_tir_weight_difference(scene: Scene) -> Scene:
    """Transmissive bending materials as kt = 1, kr = 0: then 'TIR mirror ray weighted kt' (the old convention)
    and 'weight 1' (TEAM.md, POV-Ray) give the same image."""
    mats = {k: (replace(m, kt=1.0, kr=0.0) if m.kt > 0 and m.ior != 1.0 else m) for k, m in scene.materials.items()}
    return replace(scene, materials=mats)


@pytest.mark.slow
@pytest.mark.parametrize("name", CANONICAL)
def test_canonical_scene_agreement(pov, name):
    """Every canonical scene: ≥ 75 dB against the reference where POV-Ray expresses it exactly; otherwise the
    declared deviations must explain the whole gap (removing their cause gives ≥ 75 dB) and its sign."""
    ref = _reference()
    s = canonical_scene(name)
    settings = RenderSettings(threads=2)
    a = pov.render(s, settings)
    b = ref.render(s, settings)
    value = psnr(a.image, b.image)
    if not a.deviations:
        if value < AGREE_DB and abs(reference_tir_weight(ref) - 1.0) > 1e-4:  # image is float32
            # The reference still weights the TIR mirror ray by kt (and keeps kr·I_r): a reference bug, not a
            # converter one. Show that it explains the whole gap, then report the known failure.
            n = without_tir_weight_difference(s)
            value_n = psnr(pov.render(n, settings).image, ref.render(n, settings).image)
            assert value_n >= AGREE_DB, f"{name}: {value_n:.2f} dB even with the TIR weights made equal"
            pytest.xfail(f"{name}: {value:.2f} dB: the reference tracer weights the TIR mirror ray by kt, "
                         f"TEAM.md (and POV-Ray) by 1; {value_n:.2f} dB when that cannot matter")
        assert value >= AGREE_DB, f"{name}: {value:.2f} dB with no declared deviation"
        return
    if value >= AGREE_DB:
        return
    if all(d.feature == "attenuation" and "brighter" in d.expected_effect for d in a.deviations):
        # only the clamp min(1, ·) is missing in POV-Ray: it can only be brighter
        assert (a.image - b.image).min() > -1e-3, f"{name}: darker than the reference, not explained"
    n = neutralise(s, a.deviations)
    assert povray_sdl.convert(n).deviations == []
    value_n = psnr(pov.render(n, settings).image, ref.render(n, settings).image)
    assert value_n >= AGREE_DB, f"{name}: {value_n:.2f} dB with the deviations' causes removed"


def test_closed_glass_prism_totally_internally_reflects(pov):
    """The canonical prism (five glass polygons → one union, one interior) shows the orange wall behind the
    camera by two total internal reflections in POV-Ray, with no deviation declared."""
    s = load_scene(SCENES / "total-internal-reflection.toml").with_camera(width=32, height=24)
    out = pov.render(s, RenderSettings(threads=2))
    assert out.deviations == []
    m = re.search(r"^Reflected Rays:\s+(\d+)\s+Total Internal:\s+(\d+)", out.log, re.M)
    assert m and int(m.group(2)) > 0 and int(m.group(1)) == int(m.group(2))  # kr = 0: every mirror ray is TIR
    assert out.rays["reflected"] == int(m.group(1))
    r, g, b = out.image[12, 16]
    assert r > 1.5 * g > 3.0 * b  # the orange backdrop (0.95, 0.55, 0.1), not the blue-grey background


def test_supersampling_renders_n_times_larger(pov):
    out = pov.render(feature_scene("supersampled"), RenderSettings(threads=1))
    assert out.image.shape == (40, 64, 3)
    assert out.rays["primary"] == 4 * 64 * 40
    assert "+W128" in out.extra["command"] and "-A" in out.extra["command"]


def test_antialias_knob(pov):
    opts = {"antialias": 0.1, "antialias_method": 2, "antialias_depth": 2}
    out = pov.render(feature_scene("ambient-diffuse"), RenderSettings(threads=1, options=opts))
    assert out.image.shape == (40, 64, 3)
    cmd = out.extra["command"]
    assert "+A0.1000" in cmd and "+AM2" in cmd and "+R2" in cmd
    assert {k.name for k in pov.quality_knobs()} == {"antialias", "antialias_method", "antialias_depth",
                                                     "max_trace_level"}


def test_max_trace_level_option(pov):
    s = feature_scene("reflection")
    conv = pov.convert(s, RenderSettings(options={"max_trace_level": 2}))
    assert "max_trace_level 2" in conv.engine_inputs["scene.pov"]


def test_deviation_for_clamped_linear_attenuation(pov):
    d = copy.deepcopy(BASE)
    d["scene"]["name"] = "att"
    d["light"][0].update(attenuation=[0.2, 0.5, 0.0], position=[0.0, 1.5, 0.0])
    conv = pov.convert(scene_from_dict(d, "att"), RenderSettings())
    assert len(conv.deviations) == 1
    dev = conv.deviations[0]
    assert dev.terms == ("attenuation",) and "clamp" in dev.why and "brighter" in dev.expected_effect


def test_parse_error_is_render_error_with_povray_message(pov):
    with pytest.raises(RenderError) as e:
        pov.render(feature_scene("ambient-diffuse"),
                   RenderSettings(threads=1, options={"extra_sdl": "sphere { <0,0,0>, oops }"}))
    assert "Parse Error" in e.value.message or "error" in e.value.message.lower()
    assert "oops" in e.value.log or "oops" in e.value.message
    assert not e.value.timed_out


def test_file_io_is_restricted(pov):
    """Even SDL that asks for it cannot read outside the render directory (povray.conf: restricted)."""
    with pytest.raises(RenderError):
        pov.render(feature_scene("ambient-diffuse"),
                   RenderSettings(threads=1, options={"extra_sdl": '#include "/etc/passwd"'}))


def test_timeout(pov):
    with pytest.raises(RenderError) as e:
        pov.render(feature_scene("ambient-diffuse"), RenderSettings(threads=1, timeout_s=0.01))
    assert e.value.timed_out


def test_temporary_directory_removed(pov, tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    pov.render(feature_scene("ambient-diffuse"), RenderSettings(threads=1))
    assert os.listdir(tmp_path) == []


def test_statistics_parsing():
    log = ("Pixels:             2560   Samples:               0   Smpls/Pxl: 0.00\n"
           "Rays:               5872   Saved:                 0   Max Level: 6/6\n"
           "Shadow Ray Tests:              4782   Succeeded:                  1254\n"
           "Reflected Rays:                1656\nRefracted Rays:                1656\n"
           "  Parse Time:       0 hours  0 minutes  0 seconds (0.001 seconds)\n"
           "  Trace Time:       0 hours  0 minutes  1 seconds (1.250 seconds)\n")
    assert parse_rays(log) == {"primary": 2560, "shadow": 4782, "reflected": 1656, "refracted": 1656,
                               "total": 5872 + 4782}
    assert parse_times(log) == {"parse_s": 0.001, "trace_s": 1.25}


def test_ray_attenuation_is_a_declared_deviation_and_pov_renders_it_off(pov):
    """``[scene] ray_attenuation`` has no exact POV-Ray mapping: the converter writes nothing for it and declares
    ``ray-attenuation`` (reflection terms); POV-Ray's image is then the reference's image of the same scene with
    the setting off (≥ 75 dB, the POV-Ray threshold), and differs from the attenuated reference."""
    ref = _reference()
    on = replace(feature_scene("reflection"), ray_attenuation=(1.0, 0.3, 0.0))
    off = feature_scene("reflection")
    conv = povray_sdl.convert(on)
    assert conv.text == povray_sdl.convert(off).text
    devs = [d for d in conv.deviations if d.feature == "ray-attenuation"]
    assert len(devs) == 1 and devs[0].terms == ("reflection",) and devs[0].engine == "povray"
    assert not any(d.feature == "ray-attenuation" for d in povray_sdl.convert(off).deviations)
    a = pov.render(on, RenderSettings(threads=1))
    assert psnr(a.image, ref.render(off, RenderSettings(threads=1)).image) >= 75.0
    assert psnr(a.image, ref.render(on, RenderSettings(threads=1)).image) < 60.0
