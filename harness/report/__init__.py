"""The HTML accuracy report: ``index.html`` + static CSS/JS + SVG plots, written into the results directory.

``build_report(results_dir)`` reads ``results_dir/results.json`` (schema ``rtbench.results`` v2 or v1, see
docs/TEAM.md) and nothing else from the suite: ``rtbench compare`` calls it at the end of a run and
``rtbench report RESULTS_DIR`` calls it to rebuild. The output is self-contained and works offline from
``file://``: no CDN, no network, images are the PNG files already in the results directory (referenced by
relative paths, never base64), plots are SVG files beside ``index.html``, ``static/`` is copied in; the pixel
inspector's linear values are ``pixels/<scene id>.js`` scripts (float16, :mod:`harness.report.pixels`), loaded
only when a scene's inspector is opened, so ``index.html`` stays small. Templates
are Jinja2 with autoescaping on: every string from results.json is text, never markup.

Sections (the plug-in interface)
--------------------------------
The page is the list :data:`harness.report.sections.SECTIONS`, rendered in order. To add a section — say the
speed–accuracy sweep — do three things:

1. Write ``harness/report/sections/sweep.py``::

       name = "sweep"                      # template name and page anchor (#sec-sweep)
       title = "Speed–accuracy fronts"     # heading and navigation label
       assets = ("sweep.js",)              # optional: files of harness/report/static/ to link (.css / .js)

       def context(results_dir: Path, results: dict) -> dict | None:
           data = load_section_json(results_dir, results, "sweep")   # results["sections"]["sweep"] → dict
           if data is None:
               return None                 # None = the section is absent (no heading, no nav entry)
           # plots go beside index.html: harness.report.plots.save_svg(fig, results_dir / "plot-sweep.svg")
           return {"fronts": ...}          # the template's variables

   ``results`` is the *normalised* results dict (:func:`harness.report.model.normalize`: every field exists,
   missing ones are None / {} / []); the raw parsed JSON is ``results["raw"]``.
2. Write ``harness/report/templates/section_sweep.html.j2``: the section's body only — the page wraps it in
   ``<section id="sec-sweep"><h2>{{ title }}</h2>…</section>``. It sees the context's keys plus the globals
   ``fmt_num``, ``fmt_psnr``, ``fmt_seconds``, ``fmt_count``, ``fmt_date``, ``status_label`` and the macros
   of ``templates/macros.html.j2`` (``{% import "macros.html.j2" as m %}``: ``m.badge(status)``,
   ``m.kv(items)``, ``m.value(v)``, ``m.image(img, alt, w, h)``).
   Reuse the CSS classes of ``static/report.css`` (``.table``, ``.badge``, ``.s-<status>``, ``.figure``,
   ``.plots``, ``.muted``, ``.scroll``) so the section looks like the rest.
3. Import it in ``harness/report/sections/__init__.py`` and insert it in ``SECTIONS`` where it should appear.

A section kept outside this package may put its template directory in :data:`EXTRA_TEMPLATE_DIRS` and its
module in ``SECTIONS`` at run time; its assets must still be in ``static/``.

A section whose ``context`` raises is shown as an error box (the rest of the report is still written) unless
``build_report(..., strict=True)`` — tests use strict. Timings from different hosts (record ``host``) must
never be drawn in one comparison: group with :func:`harness.report.model.records_by_host`.
"""

from __future__ import annotations

import json
import os
import tempfile
import traceback
from pathlib import Path
from types import ModuleType
from typing import Any

import jinja2
from markupsafe import Markup

from harness.report.model import (
    COUNTED_STATUSES,
    STATUSES,
    ReportError,
    fmt_count,
    fmt_date,
    fmt_num,
    fmt_psnr,
    fmt_seconds,
    headline_counts,
    load_results,
    normalize,
)

__all__ = ["build_report", "load_section_json", "ReportError", "render_html"]

PACKAGE_DIR = Path(__file__).parent
TEMPLATES_DIR = PACKAGE_DIR / "templates"
STATIC_DIR = PACKAGE_DIR / "static"
#: the directory ``static/`` is copied to, inside the results directory
STATIC_OUT = "static"
#: more template directories searched after ``templates/`` (for sections living outside this package)
EXTRA_TEMPLATE_DIRS: list[Path] = []
#: base assets linked by every page
BASE_ASSETS = ("report.css", "report.js")

