"""What a cell costs, and what the budget cuts: the work of a cell (:func:`work_units`), the cost model fitted on
the calibration probes (:class:`CostModel`, :func:`fit_cost`) and the planner (:func:`drop_order`,
:func:`plan_cuts`). The calibration itself (rendering the probes) and the run-time guard are phases of the run
(:meth:`harness.sweep.run.Sweep.calibrate`, :meth:`~harness.sweep.run.Sweep.correction`).

Cost model and budget
=====================
A calibration renders two probes per engine on the first scene (one run each, cached like any cell):
``render_s = a + b·work`` with ``work = pixels × rays-per-pixel × depth factor`` (:func:`work_units`) and a
fixed per-run ``overhead`` = the smallest ``wall_s − render_s − compile_s`` of the probes (process start,
parsing; what only a worker's first call pays — JIT compile, imports — is not per-run), plus the smallest
``compile_s`` (paid by every run where the engine starts a process per render). A cell costs
``runs × (overhead + a + b·work)`` plus the client's metrics time per truth pair (timed after one untimed
warm-up call: :func:`harness.sweep.measure.time_metrics`); cached cells cost only their metrics. The budget
drops cells in :func:`drop_order`: repeatedly the most expensive cell of the (scene, engine) group with the
largest estimated total (one-knob cells before main-axis cells; each group keeps its cheapest main-axis cell as
long as anything else can go). The grid is rendered in the reverse order (most important first) and a cell is
rendered only while its estimate × this run's measured/estimated ratio
(:meth:`harness.sweep.run.Sweep.correction`) fits the time left, so a pessimistic calibration on a loaded
machine does not cut cells that would fit. Every cut cell is listed (output and page) with its estimate. The
truths are rendered first and never cut.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from harness import engines
from harness.scene import Scene
from harness.sweep.grid import Cell
from harness.sweep.specs import depth_knobs

#: Share of the budget the physical truths may take together.
TRUTH_SHARE = 0.25
#: Client time per metrics pair (s) charged by the planner until the calibration has timed one.
METRICS_COST_S = 0.5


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
