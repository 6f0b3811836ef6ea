"""``rtbench sweep``: the speed–accuracy trade of every engine's own quality knobs, on one machine, in one run.

What is swept
=============
Each engine's knobs come from its adapter (``quality_knobs()``: name, values, what it trades); the sweep adds
one harness-level knob for the reference tracer, ``resolution_scale`` (render at s·W × s·H, upscale by pixel
replication to W × H). A full cartesian product is too big, so the grid is **one knob at a time around the
defaults plus the main quality axis** (each engine's ``SweepSpec.axis``):

==================  ==============  =============================================================================
engine              main axis       one at a time, around
==================  ==============  =============================================================================
reference           samples n (n×n) precision, max_depth, resolution_scale — at samples = the scene's
povray              antialias (+A)  antialias_method, antialias_depth at +A0.1; max_trace_level at -A
mitsuba             samples n (n×n) max_depth at the scene's samples
mitsuba-physical    spp             max_depth at the default spp (64); the whole spp axis again per
                                    non-default ``integrator`` (``ptracer``: forward particle tracing)
==================  ==============  =============================================================================

A *series* knob (:attr:`AxisSpec.series`) is not varied one at a time: every one of its values gets the whole
main axis (its own error–time curve, ``axis = "main"``, ``Cell.series`` = the value), so that two methods can be
compared at equal error (:func:`forward_vs_backward`). The budget treats each series as its own group.

Depth knobs take only values *below* the scene's ``max_depth`` (the truths are at the scene's depth; deeper
values only cost time), thinned to at most :data:`MAX_KNOB_VALUES`. Main-axis values are capped below the
truth (reference samples < 16, physical spp ≤ truth spp / 4). Scenes are swept at reduced resolution
(``size_scale``, default 0.25: 80×60 for the 320×240 canonical scenes).

Against what — two ground truths
================================
1. **Lecture truth**: the reference tracer at samples = 16 (16×16 per pixel), float64, the scene's depth.
   Every lecture-model engine's error–time curve is measured against it.
2. **Physical truth**: Mitsuba physical mode at the highest spp of 4096, 2048, … 256 whose estimated cost fits
   :data:`TRUTH_SHARE` of the budget, at the sweep resolution. Every cell of every engine is measured against it,
   so the lecture model (any engine, any setting) is a point on the physical plane next to path tracing at rising
   spp. Its own noise (``sigma``, two-seed estimate) is the floor of that plane.

Forward vs backward (the lecture's "forward ray tracing … Expensive!")
=====================================================================
On the physical plane, per scene, :func:`forward_vs_backward` compares Mitsuba's particle tracer (``ptracer``,
forward from the lights) with its path tracer (``path``, backward from the camera), both on their spp axis at
the scene's depth: the error target is the smallest RMSE both curves reach (RMSE, not FLIP: Monte Carlo error
falls as 1/√spp in RMSE until bias stops it, FLIP saturates), the time each needs to reach it is interpolated
log–log between the two cells that bracket it, and the ratio is t_forward / t_backward, with its spread from
the cells' min–max render times over their runs. When a curve's cheapest cell is already at or below the target
(the curves do not overlap within the swept spp, e.g. path tracing at 1 spp beats particle tracing at its best),
that curve's time is only an upper bound and the ratio is reported as one (``bound``: at least / at most).
A scene with a delta BSDF in physical mode (mirror, smooth
glass, smooth coating: :func:`harness.engines.mitsuba.converter.delta_materials`) has no ratio: a particle
cannot be connected from a delta BSDF to a pinhole camera, so the forward image converges to a different
(biased) image; its plateau (the forward error by spp, beside the backward one) is shown instead.

Cost model and budget
=====================
A calibration renders two probes per engine on the first scene (one run each, cached like any cell):
``render_s = a + b·work`` with ``work = pixels × rays-per-pixel × depth factor`` (:func:`work_units`) and a
fixed per-run ``overhead`` = the smallest ``wall_s − render_s − compile_s`` of the probes (process start,
parsing; what only a worker's first call pays — JIT compile, imports — is not per-run), plus the smallest
``compile_s`` (paid by every run where the engine starts a process per render). A cell costs
``runs × (overhead + a + b·work)`` plus the client's metrics time per truth pair (timed after one untimed
warm-up call: :func:`time_metrics`); cached cells cost only their metrics. The budget drops cells in
:func:`drop_order`: repeatedly the most expensive cell of the (scene, engine) group with the largest estimated
total (one-knob cells before main-axis cells; each group keeps its cheapest main-axis cell as long as anything
else can go). The grid is rendered in the reverse order (most important first) and a cell is rendered only while
its estimate × this run's measured/estimated ratio (:meth:`Sweep.correction`) fits the time left, so a
pessimistic calibration on a loaded machine does not cut cells that would fit. Every cut cell is listed (output
and page) with its estimate. The truths are rendered first and never cut.

Timing: every cell is rendered ``repeat`` times (default 3) by :func:`harness.run.cell.render_cell` in one worker
(sent by :class:`harness.run.scheduler.Scheduler`, which handles dead workers, hung cells and notices);
the time is the median (min–max) of the engine's own ``render_s`` over all runs (JIT/kernel compilation is
``compile_s``, never inside ``render_s``). Times are comparable only inside one run on one host.

Renders and metrics go through the compare suite's cache (``OUT/.cache``), so an unchanged cell is reused.
Output: ``sweep.json`` (schema ``rtbench.sweep`` v1) and ``sweep.csv`` (one row per cell × truth), both
written atomically, and ``sweep/<scene>/truth-*.png``.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from harness import engines
from harness import results as res
from harness.cache import Cache, copy_atomic, pair_key, render_key
from harness.engines.spec import AxisSpec, QualityKnob
from harness.pareto import pareto_front, time_to_reach
from harness.run.cell import CellJob, CellResult, cell_meshes, load_adapter
from harness.run.scheduler import Scheduler
from harness.scene import Scene
from harness.suite import scale_scene

SCHEMA = "rtbench.sweep"
SCHEMA_VERSION = 1

DEFAULT_SIZE_SCALE = 0.25
#: Default wall-time budget (s) of the whole sweep: ≤ 10 minutes with margin for start-up and the report.
DEFAULT_BUDGET_S = 480.0
DEFAULT_REPEAT = 3
FLIP_TARGETS = (0.1, 0.05, 0.01)
ERROR_METRICS = ("flip_mean", "rmse", "delta_e2000_mean")
TIME_METRICS = ("render_s", "wall_s")

#: Share of the budget the physical truths may take together.
TRUTH_SHARE = 0.25
MAX_KNOB_VALUES = 3
#: Client time per metrics pair (s) charged by the planner until the calibration has timed one.
METRICS_COST_S = 0.5
SETTINGS_FIELDS = ("precision", "samples", "max_depth", "spp")


def depth_knobs(renderer: str) -> tuple[str, ...]:
    """The knobs of ``renderer`` that set the ray generations: ``max_depth`` and the engine's own name for it
    (``SweepSpec.depth_knob``, e.g. POV-Ray's ``max_trace_level``)."""
    s = engines.find(renderer)
    return tuple(dict.fromkeys(("max_depth", s.sweep.depth_knob if s else "max_depth")))

PLANES = ("lecture", "physical")


def lecture_truth() -> dict[str, Any]:
    """The lecture truth's renderer (role lecture-truth: the reference tracer) and its settings
    (``SweepSpec.truth_settings``: samples = 16, float64)."""
    name = engines.lecture_truth()
    return {"renderer": name, **engines.spec(name).sweep.truth_settings}


def physical_truth_renderer() -> str | None:
    """The physical truth's renderer (role physical-truth: Mitsuba's path tracer), None without one."""
    return engines.physical_truth()


def physical_truth_spp() -> tuple[int, ...]:
    """The spp the physical truth may render at, highest first (``SweepSpec.truth_spp``)."""
    name = engines.physical_truth()
    return tuple(engines.spec(name).sweep.truth_spp) if name else (1,)


def engine_axes() -> dict[str, AxisSpec]:
    """Each engine's main quality axis (``SweepSpec.axis``), registry order."""
    return {n: sp.sweep.axis for n, sp in engines.specs().items() if sp.sweep.axis is not None}


def engine_axis(renderer: str) -> AxisSpec | None:
    s = engines.find(renderer)
    return s.sweep.axis if s else None


def harness_knobs(renderer: str) -> list[QualityKnob]:
    """Knobs the sweep itself adds to ``renderer`` (when the adapter does not declare them)."""
    s = engines.find(renderer)
    return list(s.sweep.harness_knobs) if s else []


def probe_settings(renderer: str) -> tuple[dict[str, Any], ...]:
    """The calibration probes of ``renderer``: a cheap and a heavier setting (rendered once each on the first
    scene); one at the defaults for an engine that declares none."""
    s = engines.find(renderer)
    return tuple(s.sweep.probes) if s and s.sweep.probes else ({},)


# ---------------------------------------------------------------------------------------------------------
# Grid


@dataclass
class Cell:
    """One (scene, engine, setting) of the sweep; ``role`` is ``cell``, ``truth-lecture``, ``truth-physical``
    or ``probe``."""

    scene: str
    renderer: str
    knobs: dict[str, Any]
    axis: str
    role: str = "cell"
    label: str = ""
    #: the value of the engine's series knob (:attr:`AxisSpec.series`) when not its default, else ""
    series: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
    resolution_scale: float = 1.0
    work: float = 0.0
    runs: int = DEFAULT_REPEAT
    key: str = ""
    est_s: float = 0.0
    cached: bool = False
    status: str = "planned"  # planned | ok | error | skipped | cut
    reason: str = ""
    timing: dict[str, Any] | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    errors: dict[str, dict[str, Any] | None] = field(default_factory=dict)
    on_front: dict[str, bool] = field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.scene}|{self.renderer}|{self.label}|{self.role}"


