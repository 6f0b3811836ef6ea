"""What the engines declare for the sweep: each engine's :class:`~harness.engines.spec.SweepSpec`, read through
the registry (:mod:`harness.engines`) — the two truths and their planes, each engine's main quality axis, the knobs
the sweep adds itself, the knobs that set the ray generations, the calibration probes and the forward/backward
pair. The registry's roles say which engine is which truth; no engine's name is written here."""

from __future__ import annotations

from typing import Any

from harness import engines
from harness.engines.spec import AxisSpec, QualityKnob


def depth_knobs(renderer: str) -> tuple[str, ...]:
    """The knobs of ``renderer`` that set the ray generations: ``max_depth`` and the engine's own name for it
    (``SweepSpec.depth_knob``, e.g. POV-Ray's ``max_trace_level``)."""
    s = engines.find(renderer)
    return tuple(dict.fromkeys(("max_depth", s.sweep.depth_knob if s else "max_depth")))


#: The two truths' planes: a cell's errors are measured against each truth that applies to it.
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


def forward_backward() -> tuple[str, str, str] | None:
    """(series knob, forward value, backward value) of the physical truth (``SweepSpec.forward_backward``:
    Mitsuba's ``integrator`` = ``ptracer`` / ``path``), None when no engine declares them."""
    name = physical_truth_renderer()
    s = engines.spec(name).sweep if name else None
    if s is None or s.forward_backward is None or s.axis is None or s.axis.series is None:
        return None
    return (s.axis.series, *s.forward_backward)
