"""The HTML report built from a fixture results directory: content, escaping, tolerance, plug-ins, size."""

from __future__ import annotations

import json
import re
import sys
import types
from html.parser import HTMLParser
from pathlib import Path

import pytest
from conftest import EVIL, RENDERERS, SCENES, make_results_dir

import harness.report as report
from harness.cli import main
from harness.report import ReportError, build_report, load_section_json
from harness.report.model import fmt_num, fmt_psnr, fmt_seconds, normalize, safe_relpath, slug
from harness.report.sections import SECTIONS

SIZE_BUDGET = 25 * 1024 * 1024


class _Refs(HTMLParser):
    """Collects every src/href, every <script> and every inline style/event attribute."""

    def __init__(self) -> None:
        super().__init__()
        self.refs: list[str] = []
        self.scripts: list[dict[str, str | None]] = []
        self.handlers: list[str] = []
        self.imgs: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        d = dict(attrs)
        for key in ("src", "href"):
            if d.get(key):
                self.refs.append(d[key] or "")
        if tag == "script":
            self.scripts.append(d)
        if tag == "img":
            self.imgs.append(d.get("src") or "")
        self.handlers.extend(k for k in d if k.startswith("on"))


def _parse(html: str) -> _Refs:
    p = _Refs()
    p.feed(html)
    return p


def _dir_size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


@pytest.fixture
def built(results_dir: Path) -> tuple[Path, str]:
    index = build_report(results_dir, strict=True)
    return results_dir, index.read_text(encoding="utf-8")


def test_builds_every_builtin_section(built: tuple[Path, str]) -> None:
    d, html = built
    assert (d / "index.html").is_file()
    for name in ("summary", "plots", "scenes", "provenance"):
        assert f'id="sec-{name}"' in html and f'href="#sec-{name}"' in html
    for svg in ("plot-psnr.svg", "plot-flip.svg", "plot-time.svg"):
        assert (d / svg).read_text().lstrip().startswith(("<?xml", "<svg")), svg
        assert f'src="{svg}"' in html
    assert (d / "static" / "report.css").is_file() and (d / "static" / "report.js").is_file()


def test_section_interface_is_uniform() -> None:
    for module in SECTIONS:
        assert isinstance(module.name, str) and isinstance(module.title, str)
        assert callable(module.context)
        assert (report.TEMPLATES_DIR / f"section_{module.name}.html.j2").is_file()


def test_matrix_has_a_coloured_linked_cell_per_scene_and_renderer(built: tuple[Path, str]) -> None:
    _, html = built
    matrix = html[html.index('id="rt-matrix"') : html.index("</table>", html.index('id="rt-matrix"'))]
    rows = re.findall(r"<tr data-filter-row.*?</tr>", matrix, re.S)
    assert len(rows) == len(SCENES)
    for row in rows:
        cells = re.findall(r'<td class="cell s-([a-z-]+)"', row)
        assert len(cells) == len(RENDERERS)
    assert 'class="cell s-fail"' in matrix and 'class="cell s-expected-deviation"' in matrix
    assert 'class="cell s-error"' in matrix and 'class="cell s-skipped"' in matrix
    assert 'class="cell s-warn"' in matrix
    assert "24.1 dB" in matrix and "FLIP 0.11" in matrix  # the failing cell's headline metrics
    assert 'href="#scene-mirror-spheres"' in matrix and 'id="scene-mirror-spheres"' in html
    # the fixture is schema v1: its reference rows ("pass", reason "reference") are read as `reference`
    assert 'data-statuses="fail reference skipped warn"' in matrix
    assert all(re.findall(r'<td class="cell s-([a-z-]+)"', row)[0] == "reference" for row in rows)