def fmt_value(v: Any) -> str:
    """A knob value as label text (``None`` antialias → ``off``)."""
    if v is None:
        return "off"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def cell_label(knobs: dict[str, Any]) -> str:
    """``samples=4 precision=float32``: the knobs of a cell in order (the main axis first)."""
    return " ".join(f"{k}={fmt_value(v)}" for k, v in knobs.items())


def engine_knobs(renderer: str, adapter: Any) -> list[QualityKnob]:
    """The knobs of ``renderer``: those its adapter declares, plus the sweep's own (:func:`harness_knobs`) that
    it does not declare."""
    declared = list(adapter.quality_knobs()) if adapter is not None else []
    names = {k.name for k in declared}
    return declared + [k for k in harness_knobs(renderer) if k.name not in names]


def _thin(values: list[Any], n: int) -> list[Any]:
    if len(values) <= n:
        return values
    picks = sorted({round(i * (len(values) - 1) / (n - 1)) for i in range(n)})
    return [values[i] for i in picks]


def _default_of(knob: QualityKnob, scene: Scene, renderer: str) -> Any:
    """The value a knob has when the engine is left at its defaults (None resolved against the scene)."""
    if knob.name == "samples" and knob.default is None:
        return scene.camera.samples
    if knob.name in depth_knobs(renderer) and knob.default is None:
        return scene.max_depth
    return knob.default


def settings_for(renderer: str, knobs: dict[str, Any], scene: Scene, base: dict[str, Any],
                 knob_defs: dict[str, QualityKnob], harness_owned: Iterable[str] = ()
                 ) -> tuple[dict[str, Any], float]:
    """RenderSettings fields (as a dict, the compare suite's layout) and the resolution scale the *sweep*
    applies (``resolution_scale`` when it is in ``harness_owned``; an adapter that declares the knob gets it in
    ``options`` and returns the full-size image itself).

    A knob at its default is left at ``None``/absent, so a cell at the defaults has the compare suite's cache
    key."""
    owned = set(harness_owned)
    s = dict(base)
    s["options"] = dict(base.get("options") or {})
    scale = 1.0
    for name, value in knobs.items():
        knob = knob_defs.get(name)
        if name == "resolution_scale" and name in owned:
            scale = float(value)
        elif name == "precision":
            s[name] = value
        elif name in SETTINGS_FIELDS:
            default = _default_of(knob, scene, renderer) if knob is not None else None
            s[name] = None if value == default else value
        elif name in depth_knobs(renderer):
            if value is not None and value != scene.max_depth:
                s["options"][name] = value
        elif value != (knob.default if knob is not None else None):
            s["options"][name] = value
    return s, scale


def rays_per_pixel(renderer: str, knobs: dict[str, Any], scene: Scene) -> float:
    """Estimated primary rays (or paths) per pixel of a cell, for the cost model: the engine's
    ``rays_per_pixel`` hook, else n² for the samples knob (the scene's n by default)."""
    fn = engines.hook(renderer, "rays_per_pixel")
    if fn is not None:
        return float(fn(knobs, scene.camera.samples))
    n = knobs.get("samples")
    n = scene.camera.samples if n is None else int(n)
    return float(n * n)


def work_units(renderer: str, knobs: dict[str, Any], scene: Scene) -> float:
    """``pixels × rays per pixel × depth factor`` where the depth factor is ``1 + (d − 1)/2`` for scenes with
    reflection or refraction (``d`` the cell's ray generations), else 1."""
    scale = float(knobs.get("resolution_scale", 1.0))
    pixels = max(1, round(scene.camera.width * scale)) * max(1, round(scene.camera.height * scale))
    d = 1
    if scene.uses_reflection or scene.uses_refraction:
        dk = next((knobs[k] for k in depth_knobs(renderer) if k in knobs), None)
        d = min(scene.max_depth, int(dk)) if dk is not None else scene.max_depth
        s = engines.find(renderer)
        d += s.sweep.extra_depth if s else 0
    return pixels * rays_per_pixel(renderer, knobs, scene) * (1.0 + 0.5 * (d - 1))


def grid_for(scene: Scene, renderer: str, knobs: list[QualityKnob], *, physical_truth_spp: int,
             axes: dict[str, tuple[Any, ...]] | None = None, one_at_a_time: bool = True
             ) -> tuple[list[dict[str, Any]], list[str], list[str]]:
    """The knob assignments of one engine on one scene: ``(cells, axes, notes)`` where ``cells[i]`` is a
    knob dict (main axis first) and ``axes[i]`` is ``"main"`` or the knob varied. ``axes`` (knob → values)
    overrides the declared values (tests, ``--values``)."""
    spec = engine_axis(renderer)
    defs = {k.name: k for k in knobs}
    notes: list[str] = []
    if spec is None or spec.main not in defs:
        return [{}], ["main"], [f"{renderer}: no main quality knob declared; one cell at the defaults"]
    overrides = axes or {}

    def values_of(name: str) -> list[Any]:
        vals = list(overrides.get(name, defs[name].values))
        if name in depth_knobs(renderer):
            above = [v for v in vals if v is not None and v > scene.max_depth]
            vals = [v for v in vals if v is None or v < scene.max_depth]
            if above:
                notes.append(f"{renderer} {name}: values above the scene's max_depth {scene.max_depth} "
                             f"({', '.join(map(str, above))}) not swept (the truths use the scene's depth)")
            if name not in overrides:
                vals = _thin(vals, MAX_KNOB_VALUES)
        truth = lecture_truth()
        if name == "samples" and renderer == truth["renderer"]:
            vals = [v for v in vals if v is None or v < truth["samples"]]
        if name == "spp":
            cap = physical_truth_spp // 4
            dropped = [v for v in vals if v is not None and v > cap]
            vals = [v for v in vals if v is None or v <= cap]
            if dropped:
                notes.append(f"{renderer} spp {', '.join(map(str, dropped))}: above truth spp/4 = {cap}, "
                             "not swept (the truth must be ≥ 4× less noisy)")
        return vals

    main = spec.main
    main_default = _default_of(defs[main], scene, renderer)
    out: list[dict[str, Any]] = []
    out_axes: list[str] = []
    seen: list[dict[str, Any]] = []

    def add(k: dict[str, Any], axis: str) -> None:
        norm = {n: v for n, v in k.items()}
        if norm in seen:
            return
        seen.append(norm)
        out.append(k)
        out_axes.append(axis)

    for v in values_of(main):
        add({main: v}, "main")
    series = spec.series if spec.series in defs else None
    if series is not None:
        for sv in overrides.get(series, defs[series].values):
            if sv == _default_of(defs[series], scene, renderer):
                continue
            for v in values_of(main):
                add({main: v, series: sv}, "main")
    if not one_at_a_time:
        return out, out_axes, notes
    for knob in knobs:
        if knob.name in (main, series):
            continue
        pivot = dict(spec.pivot_for.get(knob.name, spec.pivot) or {main: main_default})
        pivot.setdefault(main, main_default)
        default = _default_of(knob, scene, renderer)
        for v in values_of(knob.name):
            if v == default:
                continue
            add({**pivot, knob.name: v}, knob.name)
    return out, out_axes, notes


