"""``rtbench stability``: where each engine breaks numerically.

Modules (one concept each):

* :mod:`~harness.stability.generators` — the scene families, as ordinary :class:`~harness.scene.Scene` objects
  (and TOML files, so any engine can run them);
* :mod:`~harness.stability.analytic` — per-pixel expectations computed in float64 (eye-relative, robust forms)
  and certified in mpmath where a decision is close;
* :mod:`~harness.stability.cases` — the case list, each with its tolerance and its measurement;
* :mod:`~harness.stability.envelope` — per engine and variant, the range of scales/distances within tolerance;
* :mod:`~harness.stability.mechanisms` — which mechanism explains a failure, with the figure measured;
* :mod:`~harness.stability.runner` — runs the cases over engines and variants and writes ``stability.json``.
"""

from __future__ import annotations

SCHEMA = "rtbench.stability"
SCHEMA_VERSION = 1
