"""The report in a real browser: Debian's headless Chromium driven by Playwright, opened from file://.

Checks every <img> loads, no console errors, the filters and the swap/wipe controls work, no horizontal
overflow at 800 px; saves full-page screenshots to tests/artifacts/report/ (look at them). Skipped only when
/usr/bin/chromium (Debian's chromium package) or the playwright package is absent.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import EVIL, make_results_dir

from harness.report import build_report

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "report"
ARGS = [
    "--no-sandbox",
    "--headless",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.exists(),
        reason="Debian chromium not installed at /usr/bin/chromium "
        "(apt-get install chromium); the browser check needs it",
    ),
]
sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright Python package is not installed")


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        yield b
        b.close()


@pytest.fixture(scope="module")
def report_url(tmp_path_factory: pytest.TempPathFactory) -> str:
    d = make_results_dir(tmp_path_factory.mktemp("browser") / "results")
    return build_report(d, strict=True).resolve().as_uri()


class Page:
    """A page plus everything it logged."""

    def __init__(self, browser: Any, url: str, width: int) -> None:
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.dialogs: list[str] = []
        self.page = browser.new_page(viewport={"width": width, "height": 900})
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("dialog", lambda d: (self.dialogs.append(d.message), d.dismiss()))
        self.page.goto(url, wait_until="load")

    def js(self, script: str, arg: Any = None) -> Any:
        return self.page.evaluate(script, arg)

    def click_filter(self, mode: str) -> None:
        """Click a filter's label, as a user does (the radio itself is visually hidden)."""
        self.page.locator(".filters .seg label", has_text=mode).click()
        assert self.page.locator(f'input[name="rt-filter"][value="{mode}"]').is_checked()

    def visible_rows(self) -> list[str]:
        return self.js("""() => [...document.querySelectorAll('#rt-matrix tr[data-filter-row]')]
                           .filter(r => r.offsetParent !== null).map(r => r.dataset.scene)""")


def _check_loaded(p: Page) -> None:
    p.page.wait_for_function("() => [...document.images].every(i => i.complete)")
    broken = p.js(
        "() => [...document.images].filter(i => !(i.naturalWidth > 0)).map(i => i.getAttribute('src'))"
    )
    assert broken == [], f"images that did not load: {broken}"
    assert p.js("() => document.images.length") >= 20
    assert p.errors == [], p.errors
    assert all(u.startswith("file://") for u in p.requests), [
        u for u in p.requests if not u.startswith("file:")
    ]


@pytest.mark.parametrize("width", [1280, 800])
def test_renders_cleanly_and_fits(browser: Any, report_url: str, width: int) -> None:
    p = Page(browser, report_url, width)
    try:
        _check_loaded(p)
        overflow = p.js("""() => ({doc: document.documentElement.scrollWidth, body: document.body.scrollWidth,
                                   view: document.documentElement.clientWidth})""")
        assert overflow["doc"] <= overflow["view"] and overflow["body"] <= overflow["view"], overflow
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        p.js("() => document.querySelectorAll('details.wipe-box').forEach(d => d.open = true)")
        p.page.screenshot(path=str(ARTIFACTS / f"report-{width}.png"), full_page=True)
        assert p.errors == [], p.errors
    finally:
        p.page.close()


def test_filters(browser: Any, report_url: str) -> None:
    p = Page(browser, report_url, 1280)
    try:
        assert p.visible_rows() == ["hard-shadows", "mirror-spheres", "glass-sphere"]
        p.click_filter("failures")
        # failures = rows with a fail or error cell; hard-shadows (pass / expected-deviation only) is hidden
        assert p.visible_rows() == ["mirror-spheres", "glass-sphere"]
        assert p.js("() => document.getElementById('scene-hard-shadows').offsetParent === null")
        assert "2 of 3" in p.page.inner_text("#rt-filter-count")
        p.click_filter("deviations")
        assert p.visible_rows() == ["hard-shadows", "glass-sphere"]
        p.click_filter("all")
        p.page.fill("#rt-scene-filter", "MIRROR")
        assert p.visible_rows() == ["mirror-spheres"]
        assert p.js("() => document.getElementById('scene-glass-sphere').offsetParent === null")
        p.page.fill("#rt-scene-filter", "")
        assert len(p.visible_rows()) == 3
        assert p.errors == [], p.errors
    finally:
        p.page.close()


