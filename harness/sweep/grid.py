"""The grid: which settings of each engine a sweep renders (one :class:`Cell` per scene × engine × setting),
and a setting as the compare suite's RenderSettings fields (:func:`settings_for`, so a cell at the defaults shares
compare's cache key).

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
compared at equal error (:func:`~harness.sweep.analysis.forward_vs_backward`). The budget treats each series as
its own group.

Depth knobs take only values *below* the scene's ``max_depth`` (the truths are at the scene's depth; deeper
values only cost time), thinned to at most :data:`MAX_KNOB_VALUES`. Main-axis values are capped below the
truth (reference samples < 16, physical spp ≤ truth spp / 4). Scenes are swept at reduced resolution
(``size_scale``, default 0.25: 80×60 for the 320×240 canonical scenes).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from harness.engines.spec import QualityKnob
from harness.scene import Scene
from harness.sweep.options import DEFAULT_REPEAT
from harness.sweep.specs import depth_knobs, engine_axis, harness_knobs, lecture_truth

MAX_KNOB_VALUES = 3
SETTINGS_FIELDS = ("precision", "samples", "max_depth", "spp")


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