# ---------------------------------------------------------------------------------------------------------
# Cost model


@dataclass
class CostModel:
    """``run_s = overhead + a + b·work`` for one engine (see the module doc), from the calibration probes."""

    overhead_s: float
    a: float
    b: float
    compile_s: float = 0.0
    probes: list[dict[str, Any]] = field(default_factory=list)

    def run_s(self, work: float) -> float:
        return self.overhead_s + self.a + self.b * work

    def to_dict(self) -> dict[str, Any]:
        return {"overhead_s": self.overhead_s, "a_s": self.a, "s_per_unit": self.b, "compile_s": self.compile_s,
                "probes": self.probes}


def fit_cost(points: list[tuple[float, float, float, float]]) -> CostModel:
    """A :class:`CostModel` from probes ``(work, render_s, wall_s, compile_s)`` (one or two points)."""
    pts = sorted(points)
    # What the first call in a worker pays once (JIT compile, imports: the reference's later probe has neither)
    # is not per-run overhead; what every run pays (Mitsuba starts a process per render) is: min over probes.
    overhead = (min(max(0.0, w - r - c) for _, r, w, c in pts)
                + (min(c for *_, c in pts) if len(pts) >= 2 else 0.0))
    compile_s = max((c for *_, c in pts), default=0.0)
    (w0, t0, *_), (w1, t1, *_) = pts[0], pts[-1]
    if len(pts) >= 2 and w1 > w0 and t1 > t0:
        b = (t1 - t0) / (w1 - w0)
        a = max(0.0, t0 - b * w0)
    else:
        b = max(t1, 1e-9) / max(w1, 1.0)
        a = 0.0
    return CostModel(overhead_s=overhead, a=a, b=b, compile_s=compile_s)


def drop_order(cells: list[Cell]) -> list[Cell]:
    """The planned grid cells in the order the budget drops them (first = dropped first): repeatedly the most
    expensive cell of the (scene, engine, series) group with the largest estimated total, one-knob cells before
    main-axis cells, each group's cheapest main-axis cell only when nothing else is left; cells that cost
    nothing (cached) last. The sweep renders in the reverse order."""
    live = [c for c in cells if c.status == "planned" and c.role == "cell"]
    order: list[Cell] = []
    while live:
        groups: dict[tuple[str, str, str], list[Cell]] = {}
        for c in live:
            groups.setdefault((c.scene, c.renderer, c.series), []).append(c)
        protected = set()
        for g in groups.values():
            mains = [x for x in g if x.axis == "main"]
            if mains:
                protected.add(id(min(mains, key=lambda x: (x.est_s, x.label))))
        totals = {k: sum(x.est_s for x in g) for k, g in groups.items()}
        candidates = [c for c in live if id(c) not in protected and c.est_s > 0]
        if not candidates:
            candidates = [c for c in live if c.est_s > 0]
            if not candidates:
                order.extend(sorted(live, key=lambda c: (c.scene, c.renderer, c.label)))
                break
            victim = max(candidates, key=lambda c: (c.est_s, c.label))
        else:
            victim = max(candidates, key=lambda c: (totals[(c.scene, c.renderer, c.series)], c.axis != "main",
                                                    c.est_s, c.label))
        live.remove(victim)
        order.append(victim)
    return order


def plan_cuts(cells: list[Cell], budget_s: float) -> list[Cell]:
    """Cut planned cells in :func:`drop_order` until the estimated total of the rest fits ``budget_s``; returns
    the cells cut (each with ``status = "cut"`` and a reason)."""
    order = drop_order(cells)
    total = sum(c.est_s for c in order)
    cut: list[Cell] = []
    for victim in order:
        if total <= budget_s or victim.est_s <= 0:
            break
        total -= victim.est_s
        victim.status = "cut"
        victim.reason = f"cut by the budget (estimated {victim.est_s:.1f} s)"
        cut.append(victim)
    return cut


# ---------------------------------------------------------------------------------------------------------
# The run


@dataclass
class SweepOptions:
    """One sweep. ``axes`` (renderer → knob → values) overrides the declared knob values; ``one_at_a_time``
    False sweeps only the main axes (tests)."""

    outdir: Path
    renderers: list[str] = field(default_factory=lambda: list(engines.names()))
    budget_s: float | None = DEFAULT_BUDGET_S
    repeat: int = DEFAULT_REPEAT
    jobs: int = 1
    executor: str = "local"
    size_scale: float = DEFAULT_SIZE_SCALE
    timeout_s: float = 600.0
    force: bool = False
    time_metric: str = "render_s"
    axes: dict[str, dict[str, tuple[Any, ...]]] = field(default_factory=dict)
    one_at_a_time: bool = True
    physical_truth_spp: int | None = None  # fixed instead of chosen by the budget
    lecture_truth_samples: int = field(default_factory=lambda: int(lecture_truth()["samples"]))
    command: list[str] = field(default_factory=list)
    adapters: dict[str, str] = field(default_factory=dict)
    executor_factory: Callable[[str, int], Executor] | None = None


def _runs_values(timing: dict[str, Any] | None, name: str) -> list[float]:
    """Every run's value of ``name`` (the cold run included) from a suite timing block."""
    if not timing:
        return []
    vals: list[float] = []
    cold = timing.get("cold") or {}
    if timing.get("warm_runs", 0) and name in cold:
        vals.append(float(cold[name]))
    st = timing.get(name) or {}
    vals.extend(float(v) for v in st.get("values", []))
    return vals


def _stat(vals: list[float]) -> dict[str, Any] | None:
    if not vals:
        return None
    return {"median": statistics.median(vals), "min": min(vals), "max": max(vals), "values": vals}


def upscale(image: np.ndarray, factor: int) -> np.ndarray:
    """Pixel replication by an integer factor (the reconstruction of a ``resolution_scale`` cell)."""
    if factor == 1:
        return image
    return np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)


