"""The comparison suite: every scene × renderer rendered through an executor, compared with the reference.

Work split (so a cell can run on another machine with no shared filesystem):

* **worker side** — :func:`harness.run.cell.render_cell` (the cell type and its timing conventions live there);
* **client side** — :class:`Suite`: cache look-ups, submission (reference renders of a scene first), files,
  metrics, thresholds, ray-count gate, per-term diagnosis, emulated references, and ``results.json``
  rewritten atomically after every finished cell.

A cell that fails its thresholds against the lecture image and declares emulated deviations gets one more
reference render: the scene with every declared emulation switched on (render option ``emulate``,
:mod:`harness.emulation`, ``repeat = 1``); the engine is judged against it with the same thresholds (and ray
counts), the record's ``emulation`` block keeps that image and both distances, and
:func:`harness.thresholds.classify` decides. The record is emitted when its parts (diagnosis, emulation) are
both done.

Timing conventions: :mod:`harness.run.cell` (run 1 cold, the statistics over the warm runs).

Robustness: every render goes through :class:`harness.run.scheduler.Scheduler` (the same one the sweep and the
stability suite use): a worker that dies, a cell the watchdog stops, a worker's "compiling kernels" notice
(a ``compile`` progress event) are handled there; a failed render comes back as an ``error`` result like any
other, and the suite goes on.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness import results as res
from harness.cache import Cache, copy_atomic, pair_key, render_key
from harness.run.cell import CellJob, CellResult, cell_meshes, render_cell, stats, summarize_timing
from harness.run.scheduler import Scheduler
from harness.scene import FieldError, Scene, SceneError, load_scene, scene_from_dict


def _default_renderers() -> list[str]:
    from harness import engines

    return list(engines.names())


# ---------------------------------------------------------------------------------------------------------
# Client side


@dataclass
class SuiteOptions:
    outdir: Path
    renderers: list[str] = field(default_factory=_default_renderers)
    repeat: int = 3
    jobs: int = 1
    force: bool = False
    diagnose_all: bool = False
    timeout_s: float = 600.0
    executor: str = "local"
    size_scale: float = 1.0
    command: list[str] = field(default_factory=list)
    #: renderer → "module:Class", overriding harness.engines (tests use fake engines)
    adapters: dict[str, str] = field(default_factory=dict)
    #: renderer → RenderSettings.options (engine quality knobs; e.g. POV-Ray's test-only ``extra_sdl``)
    render_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    executor_factory: Callable[[str, int], Executor] | None = None


@dataclass
class RenderInfo:
    """A finished render known to the client: from this run or from the cache (``reused``)."""

    key: str
    outcome: str
    message: str = ""
    install_command: str = ""
    meta: dict[str, Any] = field(default_factory=dict)
    reused: bool = False
    timed_out: bool = False

    @property
    def dir(self) -> Path:
        return Path(self.meta["dir"])


@dataclass
class _Cell:
    scene: Scene
    renderer: str
    ref: RenderInfo | None = None
    test: RenderInfo | None = None
    pair: dict[str, Any] | None = None
    thresholds: dict[str, float] | None = None
    diag_terms: dict[str, dict[str, Any] | None] = field(default_factory=dict)
    diag_errors: dict[str, str] = field(default_factory=dict)
    diag_expected: int = 0
    done: bool = False
    #: the parts still running before the record is final ("diagnosis", "emulation")
    pending: set[str] = field(default_factory=set)
    verdict: Any = None
    failing_terms: list[str] | None = None
    emulation: Any = None


def scale_scene(scene: Scene, factor: float) -> Scene:
    """The scene with its image size multiplied by ``factor`` (each side at least 1 pixel)."""
    if factor == 1.0:
        return scene
    return scene.with_camera(width=max(1, round(scene.camera.width * factor)),
                             height=max(1, round(scene.camera.height * factor)))


class Suite:
    """One ``rtbench compare`` run. ``progress(event, **info)`` is told about every finished record."""

    def __init__(self, options: SuiteOptions, progress: Callable[..., None] | None = None):
        self.o = options
        self.outdir = Path(options.outdir)
        self.cache = Cache(self.outdir / ".cache")
        self.progress = progress or (lambda *a, **k: None)
        cpus = os.cpu_count() or 1
        self.render_threads = max(1, cpus // max(1, options.jobs))
        from harness import engines

        #: the lecture truth (the reference tracer): every engine image is compared with its image
        self.truth = engines.lecture_truth()
        self.renderers = [self.truth] + [r for r in options.renderers if r != self.truth]
        self.doc = res.new_document(res.provenance(options.command, options.jobs, self.render_threads,
                                                   options.executor), self.renderers)
        self.settings = {"precision": "float64", "samples": None, "max_depth": None, "spp": None, "seed": 0,
                         "threads": self.render_threads, "timeout_s": float(options.timeout_s), "options": {}}
        self.renders: dict[str, RenderInfo] = {}
        self.waiters: dict[str, list[Callable[[RenderInfo], None]]] = {}
        self.jobs: dict[str, CellJob] = {}
        self.forced: set[str] = set()
        self.scheduler: Scheduler | None = None
        self.cells: list[_Cell] = []
        self.records_expected = 0
        self.t0 = time.perf_counter()
        self.stats = {"rendered": 0, "reused": 0, "metrics_computed": 0, "metrics_reused": 0}
        self.reference_compiled = False

    # -- scenes -------------------------------------------------------------------------------------------
    def load(self, files: list[Path]) -> list[Scene]:
        scenes: list[Scene] = []
        seen: dict[str, Path] = {}
        for f in files:
            try:
                scene = scale_scene(load_scene(f), self.o.size_scale)
                if scene.name in seen:
                    raise SceneError([FieldError(str(f), "scene.name", f"duplicate scene name {scene.name!r} "
                                                                        f"(also in {seen[scene.name]})")])
            except SceneError as exc:
                self._scene_error(f, exc)
                continue
            seen[scene.name] = f
            scenes.append(scene)
            raw = f.read_bytes()
            import hashlib

            from harness.geometry_info import geometry_summary

            self.doc["scenes"][scene.name] = {
                "file": str(f), "hash": scene.content_hash(), "file_sha256": hashlib.sha256(raw).hexdigest(),
                "description": scene.description, "width": scene.camera.width, "height": scene.camera.height,
                "samples": scene.camera.samples, "size_scale": self.o.size_scale,
                "geometry": geometry_summary(scene), "acceleration": None}
        return scenes

    def _scene_error(self, f: Path, exc: SceneError) -> None:
        errs = [{"file": e.file, "field": e.field, "message": e.message} for e in exc.errors]
        self.doc["scene_errors"].extend(errs)
        name = f.stem
        if name in self.doc["scenes"]:
            name = f"{name} ({f})"
        self.doc["scenes"][name] = {"file": str(f), "hash": None, "file_sha256": None, "description": "",
                                    "width": None, "height": None, "error": str(exc)}
        for r in self.renderers:
            self.doc["records"].append(self._base_record(name, r, "error", f"invalid scene file: {exc}"))
        self.progress("scene-error", file=str(f), message=str(exc))

    # -- render requests ----------------------------------------------------------------------------------
    def settings_for(self, renderer: str, options: dict[str, Any] | None = None) -> dict[str, Any]:
        """The RenderSettings (as a dict) of ``renderer``'s renders in this run (``options`` added to its
        render options: the emulated reference's ``emulate``)."""
        return {**self.settings, "options": {**self.o.render_options.get(renderer, {}), **(options or {})}}

    def _job(self, scene: Scene, renderer: str, repeat: int, options: dict[str, Any] | None = None) -> CellJob:
        settings = self.settings_for(renderer, options)
        key = render_key(scene.content_hash(), renderer, settings, repeat)
        return CellJob(key=key, scene_toml=scene.to_toml(), scene_label=str(scene.source or scene.name),
                       renderer=renderer, settings=settings, repeat=repeat,
                       adapter=self.o.adapters.get(renderer), meshes=cell_meshes(scene), origin=dict(scene.origin))

    def request(self, scene: Scene, renderer: str, callback: Callable[[RenderInfo], None],
                repeat: int | None = None, options: dict[str, Any] | None = None) -> str:
        """Get a render (from this run, the cache, or a new job); ``repeat`` defaults to ``--repeat``
        (diagnosis variants and emulated references use 1: only their image matters)."""
        job = self._job(scene, renderer, self.o.repeat if repeat is None else repeat, options)
        key = job.key
        if key in self.renders:
            callback(self.renders[key])
            return key
        if key in self.waiters:
            self.waiters[key].append(callback)
            return key
        if not self.o.force or key in self.forced:
            meta = self.cache.load_render(key)
            if meta is not None:
                info = RenderInfo(key=key, outcome="ok", meta=meta, reused=True)
                self.renders[key] = info
                self.stats["reused"] += 1
                callback(info)
                return key
        self.forced.add(key)
        self.waiters[key] = [callback]
        self.jobs[key] = job
        self._send(job)
        return key

    def _finished(self, result: CellResult) -> None:
        key = result.key
        if key in self.renders:  # a cell delivered twice (e.g. a retried task): count and store it once
            return
        if result.outcome == "ok":
            meta = {"scene_label": self.jobs[key].scene_label, "renderer": result.renderer,
                    "timing": result.timing, "engine": result.engine, "deviations": result.deviations,
                    "rays": result.rays, "extra": result.extra, "host": result.host, "log": result.log,
                    "settings": self.jobs[key].settings, "repeat": self.jobs[key].repeat,
                    "worker": result.worker}
            from harness.metrics import nonfinite

            count, first = nonfinite(result.image)
            meta["nonfinite"] = {"pixels": count, "first": list(first) if first else None}
            meta = self.cache.store_render(key, result.image, meta, result.engine_inputs)
            info = RenderInfo(key=key, outcome="ok", meta=meta)
            self.stats["rendered"] += 1
        else:
            info = RenderInfo(key=key, outcome=result.outcome, message=result.message,
                              install_command=result.install_command, timed_out=result.timed_out,
                              meta={"host": result.host, "engine": result.engine, "log": result.log,
                                    "worker": result.worker})
        self.renders[key] = info
        for cb in self.waiters.pop(key, []):
            cb(info)

    # -- the scheduler ------------------------------------------------------------------------------------
    def _send(self, job: CellJob) -> None:
        """Queue a render on the run's scheduler (:mod:`harness.run.scheduler`: dead workers, the watchdog and
        worker notices are handled there); the lecture truth's renders go first."""
        if self.scheduler is None:
            from harness.run.scheduler import Scheduler

            self.scheduler = Scheduler(self.o.executor, self.o.jobs, factory=self.o.executor_factory,
                                       progress=self.progress)
        if job.renderer == self.truth:
            self._compile_reference(job)
        self.scheduler.submit(job, self._finished, priority=0 if job.renderer == self.truth else 1)

    def _compile_reference(self, job: CellJob) -> None:
        """Compile (or load) the reference kernels once, here, before the first reference render is sent to a
        local pool of several workers: otherwise every worker compiles the same kernels side by side on a cold
        numba cache (~10 s each per precision), and the run shows no progress meanwhile. The ``compile``
        progress events say what is compiling and for how long. Not with one worker (it compiles once anyway
        and its notices reach the progress through the scheduler; loading the kernels here too would cost
        ~1.5 s a run), not for Dask (remote workers have their own caches), not for a test's substitute
        reference adapter."""
        if self.o.executor != "local" or self.o.jobs < 2 or job.adapter or self.reference_compiled:
            return  # one local worker compiles once anyway (and its notices come through the scheduler)
        self.reference_compiled = True
        from harness import engines
        from harness.engines.base import EngineUnavailable

        adapter = engines.get_adapter(job.renderer)
        if not hasattr(adapter, "warm_up"):
            return
        try:
            adapter.warm_up(str(job.settings.get("precision") or "float64"),
                            notify=lambda message: self.progress("compile", message=message))
        except EngineUnavailable:
            return  # the reference cells report the missing engine themselves

    # -- pairs and records --------------------------------------------------------------------------------
    def _pair(self, ref: RenderInfo, test: RenderInfo, c: _Cell) -> dict[str, Any]:
        """Metrics of ``test`` against ``ref`` (cached), plus the pair's cache dir."""
        from harness.metrics import METRICS_VERSION

        thr = float((c.thresholds or {}).get("pixel_threshold", pixel_threshold_for(c.renderer)))
        key = pair_key(ref.key, test.key, METRICS_VERSION, thr)
        cached = None if (self.o.force and key not in self.forced) else self.cache.load_pair(key)
        if cached is not None:
            self.stats["metrics_reused"] += 1
            cached["reused"] = True
            return cached
        self.forced.add(key)
        from harness.images import read_image, write_png8
        from harness.metrics import compute_metrics, error_maps

        r = read_image(ref.dir / "image.exr")
        t = read_image(test.dir / "image.exr")
        metrics, fmap = compute_metrics(r, t, pixel_threshold=thr)
        flip8, diff8, _delta, k = error_maps(r, t, fmap)
        data = {"metrics": metrics.to_json(), "diff_scale": k}
        # The linear |Δ| is not kept as an EXR: both EXRs are beside it, and the suite's report stays ≤ 25 MB.
        maps = {"flip.png": lambda p: write_png8(p, flip8), "diff.png": lambda p: write_png8(p, diff8)}
        self.stats["metrics_computed"] += 1
        out = self.cache.store_pair(key, data, maps)
        out["reused"] = False
        return out

    def _base_record(self, scene: str, renderer: str, status: str, reason: str) -> dict[str, Any]:
        return {"scene": scene, "renderer": renderer, "status": status, "reason": reason, "metrics": None,
                "thresholds": None, "timing": None, "rays": None, "deviations": [], "matched_deviations": [],
                "noise": None, "noise_vs_error": None, "diagnosis": None, "diagnosis_summary": None,
                "images": {"exr": None, "png": None, "flip_map": None, "diff_map": None, "diff_scale": None},
                "engine_inputs": {}, "engine": {"version": None, "variant": None}, "host": None,
                "worker": None, "worst_pixel": None, "reproduce": None, "emulation": None,
                "probable_causes": [], "ray_check": None,
                "settings": {**self.settings_for(renderer), "repeat": self.o.repeat},
                "cache": {"key": None, "reused": False}}

    def _render_fields(self, rec: dict[str, Any], info: RenderInfo) -> None:
        """Copy a render's files into the output dir and fill the record's render fields."""
        scene, renderer = rec["scene"], rec["renderer"]
        rec["cache"] = {"key": info.key, "reused": info.reused}
        rec["host"] = info.meta.get("host")
        rec["worker"] = info.meta.get("worker") or None
        eng = info.meta.get("engine") or {}
        rec["engine"] = {"version": eng.get("version"), "variant": eng.get("variant")}
        if eng:
            self.doc["provenance"]["engines"].setdefault(renderer, eng)
        elif info.outcome == "skipped":
            self.doc["provenance"]["engines"].setdefault(renderer, {
                "name": renderer, "available": False, "version": "", "variant": "", "reason": info.message,
                "install_command": info.install_command, "details": {}})
        if rec["host"] and rec["host"] not in self.doc["provenance"]["hosts"]:
            self.doc["provenance"]["hosts"].append(rec["host"])
        if info.outcome != "ok":
            return
        meta = info.meta
        rec["timing"] = meta.get("timing")
        rec["rays"] = meta.get("rays")
        rec["deviations"] = meta.get("deviations") or []
        noise = (meta.get("extra") or {}).get("noise")
        rec["noise"] = noise
        rel = Path("images") / scene
        for name, src in (("exr", "image.exr"), ("png", "image.png")):
            dst = rel / f"{renderer}{Path(src).suffix}"
            copy_atomic(info.dir / src, self.outdir / dst)
            rec["images"][name] = str(dst)
        for fname in meta.get("engine_inputs") or []:
            dst = Path("inputs") / scene / renderer / fname
            copy_atomic(info.dir / "inputs" / fname, self.outdir / dst)
            rec["engine_inputs"][fname] = str(dst)

    def _emit(self, rec: dict[str, Any]) -> None:
        self.doc["records"].append(rec)
        self.write()
        self.progress("record", record=rec)

    def write(self, complete: bool = False) -> None:
        suite = self.doc["suite"]
        suite["wall_s"] = time.perf_counter() - self.t0
        suite["complete"] = complete
        suite["stats"] = dict(self.stats)
        if complete:
            from datetime import UTC, datetime

            suite["finished"] = datetime.now(UTC).isoformat(timespec="seconds")
        res.write_results(self.outdir, self.doc, pretty=complete)

    def _start_scene(self, scene: Scene) -> None:
        from harness.thresholds import thresholds_for

        ref_cell = _Cell(scene, self.truth)
        self.cells.append(ref_cell)
        self.records_expected += len(self.renderers)
        engine_cells = [_Cell(scene, r, thresholds=thresholds_for(r, scene.thresholds))
                        for r in self.renderers if r != self.truth]
        self.cells.extend(engine_cells)

        def on_ref(info: RenderInfo) -> None:
            rec = self._base_record(scene.name, self.truth, res.REFERENCE_STATUS, res.REFERENCE_STATUS)
            if info.outcome != "ok":
                rec["status"] = "error" if info.outcome == "error" else "skipped"
                rec["reason"] = f"reference render failed: {info.message}"
            else:
                self._check_reference_image(rec, info)
                from harness.geometry_info import acceleration_info

                if scene.name in self.doc["scenes"]:  # the path the reference's own render took
                    self.doc["scenes"][scene.name]["acceleration"] = acceleration_info(info.meta.get("extra"))
            self._render_fields(rec, info)
            self._emit(rec)
            for c in engine_cells:
                c.ref = info
                self._maybe_compare(c)

        self.request(scene, self.truth, on_ref)
        for c in engine_cells:
            def on_test(info: RenderInfo, c: _Cell = c) -> None:
                c.test = info
                self._maybe_compare(c)

            self.request(scene, c.renderer, on_test)

    def _check_reference_image(self, rec: dict[str, Any], info: RenderInfo) -> None:
        """The reference row is ``reference`` (not judged) unless its own image has a non-finite pixel: then
        it is ``fail`` with the count and the first pixel (no comparison against it can be trusted)."""
        known = info.meta.get("nonfinite")
        if isinstance(known, dict):  # counted when the render was stored (a warm run reads no image)
            count, first = int(known.get("pixels") or 0), known.get("first")
        else:  # a render cached before the count was stored
            from harness.images import read_image
            from harness.metrics import nonfinite

            count, first = nonfinite(read_image(info.dir / "image.exr"))
        if count:
            rec["status"] = "fail"
            rec["reason"] = (f"the reference image has {count} non-finite pixel{'s' if count != 1 else ''} "
                             f"(NaN or ±inf), first at pixel ({first[0]}, {first[1]})")  # type: ignore[index]
            rec["worst_pixel"] = list(first)  # type: ignore[arg-type]
            rec["reproduce"] = self._reproduce(rec["scene"], self.truth)

    def _reproduce(self, scene: str, renderer: str) -> str | None:
        """The command that re-renders exactly this cell (:mod:`harness.reproduce`), or None when the run used
        a setting no ``rtbench compare`` option expresses."""
        from harness.reproduce import reproduce_command

        info = self.doc["scenes"].get(scene) or {}
        try:
            return reproduce_command(str(info.get("file") or scene), renderer, size_scale=self.o.size_scale,
                                     timeout_s=self.o.timeout_s, adapters=self.o.adapters,
                                     settings=self.settings_for(renderer))
        except ValueError:
            return None

    def _maybe_compare(self, c: _Cell) -> None:
        if c.ref is None or c.test is None or c.done:
            return
        from harness.thresholds import classify, evaluate

        rec = self._base_record(c.scene.name, c.renderer, "error", "")
        self._render_fields(rec, c.test)
        rec["thresholds"] = c.thresholds
        if c.test.outcome == "skipped":
            rec["status"] = "skipped"
            rec["reason"] = c.test.message + (f" (install: {c.test.install_command})"
                                              if c.test.install_command else "")
            return self._finish(c, rec)
        if c.test.outcome != "ok":
            rec["reason"] = c.test.message or "render failed"
            return self._finish(c, rec)
        if c.ref.outcome != "ok":
            rec["reason"] = f"no reference image: {c.ref.message}"
            return self._finish(c, rec)
        c.pair = self._pair(c.ref, c.test, c)
        metrics = c.pair["metrics"]
        rec["metrics"] = metrics
        rec["noise_vs_error"] = noise_vs_error(metrics, rec["noise"])
        rec["cache"]["metrics_reused"] = c.pair["reused"]
        self._pair_files(rec, c.pair)
        verdict = evaluate(metrics, c.thresholds)
        rec["ray_check"] = self._check_rays(verdict, c.test, c.ref)
        c.verdict = verdict
        prelim = classify(verdict, rec["deviations"], None)
        rec["status"], rec["reason"], rec["matched_deviations"] = (prelim.status, prelim.reason,
                                                                   prelim.matched_deviations)
        c.done = True
        from harness.emulation import emulation_edits

        edits = emulation_edits(rec["deviations"])
        emulate = bool(verdict.gated and verdict.failing and not verdict.broken and edits)
        diagnose = self.o.diagnose_all or prelim.status not in ("pass", "measured")
        c.pending = ({"emulation"} if emulate else set()) | ({"diagnosis"} if diagnose else set())
        if not c.pending:
            return self._finish(c, rec)
        if emulate:
            self._start_emulation(c, rec, edits)
        if diagnose:
            self._start_diagnosis(c, rec, verdict)

    def _check_rays(self, verdict: Any, test: RenderInfo, ref: RenderInfo) -> dict[str, Any] | None:
        """Gate the ray counts of an engine that counts by the reference's rules (its render's
        ``extra["ray_rules"] == "reference"``: Mitsuba lecture mode) on ``verdict``; the record's ``ray_check``
        (None for an engine whose counts follow its own rules: POV-Ray's stay information)."""
        from harness.thresholds import RAYS, check_rays

        if (test.meta.get("extra") or {}).get("ray_rules") != res.RAY_RULES_REFERENCE:
            return None
        check_rays(verdict, test.meta.get("rays"), ref.meta.get("rays"))
        return {"rules": res.RAY_RULES_REFERENCE, "reference": ref.meta.get("rays"), "status":
                "fail" if RAYS in verdict.failing else "pass"}

    # -- emulation ----------------------------------------------------------------------------------------
    def _start_emulation(self, c: _Cell, rec: dict[str, Any], edits: list[dict[str, Any]]) -> None:
        """Render the reference with every declared emulation of the cell switched on together and judge the
        engine against it (:mod:`harness.emulation`, :func:`harness.thresholds.classify`)."""
        from harness.emulation import OPTION, emulated_features

        features = emulated_features(rec["deviations"])

        def on_render(info: RenderInfo) -> None:
            from harness.thresholds import EmulationCheck, evaluate

            block: dict[str, Any] = {"deviations": features, "edits": edits, "status": "error", "reason": "",
                                     "metrics": None, "images": {}, "psnr": None,
                                     "psnr_lecture": (rec["metrics"] or {}).get("psnr")}
            if info.outcome != "ok":
                block["reason"] = f"emulated reference render failed: {info.message}"
                c.emulation = EmulationCheck(features, None, error=info.message or "render failed")
            else:
                pair = self._pair(info, c.test, c)  # type: ignore[arg-type]
                m = pair["metrics"]
                v = evaluate(m, c.thresholds)
                ray_check = self._check_rays(v, c.test, info)  # type: ignore[arg-type]
                rel = Path("images") / rec["scene"]
                for name, src in (("exr", "image.exr"), ("png", "image.png")):
                    dst = rel / f"{rec['renderer']}.emulated-reference{Path(src).suffix}"
                    copy_atomic(info.dir / src, self.outdir / dst)
                    block["images"][name] = str(dst)
                psnr = m.get("psnr")
                if psnr is None and m.get("identical"):
                    psnr = math.inf
                block.update(status=v.level, reason="; ".join(v.notes) or "within thresholds", metrics=m,
                             psnr=psnr, ray_check=ray_check)
                c.emulation = EmulationCheck(features, v, psnr=psnr, image=block["images"]["exr"])
            rec["emulation"] = block
            self._part_done(c, rec, "emulation")

        self.request(c.scene, self.truth, on_render, repeat=1, options={OPTION: edits})

    def _part_done(self, c: _Cell, rec: dict[str, Any], part: str) -> None:
        """One of the cell's parts (diagnosis, emulation) finished; the last one classifies and emits."""
        c.pending.discard(part)
        if c.pending:
            return
        from harness.emulation import unemulated_causes
        from harness.thresholds import classify

        verdict = c.verdict
        if verdict.failing:
            psnr = (rec["metrics"] or {}).get("psnr")
            if psnr is None and (rec["metrics"] or {}).get("identical"):
                psnr = math.inf
            cl = classify(verdict, rec["deviations"], c.failing_terms, c.emulation, lecture_psnr=psnr)
            rec["status"], rec["reason"] = cl.status, cl.reason
            rec["matched_deviations"] = cl.matched_deviations
            if cl.status == "fail":
                rec["probable_causes"] = unemulated_causes(rec["deviations"])
        self._finish(c, rec)

    def _pair_files(self, rec: dict[str, Any], pair: dict[str, Any]) -> None:
        rel = Path("images") / rec["scene"]
        d = Path(pair["dir"])
        for field_name, src, suffix in (("flip_map", "flip.png", ".flip.png"),
                                        ("diff_map", "diff.png", ".diff.png")):
            dst = rel / f"{rec['renderer']}{suffix}"
            copy_atomic(d / src, self.outdir / dst)
            rec["images"][field_name] = str(dst)
        rec["images"]["diff_scale"] = pair.get("diff_scale")

    def _finish(self, c: _Cell, rec: dict[str, Any]) -> None:
        from harness.reproduce import worst_pixel

        c.done = True
        rec["worst_pixel"] = worst_pixel(rec["metrics"])
        rec["reproduce"] = self._reproduce(rec["scene"], rec["renderer"])
        self._emit(rec)

    # -- diagnosis ----------------------------------------------------------------------------------------
    def _start_diagnosis(self, c: _Cell, rec: dict[str, Any], verdict: Any) -> None:
        from harness.diagnose import variant_scenes

        try:
            variants = variant_scenes(c.scene)
        except SceneError as exc:  # a variant the validator rejects: say so (the status does not need it)
            rec["diagnosis_summary"] = f"diagnosis impossible: {exc}"
            return self._part_done(c, rec, "diagnosis")
        if not variants:
            rec["diagnosis"] = []
            rec["diagnosis_summary"] = "no term variants (the scene exercises none)"
            return self._part_done(c, rec, "diagnosis")
        c.diag_expected = len(variants)
        self.progress("diagnosis", scene=c.scene.name, renderer=c.renderer, terms=list(variants))
        for term, vscene in variants.items():
            slot: dict[str, RenderInfo] = {}

            def on_render(info: RenderInfo, which: str, term: str = term, slot: dict = slot) -> None:
                slot[which] = info
                if len(slot) < 2:
                    return
                ref, test = slot["ref"], slot["test"]
                if ref.outcome == "ok" and test.outcome == "ok":
                    c.diag_terms[term] = self._pair(ref, test, c)["metrics"]
                else:
                    bad = ref if ref.outcome != "ok" else test
                    c.diag_terms[term] = None
                    c.diag_errors[term] = bad.message
                if len(c.diag_terms) == c.diag_expected:
                    self._finish_diagnosis(c, rec, verdict)

            self.request(vscene, self.truth, lambda i, f=on_render: f(i, "ref"), repeat=1)
            self.request(vscene, c.renderer, lambda i, f=on_render: f(i, "test"), repeat=1)

    def _finish_diagnosis(self, c: _Cell, rec: dict[str, Any], verdict: Any) -> None:
        from harness.diagnose import summarize

        entries, failing, summary = summarize(c.diag_terms, c.thresholds, c.diag_errors)
        rec["diagnosis"] = entries
        rec["diagnosis_summary"] = summary
        c.failing_terms = failing
        self._part_done(c, rec, "diagnosis")

    # -- the run ------------------------------------------------------------------------------------------
    def run(self, files: list[Path]) -> dict[str, Any]:
        """Run the suite over scene files; returns the results document (also written to ``outdir``)."""
        self.outdir.mkdir(parents=True, exist_ok=True)
        self.cache.sweep_temporaries()
        scenes = self.load(files)
        self.records_expected = len(self.doc["records"])
        self.progress("start", total=len(self.doc["records"]) + len(scenes) * len(self.renderers))
        self.write()
        try:
            for scene in scenes:
                self._start_scene(scene)
            if self.scheduler is not None:
                self.scheduler.run()
        finally:
            if self.scheduler is not None:
                self.scheduler.close()
                self.scheduler = None
        self.write(complete=True)
        return self.doc


