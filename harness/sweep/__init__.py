"""``rtbench sweep``: the speed–accuracy trade of every engine's own quality knobs, on one machine, in one run.

Per scene and engine a grid of settings (one knob at a time around the engine's defaults, plus its main quality
axis) is rendered at reduced resolution, timed, and measured against two ground truths; the budget cuts the grid
to what a calibration says fits, and the analysis draws Pareto fronts, "time to reach FLIP ≤ x" tables and
forward vs backward.

Against what — two ground truths
================================
1. **Lecture truth**: the reference tracer at samples = 16 (16×16 per pixel), float64, the scene's depth.
   Every lecture-model engine's error–time curve is measured against it.
2. **Physical truth**: Mitsuba physical mode at the highest spp of 4096, 2048, … 256 whose estimated cost fits
   :data:`~harness.sweep.cost.TRUTH_SHARE` of the budget, at the sweep resolution. Every cell of every engine is
   measured against it, so the lecture model (any engine, any setting) is a point on the physical plane next to
   path tracing at rising spp. Its own noise (``sigma``, two-seed estimate) is the floor of that plane.

Modules (one concept each, in the order a sweep uses them; each opens with its part of the design):

* :mod:`~harness.sweep.specs` — what the engines declare for the sweep (their ``SweepSpec``, through the
  registry): the two truths and their planes, main axes, the sweep's own knobs, depth knobs, calibration probes,
  the forward/backward pair;
* :mod:`~harness.sweep.options` — :class:`SweepOptions` and the defaults; :func:`load_scenes`;
* :mod:`~harness.sweep.grid` — the settings grid ("What is swept": one knob at a time around the defaults plus
  the main axis, series knobs), :class:`Cell`, and a setting as compare's RenderSettings fields;
* :mod:`~harness.sweep.cost` — the work of a cell, the cost model fitted on the calibration probes and the
  budget's planner ("Cost model and budget": drop order, cuts);
* :mod:`~harness.sweep.measure` — the errors of a cell against a truth (the metrics, their warm per-pair cost,
  the upscale of a ``resolution_scale`` cell);
* :mod:`~harness.sweep.run` — :class:`Sweep`: calibration, the physical truth's spp, the truths then the grid
  through the scheduler under the run-time guard, each cell measured as it finishes ("Timing", the cache);
* :mod:`~harness.sweep.analysis` — pure, on a sweep document: Pareto fronts, time-to-reach tables, the lecture
  model against path tracing, forward vs backward;
* :mod:`~harness.sweep.output` — ``sweep.json`` (the document), ``sweep.csv``, the truths' PNGs and the
  results.json section.

Everything below is re-exported here, so ``from harness.sweep import Sweep, SweepOptions, load_scenes`` (the
command, the tests) keeps working; a test that replaces a function for the run patches the module that calls it
(e.g. :mod:`harness.sweep.measure` for the calibration's metrics timing).
"""

from __future__ import annotations

from harness.sweep.analysis import (
    ERROR_METRICS,
    FLIP_TARGETS,
    FVB_METRIC,
    PLATEAU_FALL_SHARE,
    analyse,
    forward_vs_backward,
    lecture_vs_path,
    plateau_reached,
    time_at_error,
)
from harness.sweep.cost import (
    METRICS_COST_S,
    TRUTH_SHARE,
    CostModel,
    drop_order,
    fit_cost,
    plan_cuts,
    rays_per_pixel,
    work_units,
)
from harness.sweep.grid import (
    MAX_KNOB_VALUES,
    SETTINGS_FIELDS,
    Cell,
    cell_label,
    engine_knobs,
    fmt_value,
    grid_for,
    settings_for,
)
from harness.sweep.measure import SWEEP_METRICS_VERSION, sweep_metrics, time_metrics, upscale
from harness.sweep.options import (
    DEFAULT_BUDGET_S,
    DEFAULT_REPEAT,
    DEFAULT_SIZE_SCALE,
    TIME_METRICS,
    SweepOptions,
    load_scenes,
)
from harness.sweep.output import (
    CSV_COLUMNS,
    SCHEMA,
    SCHEMA_VERSION,
    cell_dict,
    register_section,
    sweep_document,
    to_csv,
    write_sweep,
)
from harness.sweep.run import Sweep
from harness.sweep.specs import (
    PLANES,
    depth_knobs,
    engine_axes,
    engine_axis,
    forward_backward,
    harness_knobs,
    lecture_truth,
    physical_truth_renderer,
    physical_truth_spp,
    probe_settings,
)

__all__ = [
    "CSV_COLUMNS", "DEFAULT_BUDGET_S", "DEFAULT_REPEAT", "DEFAULT_SIZE_SCALE", "ERROR_METRICS", "FLIP_TARGETS",
    "FVB_METRIC", "MAX_KNOB_VALUES", "METRICS_COST_S", "PLANES", "PLATEAU_FALL_SHARE", "SCHEMA", "SCHEMA_VERSION",
    "SETTINGS_FIELDS", "SWEEP_METRICS_VERSION", "TIME_METRICS", "TRUTH_SHARE",
    "Cell", "CostModel", "Sweep", "SweepOptions",
    "analyse", "cell_dict", "cell_label", "depth_knobs", "drop_order", "engine_axes", "engine_axis",
    "engine_knobs", "fit_cost", "fmt_value", "forward_backward", "forward_vs_backward", "grid_for", "harness_knobs",
    "lecture_truth", "lecture_vs_path", "load_scenes", "physical_truth_renderer", "physical_truth_spp",
    "plan_cuts", "plateau_reached", "probe_settings", "rays_per_pixel", "register_section", "settings_for",
    "sweep_document", "sweep_metrics", "time_at_error", "time_metrics", "to_csv", "upscale", "work_units",
    "write_sweep",
]
