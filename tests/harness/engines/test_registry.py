"""The engine registry: built-ins, roles, and third-party engines from the entry-point group rtbench.engines."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from harness import cache, engines
from harness.engines.base import RenderSettings
from harness.engines.spec import BENCHMARK_PEER, LECTURE_TRUTH, PHYSICAL_TRUTH, EngineSpec
from harness.scene import load_scene

ROOT = Path(__file__).resolve().parents[3]

TOY = textwrap.dedent('''
    """A toy third-party engine: a flat grey image."""
    from harness.engines.spec import EngineSpec

    ENGINE = EngineSpec(name="toy", adapter="toy_rtbench.adapter:ToyAdapter", thresholds={"psnr": 40.0},
                        install="pip install toy-rtbench", dists=("toy-rtbench",))
    ''')
TOY_ADAPTER = textwrap.dedent('''
    import numpy as np

    from harness.engines.base import Conversion, EngineInfo, RenderOutput
    from toy_rtbench import shading


    class ToyAdapter:
        name = "toy"
        lecture_model = True
        deterministic = True

        def probe(self):
            return EngineInfo("toy", True, version="0.1")

        def convert(self, scene, settings):
            return Conversion({}, [])

        def render(self, scene, settings):
            img = np.full((scene.camera.height, scene.camera.width, 3), shading.GREY, np.float32)
            return RenderOutput(img, {"render_s": 0.0, "wall_s": 0.0}, self.probe())

        def quality_knobs(self):
            return []
    ''')


def _distribution(root: Path, entry_points: str, name: str = "toy_rtbench") -> Path:
    """A tiny installed distribution on ``root``: its package and a ``*.dist-info`` with entry_points.txt."""
    pkg = root / "toy_rtbench"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(TOY)
    (pkg / "adapter.py").write_text(TOY_ADAPTER)
    (pkg / "shading.py").write_text("GREY = 0.25\n")
    info = root / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name.replace('_', '-')}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(entry_points)
    return root


@pytest.fixture
def plugin_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    def install(entry_points: str) -> Path:
        root = _distribution(tmp_path / "site", entry_points)
        monkeypatch.syspath_prepend(str(root))
        engines.reload()
        return root

    yield install
    engines.reload()
    cache._engine_fingerprint.cache_clear()


def test_builtin_roles() -> None:
    assert engines.names()[:4] == engines.RENDERERS == ("reference", "povray", "mitsuba", "mitsuba-physical")
    assert engines.lecture_truth() == "reference"
    assert engines.physical_truth() == "mitsuba-physical"
    assert set(engines.benchmark_peers()) == {"povray", "mitsuba"}
    assert engines.with_role(LECTURE_TRUTH) == ["reference"] and engines.with_role(PHYSICAL_TRUTH)
    assert BENCHMARK_PEER in engines.spec("povray").roles
    assert engines.thresholds("reference") == {} and engines.thresholds("mitsuba-physical") == {}
    assert engines.thresholds("povray")["psnr"] == 75.0 and engines.thresholds("mitsuba")["psnr"] == 100.0
    with pytest.raises(KeyError, match="unknown renderer 'nope'"):
        engines.spec("nope")


def test_an_entry_point_adds_an_engine(plugin_path) -> None:
    plugin_path("[rtbench.engines]\ntoy = toy_rtbench:ENGINE\n")
    assert engines.names() == (*engines.RENDERERS, "toy")
    assert engines.plugin_errors() == []
    s = engines.spec("toy")
    assert isinstance(s, EngineSpec) and s.package == "toy_rtbench"
    assert engines.thresholds("toy") == {"psnr": 40.0}
    scene = load_scene(ROOT / "scenes" / "hard-shadows.toml").with_camera(width=4, height=3)
    out = engines.get_adapter("toy").render(scene, RenderSettings())
    assert out.image.shape == (3, 4, 3) and np.all(out.image == np.float32(0.25))
    # its fingerprint follows its own package's imports (shading.py) without importing it anew
    sources = cache.engine_source_files("toy")
    files = {p.name for p in sources}
    assert {"__init__.py", "adapter.py", "shading.py", "base.py"} <= files
    assert ROOT / "harness" / "scene" / "model.py" in sources  # base.py imports the scene model
    # the CLI sees it too
    from harness.thresholds import thresholds_for

    assert thresholds_for("toy")["psnr"] == 40.0


def test_a_broken_or_clashing_entry_point_is_reported_not_fatal(plugin_path) -> None:
    plugin_path("[rtbench.engines]\npovray = toy_rtbench:ENGINE\nbroken = toy_rtbench:MISSING\n"
                "other = toy_rtbench:ENGINE\n")
    assert engines.names() == engines.RENDERERS
    errors = engines.plugin_errors()
    assert any(e.startswith("povray") and "built-in" in e for e in errors)
    assert any(e.startswith("broken") and "AttributeError" in e for e in errors)
    assert any(e.startswith("other") and "named 'toy'" in e for e in errors)
    assert engines.spec("povray").adapter.startswith("harness.engines.povray.")


def test_compare_runs_an_entry_point_engine_end_to_end(tmp_path: Path) -> None:
    """``rtbench compare --renderers toy`` with the toy distribution on PYTHONPATH (its cells run in spawned
    pool workers, which find it the same way): the engine's cell is judged with its own default thresholds."""
    import json
    import os
    import subprocess
    import sys

    site = _distribution(tmp_path / "site", "[rtbench.engines]\ntoy = toy_rtbench:ENGINE\n")
    # the toy renders the fake reference's image exactly (tests/harness/fake_adapters.py)
    (site / "toy_rtbench" / "adapter.py").write_text("from fake_adapters import FakeExact as ToyAdapter  # noqa\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(ROOT / "tests" / "harness"), str(ROOT)])
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(ROOT / "scenes" / "hard-shadows.toml"),
                        "--renderers", "toy", "--output", str(out), "--size-scale", "0.1", "--repeat", "1",
                        "--adapter=reference=fake_adapters:FakeReference", "--no-report"],
                       capture_output=True, text=True, env=env, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    doc = json.loads((out / "results.json").read_text())
    assert doc["renderers"] == ["reference", "toy"]
    toy = next(r for r in doc["records"] if r["renderer"] == "toy")
    assert toy["status"] == "pass" and toy["thresholds"]["psnr"] == 40.0, toy