class Sweep:
    """One ``rtbench sweep`` run; ``progress(event, **info)`` hears about calibration, cells and cuts."""

    def __init__(self, options: SweepOptions, progress: Callable[..., None] | None = None):
        self.o = options
        self.outdir = Path(options.outdir)
        self.cache = Cache(self.outdir / ".cache")
        self.progress = progress or (lambda *a, **k: None)
        cpus = os.cpu_count() or 1
        self.render_threads = max(1, cpus // max(1, options.jobs))
        self.base_settings = {"precision": "float64", "samples": None, "max_depth": None, "spp": None,
                              "seed": 0, "threads": self.render_threads, "timeout_s": float(options.timeout_s),
                              "options": {}}
        self.t0 = time.perf_counter()
        self.scenes: list[Scene] = []
        self.adapters: dict[str, Any] = {}
        self.engine_info: dict[str, dict[str, Any]] = {}
        self.knobs: dict[str, list[QualityKnob]] = {}
        self.costs: dict[str, CostModel] = {}
        self.cells: list[Cell] = []
        self.truths: dict[str, dict[str, Cell]] = {}
        self.notes: list[str] = []
        self.stats = {"rendered": 0, "reused": 0, "metrics_computed": 0, "metrics_reused": 0}
        self.scheduler: Scheduler | None = None
        self.physical_truth_spp = options.physical_truth_spp or physical_truth_spp()[0]
        self.truth_choice = ""
        self.calibration_cells: list[Cell] = []
        self.harness_owned: dict[str, set[str]] = {}
        self.submitted: dict[str, float] = {}
        self.plan_info: dict[str, Any] = {}
        self.metric_times: list[float] = []
        self.metrics_cost_s = METRICS_COST_S
        #: renderer → [(measured s, estimated s)] of this run's finished grid cells (the run-time guard)
        self.observed: dict[str, list[tuple[float, float]]] = {}

    # -- helpers ------------------------------------------------------------------------------------------
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def _adapter(self, renderer: str) -> Any:
        if renderer not in self.adapters:
            try:
                self.adapters[renderer] = load_adapter(renderer, self.o.adapters.get(renderer))
            except Exception as exc:  # noqa: BLE001 - a missing adapter module is "unavailable", not a crash
                self.adapters[renderer] = None
                self.engine_info[renderer] = {"name": renderer, "available": False,
                                              "reason": f"adapter not importable: {type(exc).__name__}: {exc}"}
        return self.adapters[renderer]

    def _make_cell(self, scene: Scene, renderer: str, knobs: dict[str, Any], axis: str, role: str = "cell",
                   runs: int | None = None) -> Cell:
        defs = {k.name: k for k in self.knobs.get(renderer, [])}
        settings, scale = settings_for(renderer, knobs, scene, self.base_settings, defs,
                                       self.harness_owned.get(renderer, set()))
        spec = engine_axis(renderer)
        series = spec.series if spec is not None else None
        c = Cell(scene=scene.name, renderer=renderer, knobs=dict(knobs), axis=axis, role=role,
                 label=cell_label(knobs) or "defaults", settings=settings, resolution_scale=scale,
                 work=work_units(renderer, knobs, scene), runs=runs or self.o.repeat,
                 series=fmt_value(knobs[series]) if series and series in knobs else "")
        job_scene = self._job_scene(scene, scale)
        if job_scene is None:
            c.status, c.reason = "skipped", (f"resolution_scale {scale:g} does not divide "
                                             f"{scene.camera.width}×{scene.camera.height} exactly")
            return c
        c.key = render_key(job_scene.content_hash(), renderer, settings, c.runs)
        c.cached = not self.o.force and self.cache.load_render(c.key) is not None
        return c

    def _job_scene(self, scene: Scene, scale: float) -> Scene | None:
        if scale == 1.0:
            return scene
        f = round(1.0 / scale)
        if abs(1.0 / scale - f) > 1e-9 or scene.camera.width % f or scene.camera.height % f:
            return None
        return scene.with_camera(width=scene.camera.width // f, height=scene.camera.height // f)

    def _estimate(self, c: Cell) -> float:
        pairs = 2 if c.role == "cell" else 1
        if c.status != "planned":
            return 0.0
        if c.cached:
            return self.metrics_cost_s * pairs
        model = self.costs.get(c.renderer)
        if model is None:
            return 0.0
        return c.runs * model.run_s(c.work) + self.metrics_cost_s * pairs

    # -- rendering ------------------------------------------------------------------------------------------
    def _run_cells(self, cells: list[Cell], *, guard: bool = False) -> None:
        """Render ``cells`` (cache first) through the run's scheduler (:mod:`harness.run.scheduler`, at most
        ``--jobs`` in flight); with ``guard``, a cell whose estimate no longer fits the budget's time left is cut
        instead of sent (decided when a slot frees, after the measurements of every cell finished before)."""
        todo: list[Cell] = []
        for c in cells:
            if c.status != "planned":
                continue
            meta = None if self.o.force else self.cache.load_render(c.key)
            if meta is not None:
                self._done(c, meta, reused=True)
            else:
                todo.append(c)
        if not todo:
            return
        if self.scheduler is None:
            from harness.run.scheduler import Scheduler

            self.scheduler = Scheduler(self.o.executor, self.o.jobs, factory=self.o.executor_factory,
                                       progress=self.progress, max_in_flight=max(1, self.o.jobs))
        scenes = {s.name: s for s in self.scenes}
        for c in todo:
            scene = self._job_scene(scenes[c.scene], c.resolution_scale)
            assert scene is not None
            job = CellJob(key=c.key, scene_toml=scene.to_toml(), scene_label=str(scene.source or scene.name),
                          renderer=c.renderer, settings=c.settings, repeat=c.runs,
                          adapter=self.o.adapters.get(c.renderer), meshes=cell_meshes(scene))
            self.scheduler.submit(job, lambda r, c=c: self._result(c, r),
                                  before_send=lambda c=c: self._admit(c, guard))
        try:
            self.scheduler.run()
        except BaseException:
            self.scheduler.close()
            self.scheduler = None
            raise

    def _admit(self, c: Cell, guard: bool) -> bool:
        """Just before ``c`` is sent: cut it when ``guard`` and its corrected estimate exceeds the time left."""
        budget = self.o.budget_s
        left = (budget - self.elapsed()) if budget else math.inf
        ratio = self.correction(c.renderer)
        if guard and budget and c.role == "cell" and c.est_s * ratio > left:
            c.status = "cut"
            c.reason = (f"cut by the budget: estimated {c.est_s * ratio:.1f} s (calibrated "
                        f"{c.est_s:.1f} s × {ratio:.2g}, this run's measured/estimated ratio), "
                        f"{max(0.0, left):.1f} s of the budget left")
            self.progress("cut", cell=c)
            return False
        self.progress("submit", cell=c)
        self.submitted[c.id] = time.perf_counter()
        return True

    def correction(self, renderer: str) -> float:
        """Measured / estimated cost of this run's finished renders of ``renderer`` (all engines' when it has
        none yet), clamped to [0.5, 10]; 1 before anything finished. The run-time guard multiplies by it."""
        obs = self.observed.get(renderer) or [o for v in self.observed.values() for o in v]
        est = sum(e for _, e in obs)
        if not obs or est <= 0:
            return 1.0
        return min(10.0, max(0.5, sum(a for a, _ in obs) / est))

    def _result(self, c: Cell, r: CellResult) -> None:
        started = self.submitted.pop(c.id, None)
        self._store_result(c, r)
        if started is not None and c.est_s > 0 and c.role == "cell" and c.status == "ok":
            self.observed.setdefault(c.renderer, []).append((time.perf_counter() - started, c.est_s))

    def _store_result(self, c: Cell, r: CellResult) -> None:
        if r.outcome != "ok":
            msg = r.message + (f" (install: {r.install_command})" if r.install_command else "")
            self._failed(c, "skipped" if r.outcome == "skipped" else "error", msg)
            return
        meta = {"scene_label": c.scene, "renderer": r.renderer, "timing": r.timing, "engine": r.engine,
                "deviations": r.deviations, "rays": r.rays, "extra": r.extra, "host": r.host, "log": r.log,
                "settings": c.settings, "repeat": c.runs, "worker": r.worker}
        meta = self.cache.store_render(c.key, r.image, meta, r.engine_inputs)
        self.stats["rendered"] += 1
        self._done(c, meta, reused=False)

    def _done(self, c: Cell, meta: dict[str, Any], reused: bool) -> None:
        c.status = "ok"
        c.meta = meta
        c.cached = reused
        if reused:
            self.stats["reused"] += 1
        t = meta.get("timing") or {}
        c.timing = {"render_s": _stat(_runs_values(t, "render_s")), "wall_s": _stat(_runs_values(t, "wall_s")),
                    "compile_s": (t.get("compile_s") or {}).get("median") if t.get("compile_s") else None,
                    "runs": len(_runs_values(t, "render_s"))}
        if c.role == "cell":
            self.measure_cell(c)
        eng = meta.get("engine") or {}
        if eng and c.renderer not in self.engine_info:
            self.engine_info[c.renderer] = eng
        self.progress("cell", cell=c)

    def _failed(self, c: Cell, status: str, message: str) -> None:
        c.status, c.reason = status, message
        self.progress("cell", cell=c)

    # -- phases -----------------------------------------------------------------------------------------
    def _available(self) -> list[str]:
        truths = [lecture_truth()["renderer"], physical_truth_renderer()]
        wanted = list(dict.fromkeys([*self.o.renderers, *(t for t in truths if t)]))
        ok = []
        for r in wanted:
            a = self._adapter(r)
            if a is None:
                continue
            try:
                info = a.probe()
            except Exception as exc:  # noqa: BLE001
                self.engine_info[r] = {"name": r, "available": False, "reason": f"probe failed: {exc}"}
                continue
            self.engine_info[r] = info.to_dict()
            if not info.available:
                continue
            self.knobs[r] = engine_knobs(r, a)
            declared = {k.name for k in a.quality_knobs()}
            self.harness_owned[r] = {k.name for k in self.knobs[r]} - declared
            ok.append(r)
        return ok

    def calibrate(self, engines: list[str]) -> None:
        """Render the probes on the first scene and fit each engine's :class:`CostModel`."""
        scene = self.scenes[0]
        probe_cells: list[Cell] = []
        for r in engines:
            for knobs in probe_settings(r):
                probe_cells.append(self._make_cell(scene, r, knobs, "probe", role="probe", runs=1))
        self.progress("phase", name="calibration", count=len(probe_cells))
        self._run_cells(probe_cells)
        for r in engines:
            pts = []
            probes = []
            for c in probe_cells:
                if c.renderer != r or c.status != "ok" or not c.timing or not c.timing["render_s"]:
                    continue
                rs = c.timing["render_s"]["median"]
                ws = (c.timing["wall_s"] or {}).get("median", rs)
                cs = c.timing.get("compile_s") or 0.0
                pts.append((c.work, rs, ws, cs))
                probes.append({"label": c.label, "work": c.work, "render_s": rs, "wall_s": ws, "compile_s": cs,
                               "reused": c.cached})
            if pts:
                self.costs[r] = fit_cost(pts)
                self.costs[r].probes = probes
            else:
                why = next((c.reason for c in probe_cells if c.renderer == r and c.reason), "probe failed")
                self.engine_info.setdefault(r, {})
                self.engine_info[r] = {**self.engine_info[r], "available": False, "reason": why}
        self.calibration_cells = probe_cells
        ok = [c for c in probe_cells if c.status == "ok"]
        if len(ok) >= 2:  # time the metrics on probe images of the first scene (the planner charges it)
            times = time_metrics(self._image(ok[0]), [self._image(o) for o in ok[1:3]])
            self.metric_times.extend(times)
            self.metrics_cost_s = statistics.median(times)

    def choose_physical_truth(self) -> None:
        """The physical truth's spp: fixed by the options, or the highest of :func:`physical_truth_spp` whose
        estimated total over the scenes fits :data:`TRUTH_SHARE` of the budget."""
        if self.o.physical_truth_spp:
            self.truth_choice = f"spp = {self.o.physical_truth_spp} (set by the caller)"
            return
        model = self.costs.get(physical_truth_renderer())
        if model is None or not self.o.budget_s:
            self.physical_truth_spp = physical_truth_spp()[0]
            self.truth_choice = f"spp = {self.physical_truth_spp} (no budget limit)"
            return
        share = TRUTH_SHARE * self.o.budget_s
        for spp in physical_truth_spp():
            total = 0.0
            for s in self.scenes:
                c = self._make_cell(s, physical_truth_renderer(), {"spp": spp}, "truth", role="truth-physical",
                                    runs=1)
                total += 0.0 if c.cached else model.run_s(c.work)
            if total <= share or spp == physical_truth_spp()[-1]:
                self.physical_truth_spp = spp
                self.truth_choice = (f"spp = {spp}: the highest of {', '.join(map(str, physical_truth_spp()))} "
                                     f"whose estimated cost ({total:.0f} s over {len(self.scenes)} scenes) fits "
                                     f"{TRUTH_SHARE:.0%} of the {self.o.budget_s:.0f} s budget")
                return

    def build(self, engines: list[str]) -> None:
        """Truth cells and grid cells for every scene, with estimates."""
        for s in self.scenes:
            t: dict[str, Cell] = {}
            if lecture_truth()["renderer"] in engines:
                t["lecture"] = self._make_cell(s, lecture_truth()["renderer"],
                                               {"samples": self.o.lecture_truth_samples,
                                                "precision": lecture_truth()["precision"]},
                                               "truth", role="truth-lecture", runs=1)
            if physical_truth_renderer() in engines:
                t["physical"] = self._make_cell(s, physical_truth_renderer(), {"spp": self.physical_truth_spp},
                                                "truth", role="truth-physical", runs=1)
            self.truths[s.name] = t
            for r in self.o.renderers:
                if r not in engines:
                    continue
                knob_sets, axes, notes = grid_for(s, r, self.knobs[r], physical_truth_spp=self.physical_truth_spp,
                                                  axes=self.o.axes.get(r), one_at_a_time=self.o.one_at_a_time)
                for n in notes:
                    if n not in self.notes:
                        self.notes.append(n)
                for k, ax in zip(knob_sets, axes, strict=True):
                    self.cells.append(self._make_cell(s, r, k, ax))
        for c in self.all_cells():
            c.est_s = self._estimate(c)

    def all_cells(self) -> list[Cell]:
        return [c for t in self.truths.values() for c in t.values()] + self.cells

    def run(self, scenes: list[Scene]) -> dict[str, Any]:
        """The whole sweep over already loaded (and scaled) scenes; returns the sweep document (also written)."""
        self.outdir.mkdir(parents=True, exist_ok=True)
        self.cache.sweep_temporaries()
        self.scenes = list(scenes)
        engines = self._available()
        try:
            if self.scenes and engines:
                self.calibrate(engines)
                engines = [r for r in engines if r in self.costs]
                self.choose_physical_truth()
                self.build(engines)
                truths = [c for t in self.truths.values() for c in t.values()]
                # the most important cells first: the reverse of the order the budget drops them in
                todo = list(reversed(drop_order(self.cells)))
                if self.o.budget_s:
                    left = self.o.budget_s - self.elapsed() - sum(c.est_s for c in truths)
                    # jobs cells run side by side (each with cpu_count/jobs threads): ≈ jobs× the serial budget
                    total, fits = 0.0, 0
                    for c in todo:
                        total += c.est_s
                        fits += total <= left * max(1, self.o.jobs)
                    self.plan_info = {"planned_cuts": len(todo) - fits, "estimated_grid_s": total,
                                      "budget_left_after_calibration_s": left}
                    self.progress("plan", cells=len(todo), cuts=len(todo) - fits, estimated_s=total, left_s=left)
                self.progress("phase", name="truths", count=len(truths))
                self._run_cells(truths)
                self.progress("phase", name="grid", count=len(todo))
                self._run_cells(todo, guard=True)
        finally:
            if self.scheduler is not None:
                self.scheduler.close()
                self.scheduler = None
        self.measure()
        doc = self.document()
        write_sweep(self.outdir, doc)
        return doc

    # -- metrics and analysis ---------------------------------------------------------------------------------
    def _image(self, c: Cell) -> np.ndarray:
        from harness.images import read_image

        img = read_image(Path(c.meta["dir"]) / "image.exr")
        return upscale(img, round(1.0 / c.resolution_scale)) if c.resolution_scale != 1.0 else img

    def _metrics(self, truth: Cell, c: Cell) -> dict[str, Any]:
        from harness.metrics import DEFAULT_PIXEL_THRESHOLD, METRICS_VERSION

        test_key = c.key + (f"|upscale{round(1.0 / c.resolution_scale)}" if c.resolution_scale != 1.0 else "")
        test_key += f"|sweep-metrics-v{SWEEP_METRICS_VERSION}"
        key = pair_key(truth.key, test_key, METRICS_VERSION, DEFAULT_PIXEL_THRESHOLD)
        cached = None if self.o.force else self.cache.load_pair(key)
        if cached is not None:
            self.stats["metrics_reused"] += 1
            return cached["metrics"]
        t0 = time.perf_counter()
        m = sweep_metrics(self._image(truth), self._image(c))
        self.metric_times.append(time.perf_counter() - t0)
        self.stats["metrics_computed"] += 1
        return self.cache.store_pair(key, {"metrics": m}, {})["metrics"]

    def measure(self) -> None:
        """Errors of every finished cell against the truths of its scene (cells measured already are kept)."""
        for c in self.cells + [t.get("lecture") for t in self.truths.values() if t.get("lecture")]:
            assert c is not None
            self.measure_cell(c)

    def measure_cell(self, c: Cell) -> None:
        """Errors of one finished cell against its scene's finished truths. Called as each grid cell finishes
        (before the next is submitted, so the time is inside the budget and never overlaps a render)."""
        if c.status != "ok":
            return
        t = self.truths.get(c.scene, {})
        for plane in PLANES:
            truth = t.get(plane)
            if truth is None or truth.status != "ok" or truth is c or plane in c.errors:
                continue
            if plane == "lecture" and not self._lecture_model(c.renderer):
                continue
            try:
                c.errors[plane] = _pick(self._metrics(truth, c))
            except Exception as exc:  # noqa: BLE001 - one bad image must not lose the sweep
                c.errors[plane] = None
                c.reason = f"metrics failed: {type(exc).__name__}: {exc}"

    def _lecture_model(self, renderer: str) -> bool:
        a = self.adapters.get(renderer)
        return bool(getattr(a, "lecture_model", renderer != physical_truth_renderer()))

    def document(self) -> dict[str, Any]:
        """The ``sweep.json`` document (module doc; :func:`analyse` fills the per-scene analysis)."""
        prov = res.provenance(self.o.command, self.o.jobs, self.render_threads, self.o.executor)
        hosts = sorted({c.meta.get("host") for c in self.all_cells() if c.meta.get("host")})
        prov["hosts"] = hosts
        prov["engines"] = self.engine_info
        physical = physical_truth_renderer()
        delta_materials = (engines.hook(physical, "delta_bsdfs") if physical else None) or (lambda _s: [])

        scenes_doc: dict[str, Any] = {}
        for s in self.scenes:
            truths = {}
            for plane, c in self.truths.get(s.name, {}).items():
                d = cell_dict(c, self.o.time_metric)
                if c.status == "ok":
                    rel = Path("sweep") / s.name / f"truth-{plane}.png"
                    try:
                        copy_atomic(Path(c.meta["dir"]) / "image.png", self.outdir / rel)
                        d["image"] = str(rel)
                    except OSError:
                        d["image"] = None
                    noise = (c.meta.get("extra") or {}).get("noise")
                    d["noise"] = noise
                truths[plane] = d
            scenes_doc[s.name] = {"file": str(s.source) if s.source else None, "hash": s.content_hash(),
                                  "width": s.camera.width, "height": s.camera.height, "max_depth": s.max_depth,
                                  "samples": s.camera.samples, "truths": truths,
                                  "delta_bsdfs": delta_materials(s),
                                  "cells": [cell_dict(c, self.o.time_metric) for c in self.cells
                                            if c.scene == s.name]}
        doc = {
            "schema": SCHEMA, "schema_version": SCHEMA_VERSION, "provenance": prov,
            "config": {
                "renderers": list(self.o.renderers), "size_scale": self.o.size_scale, "repeat": self.o.repeat,
                "jobs": self.o.jobs, "executor": self.o.executor, "budget_s": self.o.budget_s,
                "time_metric": self.o.time_metric, "error_metrics": list(ERROR_METRICS),
                "flip_targets": list(FLIP_TARGETS), "one_at_a_time": self.o.one_at_a_time,
                "grid": ("one knob at a time around each engine's defaults, plus the engine's main quality axis "
                         "(a full cartesian product is too big); depth knobs only below the scene's max_depth, "
                         f"at most {MAX_KNOB_VALUES} values"),
                "resolution": (f"scenes swept at {self.o.size_scale:g} × their resolution"
                               + (" (reduced)" if self.o.size_scale < 1 else "")),
                "timing": ("median (min–max) of the engine's own render_s over all runs of a cell (JIT/kernel "
                           "compilation is compile_s, never in render_s); wall_s = the whole engine call"),
                "comparable": "times are comparable only inside one run on one host",
                "axes": {r: {"main": s.main, "pivot": s.pivot, "pivot_for": s.pivot_for}
                         for r, s in engine_axes().items()},
            },
            "truths": {
                "lecture": {"renderer": lecture_truth()["renderer"], "samples": self.o.lecture_truth_samples,
                            "precision": lecture_truth()["precision"], "max_depth": "the scene's",
                            "description": (f"reference tracer at samples = {self.o.lecture_truth_samples} "
                                            f"({self.o.lecture_truth_samples}² rays per pixel), float64, the "
                                            "scene's max_depth: the converged lecture-model image")},
                "physical": {"renderer": physical_truth_renderer(), "spp": self.physical_truth_spp,
                             "max_depth": "the scene's (+1 path segment)", "choice": self.truth_choice,
                             "description": (f"Mitsuba physical mode (path tracing) at {self.physical_truth_spp} "
                                             "spp at the sweep resolution; its own noise (sigma) is the floor "
                                             "of the physical plane")},
            },
            "engines": {r: {"knobs": [{"name": k.name, "values": list(k.values), "trades": k.trades,
                                       "default": k.default} for k in self.knobs.get(r, [])],
                            "lecture_model": self._lecture_model(r),
                            "cost_model": self.costs[r].to_dict() if r in self.costs else None,
                            "info": self.engine_info.get(r)}
                        for r in dict.fromkeys([*self.o.renderers, *self.engine_info])},
            "scenes": scenes_doc,
            "plan": {**self.plan_info, "order": "the most important cells first; the budget drops the most "
                     "expensive cell of the (scene, engine) group with the largest estimated total first",
                     "cut": [{"scene": c.scene, "renderer": c.renderer, "label": c.label, "axis": c.axis,
                              "est_s": c.est_s, "reason": c.reason} for c in self.cells if c.status == "cut"],
                     "estimated_s": sum(c.est_s for c in self.all_cells() if c.status not in ("cut",)),
                     "calibration_scene": self.scenes[0].name if self.scenes else None,
                     "metrics_s_per_pair": self.metrics_cost_s},
            "notes": list(self.notes),
            "run": {"wall_s": self.elapsed(), "complete": True, **self.stats},
        }
        analyse(doc)
        return doc


SWEEP_METRICS_VERSION = 1


def time_metrics(ref: np.ndarray, tests: list[np.ndarray],
                 fn: Callable[[np.ndarray, np.ndarray], Any] | None = None) -> list[float]:
    """Seconds per :func:`sweep_metrics` call (``fn``) of ``ref`` against each of ``tests``, after one untimed
    warm-up call: the first call in a process pays the imports and FLIP's set-up once (6.6 s against 0.15 s
    for the next, 80×60, 2 loaded cores), and charging that to every one of the grid's ~1000 pairs made the
    planner cut 9 cells in 10 — forward vs backward was left with one spp per integrator, or none."""
    fn = fn or sweep_metrics
    fn(ref, tests[0])
    out = []
    for t in tests:
        t0 = time.perf_counter()
        fn(ref, t)
        out.append(time.perf_counter() - t0)
    return out


def sweep_metrics(ref: np.ndarray, test: np.ndarray) -> dict[str, Any]:
    """The sweep's errors, from :mod:`harness.metrics` (same definitions as compare): LDR-FLIP mean, RMSE,
    PSNR, mean ΔE2000. HDR-FLIP and SSIM are left out: the sweep does not use them and HDR-FLIP costs twice
    LDR-FLIP."""
    import math as _m

    from harness.metrics import delta_e2000, flip_ldr, psnr, rmse

    p = psnr(ref, test)
    flip_mean, _ = flip_ldr(ref, test)
    return {"flip_mean": flip_mean, "rmse": rmse(ref, test), "psnr": p if _m.isfinite(p) else None,
            "identical": p == _m.inf, "delta_e2000_mean": float(np.mean(delta_e2000(ref, test))), "ssim": None}


def _pick(m: dict[str, Any]) -> dict[str, Any]:
    keys = ("flip_mean", "rmse", "delta_e2000_mean", "psnr", "ssim", "identical")
    return {k: m.get(k) for k in keys}


def cell_dict(c: Cell, time_metric: str = "render_s") -> dict[str, Any]:
    """A cell as JSON (the ``cells`` entries of sweep.json)."""
    t = c.timing or {}
    return {"id": c.id, "renderer": c.renderer, "label": c.label, "knobs": c.knobs, "axis": c.axis,
            "series": c.series, "role": c.role, "status": c.status, "reason": c.reason, "settings": c.settings,
            "resolution_scale": c.resolution_scale, "runs": c.runs,
            "time": (t.get(time_metric) or None), "timing": t or None, "est_s": c.est_s,
            "errors": {p: c.errors.get(p) for p in PLANES}, "host": c.meta.get("host"),
            "worker": c.meta.get("worker"),
            "engine": {k: (c.meta.get("engine") or {}).get(k) for k in ("version", "variant")},
            "cache": {"key": c.key, "reused": c.cached}, "on_front": {}}


# ---------------------------------------------------------------------------------------------------------
# Analysis (pure: a sweep document in, fronts and tables added)


def _points(scene: dict[str, Any], plane: str, include_truth: bool = True) -> list[dict[str, Any]]:
    pts = [c for c in scene["cells"] if c["status"] == "ok" and (c["errors"] or {}).get(plane)]
    if include_truth and plane == "physical":
        t = scene["truths"].get("lecture")
        if t and t["status"] == "ok" and (t.get("errors") or {}).get("physical"):
            pts.append(t)
    return pts


def _t(c: dict[str, Any]) -> float | None:
    return (c.get("time") or {}).get("median")


def analyse(doc: dict[str, Any]) -> None:
    """Add per-scene ``fronts``, ``time_to_reach`` and ``lecture_vs_path`` and the cross-scene
    ``front_counts`` to a sweep document (in place)."""
    counts: dict[str, dict[tuple[str, str], list[str]]] = {p: {} for p in PLANES}
    for name, s in doc["scenes"].items():
        s["fronts"] = {}
        s["time_to_reach"] = {}
        for plane in PLANES:
            pts = _points(s, plane)
            fronts = {}
            for metric in ERROR_METRICS:
                idx = pareto_front([_t(c) for c in pts], [c["errors"][plane].get(metric) for c in pts])
                fronts[metric] = [pts[i]["id"] for i in idx]
                if metric == "flip_mean":
                    for i, c in enumerate(pts):
                        c.setdefault("on_front", {})[plane] = i in idx
                    for i in idx:
                        counts[plane].setdefault((pts[i]["renderer"], pts[i]["label"]), []).append(name)
            s["fronts"][plane] = fronts
            table: dict[str, dict[str, Any]] = {}
            for r in dict.fromkeys(c["renderer"] for c in pts):
                mine = [c for c in pts if c["renderer"] == r and c.get("role") == "cell"]
                row = {}
                for x in FLIP_TARGETS:
                    i = time_to_reach([_t(c) for c in mine], [c["errors"][plane].get("flip_mean") for c in mine], x)
                    row[f"{x:g}"] = None if i is None else {"time": _t(mine[i]), "label": mine[i]["label"],
                                                            "flip_mean": mine[i]["errors"][plane]["flip_mean"]}
                table[r] = row
            s["time_to_reach"][plane] = table
        s["lecture_vs_path"] = lecture_vs_path(s)
        s["forward_vs_backward"] = forward_vs_backward(s)
    doc["front_counts"] = {
        plane: sorted(({"renderer": r, "label": lbl, "count": len(sc), "scenes": sc}
                       for (r, lbl), sc in counts[plane].items()),
                      key=lambda d: (-d["count"], d["renderer"], d["label"]))
        for plane in PLANES}


def lecture_vs_path(scene: dict[str, Any]) -> dict[str, Any] | None:
    """On the physical plane: the lecture model's best FLIP (any lecture engine, any setting, or the lecture
    truth) and the cheapest path-tracing cell that beats it — "how many seconds of path tracing buy more
    accuracy than the lecture model"."""
    pts = _points(scene, "physical")
    lecture = [c for c in pts if c["renderer"] != physical_truth_renderer()]
    # backward path tracing only: a series cell (ptracer) converges elsewhere where a BSDF is a delta
    path = [c for c in pts if c["renderer"] == physical_truth_renderer() and c.get("role") == "cell"
            and not c.get("series")]
    if not lecture or not path:
        return None
    best = min(lecture, key=lambda c: (c["errors"]["physical"]["flip_mean"], _t(c) or math.inf))
    flip = best["errors"]["physical"]["flip_mean"]
    beat = [c for c in path if c["errors"]["physical"]["flip_mean"] < flip and _t(c) is not None]
    first = min(beat, key=lambda c: _t(c)) if beat else None  # type: ignore[arg-type, return-value]
    best_path = min(path, key=lambda c: c["errors"]["physical"]["flip_mean"])
    return {"lecture_best": {"renderer": best["renderer"], "label": best["label"], "flip_mean": flip,
                             "time": _t(best), "role": best.get("role")},
            "path_beats_it": None if first is None else {"label": first["label"], "time": _t(first),
                                                         "flip_mean": first["errors"]["physical"]["flip_mean"]},
            "path_best": {"label": best_path["label"], "time": _t(best_path),
                          "flip_mean": best_path["errors"]["physical"]["flip_mean"]}}


#: The error the forward/backward comparison equalises (module doc: RMSE follows 1/√spp, FLIP saturates).
FVB_METRIC = "rmse"


def forward_backward() -> tuple[str, str, str] | None:
    """(series knob, forward value, backward value) of the physical truth (``SweepSpec.forward_backward``:
    Mitsuba's ``integrator`` = ``ptracer`` / ``path``), None when no engine declares them."""
    name = physical_truth_renderer()
    s = engines.spec(name).sweep if name else None
    if s is None or s.forward_backward is None or s.axis is None or s.axis.series is None:
        return None
    return (s.axis.series, *s.forward_backward)


def _fvb_curve(scene: dict[str, Any], integrator: str, metric: str) -> list[dict[str, Any]]:
    """The physical-mode main-axis cells of one integrator with their error against the physical truth,
    by time (main-axis cells only: a one-knob cell changes the depth, i.e. the image it converges to)."""
    fb = forward_backward()
    if fb is None:
        return []
    knob, _, backward = fb
    pts = []
    for c in scene.get("cells", []):
        if c["renderer"] != physical_truth_renderer() or c.get("role") != "cell" or c.get("axis") != "main":
            continue
        if (c.get("knobs") or {}).get(knob, backward) != integrator or c.get("status") != "ok":
            continue
        e = ((c.get("errors") or {}).get("physical") or {}).get(metric)
        t = c.get("time") or {}
        if e is None or t.get("median") is None:
            continue
        pts.append({"label": c["label"], "spp": (c.get("knobs") or {}).get("spp"), "error": float(e),
                    "time": {k: float(t.get(k) or t["median"]) for k in ("median", "min", "max")}})
    return sorted(pts, key=lambda p: p["time"]["median"])


def time_at_error(points: list[dict[str, Any]], target: float, which: str = "median") -> float | None:
    """When an error–time curve (points by time) first reaches ``target``: log–log interpolation between the
    last point above it and the first at or below it (the first point's own time when that one is already at
    or below: the curve reached it no later); ``which`` picks the cells' ``median``/``min``/``max`` time. None
    when it never does."""
    prev: dict[str, Any] | None = None
    for p in points:
        if p["error"] <= target:
            t1 = p["time"][which]
            if prev is None or target <= 0 or p["error"] <= 0:
                return float(t1)
            t0 = prev["time"][which]
            f = (math.log(target) - math.log(prev["error"])) / (math.log(p["error"]) - math.log(prev["error"]))
            return float(math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0))))
        prev = p
    return None


