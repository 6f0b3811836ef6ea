"""Issue 13: an expected deviation is proven, not assumed — planted bugs that the old verdict excused.

The suite runs here on an in-process executor (one thread), so a monkeypatched converter reaches the render
(POV-Ray itself is a subprocess; its SDL is written in this process)."""

from __future__ import annotations

import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from harness.engines.povray import converter as povray_sdl
from harness.suite import Suite, SuiteOptions

SCENES = Path(__file__).resolve().parents[2] / "scenes"

pytestmark = [pytest.mark.povray, pytest.mark.slow,
              pytest.mark.skipif(shutil.which("povray") is None, reason="povray not installed")]


def _run(out: Path, scene: str | Path) -> dict:
    opts = SuiteOptions(outdir=out, renderers=["reference", "povray"], repeat=1, size_scale=0.25,
                        executor_factory=lambda _spec, _jobs: ThreadPoolExecutor(max_workers=1))
    doc = Suite(opts).run([scene if isinstance(scene, Path) else SCENES / f"{scene}.toml"])
    return {r["renderer"]: r for r in doc["records"]}["povray"]


def test_attenuation_expected_deviation_is_proven_by_its_emulated_image(tmp_path):
    rec = _run(tmp_path, "attenuation")
    assert rec["status"] == "expected-deviation", rec["reason"]
    emu = rec["emulation"]
    assert emu["status"] in ("pass", "warn") and emu["psnr"] >= 75.0 > emu["psnr_lecture"]
    assert emu["images"]["exr"] in rec["reason"] and f"{emu['psnr']:.1f} dB" in rec["reason"]
    assert (tmp_path / emu["images"]["exr"]).exists()
    # scoped: one deviation per clamping light (1 and 2), each emulating only its own light
    devs = [d for d in rec["deviations"] if d["feature"] == "attenuation"]
    assert [d["scope"] for d in devs] == [{"lights": [1]}, {"lights": [2]}]
    assert [e["light"] for d in devs for e in d["emulation"]] == [1, 2]


def test_c1_only_light_37_percent_too_dark_is_a_fail(tmp_path, monkeypatch):
    """The bug of issue 13: the exact c1-only mapping made 37 % too dark (Fade(min(1, 1/c1²)) for c1 = 1.6)
    was `expected-deviation` because another light's deviation covered `attenuation` for the whole scene."""
    real = povray_sdl.convert_attenuation

    def planted(light, scene, index):
        c1, c2, c3 = light.attenuation
        if c2 == 0.0 and c3 == 0.0 and c1 > 0.0:
            return povray_sdl.Fade(min(1.0, 1.0 / c1 ** 2)), None
        return real(light, scene, index)

    monkeypatch.setattr(povray_sdl, "convert_attenuation", planted)
    rec = _run(tmp_path, "attenuation")
    assert rec["status"] == "fail", rec["reason"]
    assert rec["emulation"]["status"] == "fail" and "against the emulated image" in rec["reason"]
    assert rec["matched_deviations"] == []


def test_fitted_fade_and_unclamped_light_are_emulated_together(tmp_path):
    """Light 1 with two distance terms (POV-Ray gets a fitted one-term fade: emulated by that fade) and light 2
    with an active clamp (emulated unclamped): both laws in one emulated image, which POV-Ray matches."""
    text = (SCENES / "attenuation.toml").read_text(encoding="utf-8")
    text = text.replace("attenuation = [0.25, 0.25, 0.0]", "attenuation = [0.3, 0.4, 0.1]")
    f = tmp_path / "attenuation-fit.toml"
    f.write_text(text.replace('name = "attenuation"', 'name = "attenuation-fit"'), encoding="utf-8")
    rec = _run(tmp_path / "out", f)
    assert rec["status"] == "expected-deviation", rec["reason"]
    laws = [e["set"]["attenuation_law"] for d in rec["deviations"] for e in d["emulation"] or []]
    assert laws == ["povray-fade", "unclamped"] and rec["emulation"]["psnr"] >= 75.0