def test_swap_and_wipe(browser: Any, report_url: str) -> None:
    p = Page(browser, report_url, 1280)
    try:
        button = p.page.locator("#scene-hard-shadows button.swap").first
        img = button.locator("img")
        own = img.get_attribute("src")
        ref = button.get_attribute("data-ref")
        assert own and ref and own != ref
        button.click()
        assert img.get_attribute("src") == ref and button.get_attribute("aria-pressed") == "true"
        p.page.wait_for_function("(el) => el.complete && el.naturalWidth > 0", arg=img.element_handle())
        button.click()
        assert img.get_attribute("src") == own and button.get_attribute("aria-pressed") == "false"

        wipe = p.page.locator("#scene-hard-shadows details.wipe-box")
        wipe.locator("summary").click()
        wipe.locator("[data-wipe-range]").fill("20")
        clip = wipe.locator("[data-wipe-img-b]").evaluate("el => el.style.clipPath")
        assert "20%" in clip
        wipe.locator("[data-wipe-b]").select_option(label="mitsuba")
        assert wipe.locator("[data-wipe-img-b]").get_attribute("src") == "scenes/s0/mitsuba/render.png"
        assert p.errors == [], p.errors
    finally:
        p.page.close()


def test_hostile_scene_name_stays_text(browser: Any, tmp_path: Path) -> None:
    d = make_results_dir(tmp_path / "evil", scene_names={"glass-sphere": EVIL})
    p = Page(browser, build_report(d, strict=True).resolve().as_uri(), 1280)
    try:
        _check_loaded(p)
        assert p.dialogs == []
        assert EVIL in p.page.inner_text("#rt-matrix")
        assert p.js("() => document.scripts.length") == 1
    finally:
        p.page.close()
        shutil.rmtree(d, ignore_errors=True)


def _srgb8(v: float) -> int:
    if not v > 0:
        return 0
    if v >= 1:
        return 255
    return round(255 * (12.92 * v if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055))


def test_pixel_inspector(browser: Any, report_url: str) -> None:
    """Open a scene's inspector, click a pixel: every engine's linear value (float16) and its Δ to the
    reference; exposure ±stops redraws the canvas; the failed cell's worst pixel shows exact values."""
    import numpy as np

    from harness.images import read_image

    results_dir = Path(report_url.removeprefix("file://")).parent
    imgs = {r: read_image(results_dir / f"scenes/s1/{r}/render.exr") for r in ("reference", "povray", "mitsuba")}
    p = Page(browser, report_url, 1280)
    try:
        box = p.page.locator("#scene-mirror-spheres details.inspect-box")
        box.locator("summary").click()
        p.page.wait_for_function("() => document.querySelector('#scene-mirror-spheres .inspect-box')"
                                 ".dataset.ready === 'true'")
        canvas = box.locator("[data-inspect-canvas]")
        bb = canvas.bounding_box()
        assert bb is not None and bb["width"] > 64  # shown enlarged
        x, y = 20, 10
        canvas.click(position={"x": (x + 0.5) * bb["width"] / 64, "y": (y + 0.5) * bb["height"] / 48})
        assert box.get_attribute("data-pixel") == f"{x},{y}"
        assert "pixel (20, 10) — float16 values" in box.locator("caption").inner_text()
        ref16 = imgs["reference"][y, x].astype(np.float16).astype(np.float64)
        for name, img in imgs.items():
            row = box.locator(f'tr[data-renderer="{name}"] td')
            shown = [float(row.nth(2 + c).get_attribute("data-value")) for c in range(3)]
            if name == "reference":
                np.testing.assert_array_equal(shown, ref16)
                continue
            # an engine's Δ is stored as float16 on its own (exact to 3 digits however small), its value is
            # the reference's float16 value plus that Δ
            d16 = (img[y, x] - imgs["reference"][y, x]).astype(np.float16).astype(np.float64)
            assert [float(row.nth(5 + c).get_attribute("data-value")) for c in range(3)] == list(d16)
            np.testing.assert_array_equal(shown, (ref16 + d16).astype(np.float32))
            np.testing.assert_allclose(shown, img[y, x], rtol=2e-3)

        def canvas_pixel() -> list[int]:
            return p.js(f"""() => Array.from(document.querySelector('#scene-mirror-spheres [data-inspect-canvas]')
                              .getContext('2d').getImageData({x}, {y}, 1, 1).data.slice(0, 3))""")

        v = imgs["reference"][y, x].astype(np.float16).astype(np.float64)
        assert canvas_pixel() == [_srgb8(c) for c in v]
        box.locator("[data-inspect-exposure]").fill("-2")
        assert box.get_attribute("data-drawn-stops") == "-2"
        assert box.locator("[data-inspect-stops]").inner_text() == "-2"
        assert canvas_pixel() == [_srgb8(c / 4) for c in v]
        box.locator("[data-inspect-engine]").select_option("povray")
        assert box.get_attribute("data-drawn-engine") == "povray"
        povray = (ref16 + (imgs["povray"][y, x] - imgs["reference"][y, x]).astype(np.float16)).astype(np.float32)
        assert canvas_pixel() == [_srgb8(float(c) / 4) for c in povray]

        box.locator("button.inspect-worst", has_text="worst pixel of povray (13, 30)").click()
        assert "the worst pixel of povray (fail): exact float32 values" in box.locator("caption").inner_text()
        for name, img in imgs.items():
            row = box.locator(f'tr[data-renderer="{name}"] td')
            assert [float(row.nth(2 + c).get_attribute("data-value")) for c in range(3)] == [
                float(c) for c in img[30, 13]]
        note = box.locator("[data-inspect-trace]")
        assert note.is_visible()
        assert "no trace: the scene file scenes/mirror-spheres.toml is not here" in note.inner_text()
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        box.screenshot(path=str(ARTIFACTS / "pixel-inspector.png"))
        assert p.errors == [], p.errors
        assert all(u.startswith("file://") for u in p.requests)
    finally:
        p.page.close()