def forward_vs_backward(scene: dict[str, Any], metric: str = FVB_METRIC) -> dict[str, Any]:
    """Particle tracing (forward) vs path tracing (backward) on the physical plane (module doc). ``status``:
    ``ratio`` (``ratio`` = t_forward / t_backward at the ``target`` error, ``spread`` [lo, hi] from the cells'
    min–max times: forward min / backward max … forward max / backward min; ``bound`` None when both times are
    interpolated, else ``lower``/``upper``/``unbracketed`` with ``note``: :func:`_fvb_bound`), ``no-ratio`` (delta
    BSDFs: ``reason`` and ``plateau``) or ``missing`` (a curve was not measured: ``reason``)."""
    _, forward, backward = forward_backward() or ("", "forward", "backward")
    fwd = _fvb_curve(scene, forward, metric)
    bwd = _fvb_curve(scene, backward, metric)
    out: dict[str, Any] = {"metric": metric, "forward": fwd, "backward": bwd, "ratio": None, "spread": None,
                           "target": None, "times": None, "plateau": None, "reason": "", "bound": None,
                           "note": ""}
    delta = scene.get("delta_bsdfs") or []
    if delta:
        out["status"] = "no-ratio"
        out["reason"] = (f"delta BSDFs ({', '.join(delta)}: mirror, smooth glass or smooth coating in physical "
                         "mode): a light path cannot be connected from a delta BSDF to a pinhole camera, so "
                         "particle tracing converges to another image (what is seen in or through them is "
                         "missing)")
        if fwd:
            by_spp = sorted(fwd, key=lambda p: p["spp"] or 0)
            out["plateau"] = {"forward_first": by_spp[0], "forward_last": by_spp[-1],
                              "forward_best": min(fwd, key=lambda p: p["error"]),
                              "backward_best": min(bwd, key=lambda p: p["error"]) if bwd else None,
                              **plateau_reached(by_spp)}
        else:
            out["reason"] += (f"; no plateau to show: no measured {forward} cell (cut by the budget, failed, or "
                              "not swept: see the cut list)")
        return out
    if not fwd or not bwd:
        missing = [n for n, c in ((forward, fwd), (backward, bwd)) if not c]
        out["status"] = "missing"
        out["reason"] = (f"no measured {' and no '.join(missing)} cell (cut by the budget, failed, or not swept: "
                         "see the cut list)")
        return out
    target = max(min(p["error"] for p in fwd), min(p["error"] for p in bwd))
    times = {k: {"forward": time_at_error(fwd, target, k), "backward": time_at_error(bwd, target, k)}
             for k in ("median", "min", "max")}
    tf, tb = times["median"]["forward"], times["median"]["backward"]
    out["target"], out["times"] = target, times
    if tf is None or tb is None or tb <= 0:
        out["status"], out["reason"] = "missing", "a curve does not reach the common error"
        return out
    out["status"], out["ratio"] = "ratio", tf / tb
    f_lo, f_hi = times["min"]["forward"], times["max"]["forward"]
    b_lo, b_hi = times["min"]["backward"], times["max"]["backward"]
    if f_lo and f_hi and b_lo and b_hi:
        out["spread"] = [f_lo / b_hi, f_hi / b_lo]
    out["bound"], out["note"] = _fvb_bound(fwd, bwd, target, forward, backward)
    return out