STATUS_LABELS = {"pass": "pass", "warn": "warn", "fail": "fail", "expected-deviation": "expected deviation",
                 "measured": "measured", "error": "error", "skipped": "skipped", "reference": "reference",
                 None: "not run"}


def status_label(status: str | None) -> str:
    """Human text of a status."""
    return STATUS_LABELS.get(status, str(status))


def environment() -> jinja2.Environment:
    """The Jinja2 environment: autoescaping always on, strict undefined (a typo is an error, not a blank)."""
    loader = jinja2.FileSystemLoader([str(TEMPLATES_DIR), *map(str, EXTRA_TEMPLATE_DIRS)])
    env = jinja2.Environment(loader=loader, autoescape=True,
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                             keep_trailing_newline=True)
    env.globals.update(fmt_date=fmt_date, fmt_num=fmt_num, fmt_psnr=fmt_psnr, fmt_seconds=fmt_seconds,
                       fmt_count=fmt_count, status_label=status_label, STATUSES=STATUSES,
                       COUNTED_STATUSES=COUNTED_STATUSES)
    return env


def load_section_json(results_dir: Path, results: dict[str, Any], key: str) -> dict[str, Any] | None:
    """The parsed JSON file holding a section's data (``results["sections"][key]``, relative to
    ``results_dir``), or None when it is not declared, missing, or not a JSON object."""
    rel = results.get("sections", {}).get(key)
    if not rel:
        return None
    from harness.report.model import safe_relpath

    safe = safe_relpath(results_dir, rel)
    if safe is None:
        return None
    try:
        data = json.loads((Path(results_dir) / safe).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _sections() -> list[ModuleType]:
    from harness.report.sections import SECTIONS

    return SECTIONS


def render_html(results_dir: Path, raw: dict[str, Any], *, strict: bool = False) -> str:
    """The page's HTML for already-parsed results (writes the sections' plot files as a side effect)."""
    results_dir = Path(results_dir)
    results = normalize(raw)
    results["raw"] = raw
    env = environment()
    rendered = []
    assets: list[str] = list(BASE_ASSETS)
    for module in _sections():
        try:
            ctx = module.context(results_dir, results)
            if ctx is None:
                continue
            html = env.get_template(f"section_{module.name}.html.j2").render(
                **ctx, section_name=module.name, title=module.title)
        except Exception as exc:
            if strict:
                raise
            html = env.get_template("section_error.html.j2").render(
                error=f"{exc.__class__.__name__}: {exc}", trace=traceback.format_exc())
        for a in getattr(module, "assets", ()):
            if a not in assets:
                assets.append(a)
        rendered.append({"name": module.name, "title": module.title, "html": Markup(html)})
    counts = headline_counts(results["records"])
    return env.get_template("index.html.j2").render(
        sections=rendered, provenance=results["provenance"], counts=counts,
        n_scenes=len(results["scenes"]), n_renderers=len(results["renderers"]),
        css=[f"{STATIC_OUT}/{a}" for a in assets if a.endswith(".css")],
        js=[f"{STATIC_OUT}/{a}" for a in assets if a.endswith(".js")])


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _copy_static(results_dir: Path) -> None:
    out = results_dir / STATIC_OUT
    out.mkdir(exist_ok=True)
    for src in sorted(STATIC_DIR.iterdir()):
        if src.is_file() and not src.name.startswith("."):
            dst = out / src.name
            if dst.is_file() and dst.read_bytes() == src.read_bytes():
                continue
            _atomic_write(dst, src.read_bytes())


def build_report(results_dir: Path, *, strict: bool = False) -> Path:
    """(Re)build ``results_dir/index.html`` from ``results_dir/results.json``; returns the index path.

    Raises :class:`ReportError` (a ValueError, message ``file: field: problem``) when results.json is missing
    or not schema ``rtbench.results`` v1 or v2. Missing optional fields and image files are shown, not fatal.
    ``strict`` re-raises a section's exception instead of showing it in the page.
    """
    results_dir = Path(results_dir)
    raw = load_results(results_dir)
    html = render_html(results_dir, raw, strict=strict)
    _copy_static(results_dir)
    index = results_dir / "index.html"
    _atomic_write(index, html.encode("utf-8"))
    return index
