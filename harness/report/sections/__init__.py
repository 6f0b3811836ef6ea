"""The report's section registry: the page is these sections, in this order.

Each entry is a module with

* ``name: str`` — identifier; its template is ``harness/report/templates/section_<name>.html.j2``, its
  anchor on the page ``#sec-<name>``;
* ``title: str`` — the heading and the navigation label;
* ``context(results_dir: Path, results: dict) -> dict | None`` — the template's variables, or ``None``
  when the section has nothing to show (it is then left out of the page and of the navigation);
* optionally ``assets: tuple[str, ...]`` — extra files of ``harness/report/static/`` to link (``.css`` in the
  head, ``.js`` deferred at the end).

To add a section (e.g. the sweep's), append its module here — see the :mod:`harness.report` docstring.
"""

from __future__ import annotations

from types import ModuleType

from harness.report.sections import bench, plots, provenance, scenes, selftest, stability, summary, sweep

SECTIONS: list[ModuleType] = [summary, plots, scenes, sweep, stability, bench, selftest, provenance]