def test_pixel_inspector_shows_the_worst_pixels_ray_tree(browser: Any, tmp_path: Path) -> None:
    """With the run's scene file at hand (same content hash), the worst pixel's button shows the reference's
    ray tree there (harness.tracing.format_text, as `rtbench trace`)."""
    import json

    from harness.scene import load_scene

    d = make_results_dir(tmp_path / "traced")
    scene_file = Path(__file__).resolve().parents[3] / "scenes" / "hard-shadows.toml"
    doc = json.loads((d / "results.json").read_text())
    doc["scenes"]["hard-shadows"]["file"] = str(scene_file)
    doc["scenes"]["hard-shadows"]["hash"] = load_scene(scene_file).with_camera(width=64, height=48).content_hash()
    (d / "results.json").write_text(json.dumps(doc))
    p = Page(browser, build_report(d, strict=True).resolve().as_uri(), 1280)
    try:
        box = p.page.locator("#scene-hard-shadows details.inspect-box")
        box.locator("summary").click()
        p.page.wait_for_function("() => document.querySelector('#scene-hard-shadows .inspect-box')"
                                 ".dataset.ready === 'true'")
        pre = box.locator("[data-inspect-trace]")
        assert not pre.is_visible()
        box.locator("button.inspect-worst", has_text="worst pixel of mitsuba-physical (15, 30)").click()
        text = pre.inner_text()
        assert pre.is_visible() and text.startswith("trace hard-shadows pixel (15, 30) of 64×48: float64")
        assert "2×2 samples, max_depth 5" in text  # the run's reference settings (the fixture's)
        for part in ("sample 4/4", "gen 1 primary", "hit object[", "N·L = ", "pixel = mean of the samples = "):
            assert part in text, part
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        box.screenshot(path=str(ARTIFACTS / "pixel-inspector-trace.png"))
        box.locator("canvas").click(position={"x": 5, "y": 5})
        assert not pre.is_visible()
        assert p.errors == [], p.errors
    finally:
        p.page.close()


def test_a_click_on_a_difference_map_opens_the_inspector_there(browser: Any, report_url: str) -> None:
    p = Page(browser, report_url, 1280)
    try:
        _check_loaded(p)
        diff = p.page.locator('#scene-mirror-spheres [data-inspect-from="mitsuba"] img').nth(1)
        bb = diff.bounding_box()
        assert bb is not None
        x, y = 40, 20
        diff.click(position={"x": (x + 0.5) * bb["width"] / 64, "y": (y + 0.5) * bb["height"] / 48})
        box = p.page.locator("#scene-mirror-spheres details.inspect-box")
        p.page.wait_for_function("() => document.querySelector('#scene-mirror-spheres .inspect-box')"
                                 ".dataset.pixel === '40,20'")
        assert box.get_attribute("open") is not None
        assert box.get_attribute("data-drawn-engine") == "mitsuba"
        assert "pixel (40, 20)" in box.locator("caption").inner_text()
        # already open: a second click goes straight there
        diff.click(position={"x": 3.5 * bb["width"] / 64, "y": 2.5 * bb["height"] / 48})
        assert box.get_attribute("data-pixel") == "3,2"
        assert p.errors == [], p.errors
    finally:
        p.page.close()