def test_v2_statuses_headline_scale_fit_and_reproduce(results_dir: Path) -> None:
    """Schema v2: `reference` and `measured` are neutral and not judged; the headline counts only the
    engine cells; a measured cell shows the PSNR after the best-fit scale; a failed cell shows its worst
    pixel and the command that re-renders it."""
    doc = json.loads((results_dir / "results.json").read_text())
    doc["schema_version"] = 2
    cmd = "rtbench compare scenes/mirror-spheres.toml --renderers povray --force --size-scale 0.25"
    for r in doc["records"]:
        if r["renderer"] == "reference" and r["status"] == "pass":
            r["status"] = "reference"
        if (r["scene"], r["renderer"]) == ("hard-shadows", "mitsuba-physical"):
            r["status"], r["reason"] = "measured", "measured, not gated"
            r["metrics"] = {**(r["metrics"] or {}), "psnr": -5.4, "scale_fit": 0.5, "psnr_scaled": 31.25}
        if (r["scene"], r["renderer"]) == ("mirror-spheres", "povray"):
            r["reproduce"], r["worst_pixel"] = cmd, [17, 4]
    (results_dir / "results.json").write_text(json.dumps(doc))
    html = (build_report(results_dir, strict=True)).read_text()
    head = html.split('<nav class="toc">')[0]
    engine_cells = [r for r in doc["records"] if r["renderer"] != "reference"]
    n_pass = sum(r["status"] == "pass" for r in engine_cells)
    assert f"{n_pass} pass</span>" in head and "1 measured</span>" in head and "reference</span>" not in head
    assert 'class="cell s-measured"' in html and "×0.5: 31.2 dB" in html
    assert "−5.4 dB" in html or "-5.4 dB" in html
    assert f"reproduce: <code>{cmd}</code>" in html and "worst pixel (17, 4)" in html
    assert ".s-measured" in (results_dir / "static" / "report.css").read_text()
    legend = html.split('class="legend muted"')[1]
    assert 's-measured">measured</span>' in legend and 's-reference">reference</span>' in legend


def test_expected_deviation_shows_both_distances_and_the_emulated_image(results_dir: Path) -> None:
    """Issue 13: an expected deviation names the emulated image it matched and both PSNRs; a failed cell lists
    the declared deviations that cannot be emulated as probable causes; deviations show scope and emulation."""
    doc = json.loads((results_dir / "results.json").read_text())
    doc["schema_version"] = 2
    rec = next(r for r in doc["records"] if r["renderer"] == "povray")
    rec["status"] = "expected-deviation"
    rec["deviations"] = [{"feature": "attenuation", "engine": "povray", "why": "light[1]: clamp",
                          "expected_effect": "brighter", "terms": ["attenuation"], "scope": {"lights": [1]},
                          "emulation": [{"light": 1, "set": {"attenuation_law": "unclamped"}}]}]
    rec["matched_deviations"] = ["attenuation"]
    rec["emulation"] = {"deviations": ["attenuation"], "status": "pass", "reason": "within thresholds",
                        "psnr": 83.78, "psnr_lecture": 20.3, "metrics": {"psnr": 83.78},
                        "images": {"exr": "images/x/povray.emulated-reference.exr",
                                   "png": "images/x/povray.emulated-reference.png"}}
    other = next(r for r in doc["records"] if r["renderer"] == "mitsuba" and r is not rec)
    other["status"], other["probable_causes"] = "fail", ["refraction-nested"]
    (results_dir / "results.json").write_text(json.dumps(doc))
    html = build_report(results_dir, strict=True).read_text()
    assert "against the emulated reference (attenuation" in html and "83.8 dB" in html and "20.3 dB" in html
    assert 'href="images/x/povray.emulated-reference.png"' in html
    assert "probable cause (declared, not emulated): refraction-nested" in html
    assert "lights 1" in html


def test_scene_blocks_show_images_maps_metrics_deviations_timing_rays_inputs(built: tuple[Path, str]) -> None:
    d, html = built
    block = html[html.index('id="scene-glass-sphere"') :]
    assert "A glass sphere (ior 1.5" in block
    assert 'src="scenes/s2/povray/render.png"' in block
    assert 'data-ref="scenes/s2/reference/render.png"' in block  # swap target
    assert 'src="scenes/s2/povray/flip.png"' in block and 'src="scenes/s2/povray/diff.png"' in block
    assert "data-wipe-range" in block
    assert "transparent-shadows" in block and "POV-Ray tints shadow rays" in block and ">matched<" in block
    assert "bar-render" in block and "bar-wall" in block
    assert "Rays traced" in block and "refraction" in block
    assert '<details class="input">' in block and "show <code>scene.pov</code>" in block
    assert "global_settings" in block  # the .pov text itself, inside the <details>
    assert "RenderError: mitsuba: scene.xml: dielectric" in block
    prov = html[html.index('id="sec-provenance"') :]
    for text in (
        "3f9c2e1d0b7a",
        "AMD EPYC 7B13",
        "rtbench compare scenes/",
        "llvm_ad_rgb",
        "3.7.0.10",
        "ws-01",
    ):
        assert text in prov


