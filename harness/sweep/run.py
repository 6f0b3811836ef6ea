"""The run: :class:`Sweep` renders a sweep's cells through the scheduler and measures each as it finishes.

:meth:`Sweep.run`: the engines available (probed), the calibration (:meth:`Sweep.calibrate`: the probes on the
first scene, fitted by :func:`harness.sweep.cost.fit_cost`), the physical truth's spp
(:meth:`Sweep.choose_physical_truth`), the truth and grid cells with their estimates (:meth:`Sweep.build`), the
truths, then the grid in the reverse of :func:`harness.sweep.cost.drop_order` under the run-time guard
(:meth:`Sweep.correction`); then the document (:func:`harness.sweep.output.sweep_document`), written.

Timing: every cell is rendered ``repeat`` times (default 3) by :func:`harness.run.cell.render_cell` in one worker
(sent by :class:`harness.run.scheduler.Scheduler`, which handles dead workers, hung cells and notices);
the time is the median (min–max) of the engine's own ``render_s`` over all runs (JIT/kernel compilation is
``compile_s``, never inside ``render_s``). Times are comparable only inside one run on one host.

Renders and metrics go through the compare suite's cache (``OUT/.cache``), so an unchanged cell is reused.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from harness.cache import Cache, pair_key, render_key
from harness.engines.spec import QualityKnob
from harness.run.cell import CellJob, CellResult, cell_meshes, load_adapter
from harness.run.scheduler import Scheduler
from harness.scene import Scene
from harness.sweep.cost import METRICS_COST_S, TRUTH_SHARE, CostModel, drop_order, fit_cost, work_units
from harness.sweep.grid import Cell, cell_label, engine_knobs, fmt_value, grid_for, settings_for
from harness.sweep.measure import SWEEP_METRICS_VERSION, _pick, sweep_metrics, time_metrics, upscale
from harness.sweep.options import SweepOptions
from harness.sweep.output import sweep_document, write_sweep
from harness.sweep.specs import (
    PLANES,
    engine_axis,
    lecture_truth,
    physical_truth_renderer,
    physical_truth_spp,
    probe_settings,
)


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
                          adapter=self.o.adapters.get(c.renderer), meshes=cell_meshes(scene),
                          origin=dict(scene.origin))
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
        """The ``sweep.json`` document (:func:`harness.sweep.output.sweep_document`)."""
        return sweep_document(self)