#: The forward curve has flattened when its last step fell by less than this share of the 1/√spp fall (in log).
PLATEAU_FALL_SHARE = 0.5


def plateau_reached(by_spp: list[dict[str, Any]]) -> dict[str, Any]:
    """``reached``: whether the forward curve (points by spp) has stopped falling like Monte Carlo noise — its
    last step's error fell by less than :data:`PLATEAU_FALL_SHARE` of the 1/√spp fall, in log — and ``fall``,
    that share (None with fewer than two spp). A curve still falling at its last spp shows no plateau yet: the
    bias is hidden under the noise there (the budget cut the higher spp)."""
    pts = [p for p in by_spp if p.get("spp") and p["error"] > 0]
    if len(pts) < 2 or pts[-1]["spp"] <= pts[-2]["spp"]:
        return {"reached": None, "fall": None}
    a, b = pts[-2], pts[-1]
    fall = math.log(b["error"] / a["error"]) / math.log(math.sqrt(a["spp"] / b["spp"]))
    return {"reached": bool(fall < PLATEAU_FALL_SHARE), "fall": fall}


def _fvb_bound(fwd: list[dict[str, Any]], bwd: list[dict[str, Any]], target: float, forward: str = "forward",
               backward: str = "backward") -> tuple[str | None, str]:
    """Whether the ratio is a time-to-equal-error ratio (None) or only a bound: a curve whose cheapest cell is
    already at or below the target reached it no later than that cell, so its time is an upper bound —
    ``"lower"`` (backward's is: t_forward / t_backward is at least the ratio), ``"upper"`` (forward's is: at
    most) or ``"unbracketed"`` (both are: no bound either way). With ``note``, the sentence that says so
    (``forward``/``backward``: the two integrators' names)."""
    f0, b0 = fwd[0], bwd[0]
    f_first, b_first = f0["error"] <= target, b0["error"] <= target
    if not (f_first or b_first):
        return None, ""

    def cell(name: str, p: dict[str, Any]) -> str:
        return f"{name}'s cheapest cell (spp={p['spp']}, {FVB_METRIC} {p['error']:.3g})"

    if b_first and not f_first:
        return "lower", (f"{cell(backward, b0)} is already at or below the target {target:.3g}: backward needs at "
                         "most that cell's time, so forward is at least this many times slower (the curves do not "
                         "overlap within the swept spp)")
    if f_first and not b_first:
        return "upper", (f"{cell(forward, f0)} is already at or below the target {target:.3g}: forward needs at "
                         "most that cell's time, so the ratio is at most this")
    return "unbracketed", (f"both cheapest cells ({backward} {b0['error']:.3g}, {forward} {f0['error']:.3g}) are "
                           f"already at or below the target {target:.3g}: a ratio of two upper bounds, no bound "
                           "either way")