def test_missing_files_are_shown_as_missing(built: tuple[Path, str]) -> None:
    _, html = built
    assert "ph-missing" in html and "scenes/s2/mitsuba-physical/render.png" in html
    assert "missing: scenes/s0/povray/scene.ini" in html
    refs = _parse(html)
    assert "scenes/s2/mitsuba-physical/render.png" not in refs.imgs  # never an <img> that cannot load


def test_self_contained_offline_no_base64(built: tuple[Path, str]) -> None:
    d, html = built
    refs = _parse(html)
    for ref in refs.refs:
        assert not re.match(r"^[a-z][a-z0-9+.-]*:", ref, re.I), f"absolute URL in the report: {ref}"
        if ref.startswith("#"):
            continue
        assert (d / ref).is_file(), f"{ref} referenced but not in the output directory"
    assert "data:" not in html and "base64" not in html
    assert [s.get("src") for s in refs.scripts] == ["static/report.js"]
    assert refs.handlers == []  # no inline event handlers
    for asset in (d / "static").iterdir():
        text = asset.read_text()
        assert "http://" not in text and "https://" not in text and "@import" not in text, asset
    for svg in d.glob("*.svg"):
        assert 'xlink:href="http' not in svg.read_text()


def test_hostile_names_are_text_not_markup(tmp_path: Path) -> None:
    d = make_results_dir(tmp_path / "r", scene_names={"hard-shadows": EVIL})
    results = json.loads((d / "results.json").read_text())
    results["records"][1]["reason"] = '"><img src=x onerror=alert(2)>'
    (d / "results.json").write_text(json.dumps(results))
    pov = d / "scenes" / "s0" / "povray" / "scene.pov"
    pov.write_text(pov.read_text() + "\n// </pre><script>alert(3)</script>\n")
    html = build_report(d, strict=True).read_text()
    assert EVIL not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<img src=x" not in html and "&lt;img src=x onerror=alert(2)&gt;" in html
    assert "</pre><script>alert(3)" not in html
    refs = _parse(html)
    assert len(refs.scripts) == 1 and refs.handlers == []


def test_tolerates_minimal_and_null_fields(tmp_path: Path) -> None:
    d = tmp_path / "r"
    d.mkdir()
    records = [
        {"scene": "bare", "renderer": "reference", "status": "pass", "reason": "reference"},
        {
            "scene": "bare",
            "renderer": "povray",
            "status": "fail",
            "metrics": {"psnr": float("inf")},
            "timing": {"render_s": 0.5, "wall_s": None},
            "images": {"png": "nope.png", "flip_map": None},
            "deviations": None,
            "diagnosis": "just a string",
            "rays": {"primary": 10, "bogus": "x"},
        },
        {
            "scene": "bare",
            "renderer": "weird",
            "status": "exploded",
            "metrics": None,
            "timing": None,
            "images": None,
            "engine_inputs": {"../../etc/passwd": "../../etc/passwd", "abs": "/etc/hostname"},
            "engine": None,
            "host": None,
            "noise": {"sigma": None},
        },
        {"renderer": "reference"},
    ]
    (d / "results.json").write_text(
        json.dumps(
            {
                "schema": "rtbench.results",
                "schema_version": 1,
                "records": records,
                "provenance": None,
                "scenes": None,
            }
        )
    )
    html = build_report(d, strict=True).read_text()
    assert "∞ dB" in html and "missing" in html
    assert "root:" not in html  # paths escaping the results dir are refused
    assert 'class="cell s-error"' in html  # an unknown status is shown as an error, not dropped


def test_empty_results_still_build(tmp_path: Path) -> None:
    d = tmp_path / "r"
    d.mkdir()
    (d / "results.json").write_text(json.dumps({"schema": "rtbench.results", "schema_version": 1}))
    html = build_report(d, strict=True).read_text()
    assert "<main>" in html and 'id="sec-summary"' not in html  # sections with nothing to show are absent


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "file not found"),
        ("{not json", "not valid JSON"),
        ('{"schema": "other", "schema_version": 1}', "schema: expected"),
        ('{"schema": "rtbench.results", "schema_version": 9}', "schema_version: expected 1 or 2"),
        ("[1, 2]", "expected a JSON object"),
    ],
)
def test_bad_results_json_is_a_clear_error(tmp_path: Path, content: str | None, message: str) -> None:
    if content is not None:
        (tmp_path / "results.json").write_text(content)
    with pytest.raises(ReportError, match=message) as info:
        build_report(tmp_path)
    assert str(tmp_path / "results.json") in str(info.value)
    assert not (tmp_path / "index.html").exists()