def noise_vs_error(metrics: dict[str, Any], noise: dict[str, Any] | None) -> dict[str, Any] | None:
    """Split a Monte Carlo engine's error into noise and bias: with per-pixel noise σ (``noise["sigma"]``,
    from two independent seeds) and ``RMSE² ≈ bias² + σ²``: ``bias_rmse = sqrt(max(0, RMSE² − σ²))`` and
    ``noise_share = σ² / RMSE²``. None when the engine reports no σ."""
    sigma = (noise or {}).get("sigma")
    rmse_v = metrics.get("rmse")
    if not isinstance(sigma, int | float) or not isinstance(rmse_v, int | float):
        return None
    share = (sigma * sigma) / (rmse_v * rmse_v) if rmse_v > 0 else None
    return {"sigma": float(sigma), "rmse": float(rmse_v),
            "bias_rmse": math.sqrt(max(0.0, rmse_v * rmse_v - sigma * sigma)), "noise_share": share}


def pixel_threshold_for(renderer: str) -> float:
    """The ``pixel_threshold`` of ``fail_fraction`` for a renderer (its default thresholds, else 0.01)."""
    from harness import engines
    from harness.thresholds import DEFAULT_PIXEL_THRESHOLD

    return engines.thresholds(renderer).get("pixel_threshold", DEFAULT_PIXEL_THRESHOLD)


def exit_code(doc: dict[str, Any]) -> int:
    """2 when a scene file was invalid (bad input wins: the rest of the suite still ran), else 1 when any
    record is ``fail`` or ``error``, else 0."""
    if doc.get("scene_errors"):
        return 2
    return 1 if any(r["status"] in res.FAILING_STATUSES for r in doc["records"]) else 0


__all__ = ["CellJob", "CellResult", "Suite", "SuiteOptions", "cell_meshes", "exit_code",
           "render_cell", "scale_scene", "scene_from_dict", "stats", "summarize_timing"]
