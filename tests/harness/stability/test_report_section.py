"""The stability report section renders the envelope table, the plot and the per-case grid from stability.json."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from fake_engines import FakeStabilityEngine  # noqa: E402
from test_stability import SyncExecutor  # noqa: E402

from harness.stability.runner import Variant, register_in_results, run_stability  # noqa: E402


@pytest.fixture
def stability_dir(tmp_path, monkeypatch):
    import harness.engines as adapters

    defects = {"reference": "perfect", "povray": "thc2"}
    monkeypatch.setattr(adapters, "get_adapter", lambda name: FakeStabilityEngine(name, defects[name]))
    run_stability(tmp_path, list(defects), quick=True, executor=SyncExecutor(), variants=[Variant(e) for e in defects])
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
    assert register_in_results(tmp_path)
    return tmp_path


def test_section_renders_with_plot_and_mechanisms(stability_dir, monkeypatch):
    import harness.report.sections as sections
    from harness.report import build_report
    from harness.report.sections import stability

    if stability not in sections.SECTIONS:
        monkeypatch.setattr(sections, "SECTIONS", [*sections.SECTIONS, stability])
    index = build_report(stability_dir, strict=True)
    html = index.read_text()
    assert 'id="sec-stability"' in html
    assert "plot-stability.svg" in html and (stability_dir / "plot-stability.svg").is_file()
    assert "absolute thc² threshold" in html
    assert "coverage-tiny-1e-08" in html
    assert "Degenerate input" in html


def test_section_absent_without_stability_json(tmp_path):
    from harness.report.sections import stability

    assert stability.context(tmp_path, {"sections": {}}) is None