def test_cli_rebuilds_from_results_json(results_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(results_dir)]) == 0
    assert (results_dir / "index.html").is_file()
    assert "index.html" in capsys.readouterr().out
    assert main(["report", str(results_dir / "nowhere")]) == 2
    (results_dir / "results.json").write_text("{")
    assert main(["report", str(results_dir)]) == 2
    err = capsys.readouterr().err
    assert "results.json: line 1" in err and "Traceback" not in err


def test_write_is_atomic_and_leaves_no_temp_files(results_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (results_dir / "index.html").write_text("old")
    broken = types.SimpleNamespace(
        name="broken", title="Broken", context=lambda d, r: (_ for _ in ()).throw(RuntimeError("boom"))
    )
    monkeypatch.setattr("harness.report.sections.SECTIONS", [*SECTIONS, broken])
    with pytest.raises(RuntimeError):
        build_report(results_dir, strict=True)
    assert (results_dir / "index.html").read_text() == "old"  # a failed build never truncates the page
    html = build_report(results_dir).read_text()  # not strict: an error box, the rest is written
    assert "This section could not be built" in html and "RuntimeError: boom" in html
    assert 'id="sec-scenes"' in html
    assert not [p for p in results_dir.rglob(".*") if p.is_file()], "temporary files left behind"


def test_rebuild_is_deterministic(results_dir: Path) -> None:
    first = {p.name: p.read_bytes() for p in [build_report(results_dir), *results_dir.glob("*.svg")]}
    second = {p.name: p.read_bytes() for p in [build_report(results_dir), *results_dir.glob("*.svg")]}
    assert first == second


def test_new_section_plugs_in(results_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The documented plug-in path: a module with name/title/context + a template; None = absent. (Named
    "demo": the real sweep section owns the template name ``section_sweep.html.j2``.)"""
    tdir = tmp_path / "templates"
    tdir.mkdir()
    (tdir / "section_demo.html.j2").write_text(
        '{% import "macros.html.j2" as m %}'
        '<p class="demo">{{ fronts | length }} fronts {{ m.badge("pass") }} {{ fmt_seconds(0.25) }}</p>'
    )
    (results_dir / "demo.json").write_text(json.dumps({"fronts": [1, 2, 3]}))
    raw = json.loads((results_dir / "results.json").read_text())
    raw["sections"] = {"demo": "demo.json"}
    (results_dir / "results.json").write_text(json.dumps(raw))

    def context(d: Path, results: dict) -> dict | None:
        data = load_section_json(d, results, "demo")
        return None if data is None else {"fronts": data["fronts"]}

    demo = types.SimpleNamespace(name="demo", title="Demo section", context=context)
    absent = types.SimpleNamespace(name="stability", title="Stability", context=lambda d, r: None)
    monkeypatch.setattr(report, "EXTRA_TEMPLATE_DIRS", [tdir])
    monkeypatch.setattr("harness.report.sections.SECTIONS", [*SECTIONS[:2], demo, absent, *SECTIONS[2:]])
    html = build_report(results_dir, strict=True).read_text()
    assert '<p class="demo">3 fronts <span class="badge s-pass">pass</span> 250 ms</p>' in html
    assert html.index('id="sec-plots"') < html.index('id="sec-demo"') < html.index('id="sec-scenes"')
    assert 'href="#sec-demo"' in html and "sec-stability" not in html


def test_timing_is_grouped_by_host(tmp_path: Path) -> None:
    d = make_results_dir(tmp_path / "r", hosts=("node-a", "node-b"))
    html = build_report(d, strict=True).read_text()
    assert (d / "plot-time-1.svg").is_file() and (d / "plot-time-2.svg").is_file()
    assert not (d / "plot-time.svg").exists()
    assert "host node-a, not comparable with other hosts" in html
    block = html[html.index('id="scene-hard-shadows"') : html.index('id="scene-mirror-spheres"')]
    assert block.count('class="tgroup"') == 2 and "scaled on its own" in block
    # hosts alternate by record: node-a ran reference + mitsuba, node-b povray + mitsuba-physical
    a, b = (d / "plot-time-1.svg").read_text(), (d / "plot-time-2.svg").read_text()
    assert "reference" in a and "povray" not in a
    assert "povray" in b and "reference" not in b
    norm = normalize(json.loads((d / "results.json").read_text()))
    assert norm["provenance"]["hosts"] == ["node-a", "node-b"]


def test_report_size_budget(built: tuple[Path, str]) -> None:
    d, _ = built
    total = _dir_size(d)
    own = sum(
        (d / n).stat().st_size for n in ("index.html", "plot-psnr.svg", "plot-flip.svg", "plot-time.svg")
    )
    own += _dir_size(d / "static")
    print(
        f"\nreport dir size: {total / 1024:.1f} KiB total (budget {SIZE_BUDGET / 2**20:.0f} MiB); "
        f"report's own files (index.html + SVG plots + static/): {own / 1024:.1f} KiB",
        file=sys.stderr,
    )
    assert total <= SIZE_BUDGET
    assert own < 1024 * 1024


def test_helpers() -> None:
    taken: set[str] = set()
    assert slug("A b", taken) == "scene-a-b" and slug("a-b", taken) == "scene-a-b-2"
    assert slug(EVIL, taken) == "scene-script-alert-1-script"
    assert fmt_psnr(float("inf")) == "∞ dB" and fmt_psnr(None) == "—" and fmt_psnr(40.04) == "40.0 dB"
    assert fmt_num(float("nan")) == "—" and fmt_num(0.00123) == "0.00123" and fmt_num(1e-9) == "1.00e-09"
    assert fmt_seconds(0.05) == "50 ms" and fmt_seconds(2.5) == "2.5 s"


def test_safe_relpath_refuses_escapes(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(b"x")
    assert safe_relpath(tmp_path, "a.png") == "a.png"
    assert safe_relpath(tmp_path, "../a.png") is None
    assert safe_relpath(tmp_path, str(tmp_path / "a.png")) is None
    assert safe_relpath(tmp_path, "b.png") is None and safe_relpath(tmp_path, None) is None


def _pixel_payload(d: Path, key: str) -> dict:
    text = (d / "pixels" / f"{key}.js").read_text(encoding="utf-8")
    prefix = f'(window.RTBENCH_PIXELS = window.RTBENCH_PIXELS || {{}})["{key}"] = '
    assert text.startswith(prefix) and text.endswith(";\n")
    return json.loads(text[len(prefix):-2])


def test_pixel_inspector_data_is_every_engines_image_as_float16(built: tuple[Path, str]) -> None:
    """pixels/<scene id>.js: every readable EXR as float16 (row 0 top, RGB), the worst pixels exactly."""
    import base64

    import numpy as np

    from harness.images import read_image

    d, html = built
    assert 'data-script="pixels/scene-mirror-spheres.js"' in html and 'data-inspect-goto="13,30"' in html
    data = _pixel_payload(d, "scene-mirror-spheres")
    assert (data["width"], data["height"], data["reference"]) == (64, 48, "reference")
    assert [e["renderer"] for e in data["engines"]] == ["reference", "povray", "mitsuba"]  # physical: skipped
    ref = read_image(d / data["engines"][0]["image"])
    assert [e["encoding"] for e in data["engines"]] == ["value", "delta", "delta"]
    for e in data["engines"]:
        img = read_image(d / e["image"])
        got = np.frombuffer(base64.b64decode(e["f16"]), "<f2").reshape(img.shape)
        want = img if e["encoding"] == "value" else img - ref  # the others: their difference to the reference
        np.testing.assert_array_equal(got, want.astype(np.float16))
    (worst,) = data["worst"]  # the failed povray cell
    assert worst["renderer"] == "povray" and worst["pixel"] == [13, 30]
    for name, values in worst["values"].items():
        img = read_image(d / next(e["image"] for e in data["engines"] if e["renderer"] == name))
        assert values == [float(v) for v in img[30, 13]]
    # glass-sphere: mitsuba errored (no image), mitsuba-physical's EXR is there though its PNG is not
    glass = _pixel_payload(d, "scene-glass-sphere")
    assert [e["renderer"] for e in glass["engines"]] == ["reference", "povray", "mitsuba-physical"]
    assert [w["renderer"] for w in glass["worst"]] == ["povray"]  # expected-deviation