# ---------------------------------------------------------------------------------------------------------
# Files


CSV_COLUMNS = ["scene", "renderer", "label", "axis", "role", "status", "reason", "plane", "flip_mean", "rmse",
               "delta_e2000_mean", "psnr", "time_median", "time_min", "time_max", "wall_median", "runs",
               "on_front", "est_s", "reused", "knobs"]


def to_csv(doc: dict[str, Any]) -> str:
    """One row per cell × truth (cells without errors: one row with an empty ``plane``)."""
    import csv
    import io
    import json

    buf = io.StringIO()
    w = csv.DictWriter(buf, CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for name, s in doc["scenes"].items():
        rows = list(s["cells"]) + [t for t in s["truths"].values()]
        for c in rows:
            t = c.get("time") or {}
            wall = ((c.get("timing") or {}).get("wall_s") or {})
            base = {"scene": name, "renderer": c["renderer"], "label": c["label"], "axis": c["axis"],
                    "role": c["role"], "status": c["status"], "reason": c["reason"], "time_median": t.get("median"),
                    "time_min": t.get("min"), "time_max": t.get("max"), "wall_median": wall.get("median"),
                    "runs": c["runs"], "est_s": round(c["est_s"], 3), "reused": c["cache"]["reused"],
                    "knobs": json.dumps(c["knobs"], sort_keys=True)}
            planes = [p for p in PLANES if (c.get("errors") or {}).get(p)]
            if not planes:
                w.writerow(base)
            for p in planes:
                e = c["errors"][p]
                w.writerow({**base, "plane": p, **{k: e.get(k) for k in ("flip_mean", "rmse", "delta_e2000_mean",
                                                                          "psnr")},
                            "on_front": (c.get("on_front") or {}).get(p)})
    return buf.getvalue()


def write_sweep(outdir: Path, doc: dict[str, Any]) -> None:
    """``sweep.json`` and ``sweep.csv`` (atomic), and ``"sweep": "sweep.json"`` in results.json's sections
    when results.json exists."""
    outdir = Path(outdir)
    res.write_json(outdir / "sweep.json", doc)
    res.atomic_write_text(outdir / "sweep.csv", to_csv(doc))
    register_section(outdir)


def register_section(outdir: Path) -> bool:
    """Add ``"sweep": "sweep.json"`` to ``results.json``'s ``sections`` (atomically); False when there is no
    readable results.json."""
    import json

    path = Path(outdir) / "results.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not isinstance(doc, dict):
        return False
    sections = doc.get("sections") if isinstance(doc.get("sections"), dict) else {}
    if sections.get("sweep") == "sweep.json":
        return True
    doc["sections"] = {**sections, "sweep": "sweep.json"}
    res.atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return True


def load_scenes(files: Iterable[Path], size_scale: float) -> list[Scene]:
    """Load and scale scene files (a :class:`~harness.scene.SceneError` propagates: bad input)."""
    from harness.scene import FieldError, SceneError, load_scene

    out: list[Scene] = []
    names: set[str] = set()
    for f in files:
        s = scale_scene(load_scene(f), size_scale)
        if s.name in names:
            raise SceneError([FieldError(str(f), "scene.name", f"duplicate scene name {s.name!r}")])
        names.add(s.name)
        out.append(s)
    return out


__all__ = ["Cell", "CostModel", "Sweep", "SweepOptions", "analyse", "cell_label", "engine_knobs", "fit_cost",
           "forward_vs_backward", "grid_for", "lecture_vs_path", "load_scenes", "plan_cuts", "register_section",
           "settings_for",
           "time_at_error", "time_metrics", "to_csv", "upscale", "work_units", "write_sweep"]
