"""Run the stability cases over engines and variants; write ``stability.json`` (atomically) and the scene files.

Variants: every engine runs its default configuration; the reference tracer runs the full cross product
precision {float64, float32} × quadratic {robust, textbook} × offset {scale-aware, fixed} (8 variants; the quick
mode runs the two robust/scale-aware precisions plus float32-textbook and float64-fixed). Each case of a variant
is a cell (:func:`variant_jobs`: ``RenderSettings(precision=…, threads=1, timeout_s=RENDER_TIMEOUT_S,
options={"quadratic": …, "offset": …})``, one render), the same cell type compare and sweep render.

The cells go to the one scheduler (:class:`harness.run.scheduler.Scheduler`, on the executor of
:func:`harness.executors.make_executor` or one given) as one task per (engine, variant), so a worker
compiles/JITs once and renders its cases in order; a worker that dies is handled there as in compare and sweep
(its variant's cells are re-sent one at a time, so only the case that kills the worker is an ``error``).
Analytic expectations are computed in the client while the workers render. Each finished render is kept in
``OUT/.cache`` (compare's render cache, :func:`variant_jobs` keys it the same way) as soon as its task returns,
so an interrupted run loses at most the variants in flight, and a rerun renders only what is missing
(``provenance.cache``: rendered and reused counts; ``force`` renders everything again).

``stability.json`` (schema ``rtbench.stability`` v1)::

    {"schema", "schema_version", "provenance": {date, rtbench_version, rtbench_commit, command, quick, python,
       platform, cpu, elapsed_s, cache: {rendered, reused}}, "engines": {name: EngineInfo dict},
       "variants": [{engine, variant, precision, quadratic, offset}], "cases": [Case.to_dict()],
       "scenes": {case_id: relative path of its TOML file},
     "results": [{case, family, param, engine, variant, status: pass|fail|error|skipped, error, metrics,
       summary, reason, render_s, wall_s, image, mechanism: {name, figure, evidence} | null}],
     "degenerate": [{case, what, status, expected_field, fields, message}],
     "envelope": [see harness.stability.envelope], "mechanisms": [see harness.stability.mechanisms]}
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from harness.stability import SCHEMA, SCHEMA_VERSION
from harness.stability import cases as C
from harness.stability.envelope import envelopes
from harness.stability.generators import write_scene
from harness.stability.mechanisms import attach_mechanisms


def default_renderers() -> list[str]:
    """The engines ``rtbench stability`` runs without ``--renderers`` (their spec's ``stability.default``)."""
    from harness import engines

    return [n for n, sp in engines.specs().items() if sp.stability.default]

RENDER_TIMEOUT_S = 120.0


@dataclass(frozen=True)
class Variant:
    """One configuration of one engine. ``name`` is ``"default"`` for engines without variants."""

    engine: str
    name: str = "default"
    precision: str = "float64"
    quadratic: str | None = None
    offset: str | None = None

    @property
    def options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {}
        if self.quadratic:
            opts["quadratic"] = self.quadratic
        if self.offset:
            opts["offset"] = self.offset
        return opts

    def to_dict(self) -> dict[str, Any]:
        return {
            "engine": self.engine,
            "variant": self.name,
            "precision": self.precision,
            "quadratic": self.quadratic,
            "offset": self.offset,
        }


def grid_variants(engine: str, quick: bool = False) -> list[Variant]:
    """The variants of an engine with a variant grid (the reference tracer's render options precision ×
    quadratic form × offset strategy; the default float64/robust/scale-aware first)."""
    combos = [
        (p, q, o) for p in ("float64", "float32") for q in ("robust", "textbook") for o in ("scale-aware", "fixed")
    ]
    if quick:
        combos = [
            ("float64", "robust", "scale-aware"),
            ("float32", "robust", "scale-aware"),
            ("float32", "textbook", "scale-aware"),
            ("float64", "robust", "fixed"),
        ]
    return [Variant(engine, f"{p}/{q}/{o}", p, q, o) for p, q, o in combos]


def reference_variants(quick: bool = False) -> list[Variant]:
    """The lecture truth's variants (:func:`grid_variants`)."""
    from harness import engines

    return grid_variants(engines.lecture_truth(), quick)


#: The lecture truth's default variant: its failures fail ``rtbench stability``.
TRUTH_DEFAULT_VARIANT = "float64/robust/scale-aware"


def _has_grid(engine: str) -> bool:
    from harness import engines

    s = engines.find(engine)
    return bool(s and s.stability.variant_grid)


def native_precision(engine: str, info: dict[str, Any]) -> str:
    """The working precision of an engine's default configuration: its ``native_precision`` hook (Mitsuba:
    float32 unless the variant's name says ``double``), else float64 (POV-Ray computes in double)."""
    from harness import engines

    fn = engines.hook(engine, "native_precision")
    return fn(info) if fn is not None else "float64"


def variants_for(renderers: Sequence[str], quick: bool = False) -> list[Variant]:
    out: list[Variant] = []
    for r in renderers:
        out.extend(grid_variants(r, quick) if _has_grid(r) else [Variant(r)])
    return out


# ---------------------------------------------------------------------------------------------------------
# The cells (rendered by harness.run.cell.render_cell, sent by harness.run.scheduler)


def variant_jobs(v: Variant, items: list[tuple[str, Any]], adapter: str | None = None) -> list[Any]:
    """One :class:`~harness.run.cell.CellJob` per case [(case_id, Scene)] for variant ``v`` (one render each,
    one thread, :data:`RENDER_TIMEOUT_S`; ``adapter`` = ``"module:Class"`` overrides the registry's), keyed as
    compare keys its renders (:func:`harness.cache.render_key`: scene content, engine, settings, its
    fingerprint — and the adapter override); the scheduler sends a variant's cells as one task, in order."""
    from harness.cache import render_key
    from harness.run.cell import CellJob

    settings = {"precision": v.precision, "threads": 1, "timeout_s": RENDER_TIMEOUT_S, "options": v.options}
    keyed = {**settings, "adapter": adapter} if adapter else settings
    return [CellJob(key=render_key(scene.content_hash(), v.engine, keyed, 1), scene_toml=scene.to_toml(),
                    scene_label=f"<{cid}>", renderer=v.engine, settings=settings, repeat=1, adapter=adapter)
            for cid, scene in items]


def case_render(r: Any) -> dict[str, Any]:
    """A case's render from its :class:`~harness.run.cell.CellResult`: ``{"image": (H, W, 3) float32 | None,
    "status": "ok"|"error"|"skipped", "reason", "render_s", "wall_s"}``. The reason of a failed render names
    the exception (``RenderError: …``), at most 500 characters; a skipped one adds its install command."""
    if r.outcome == "ok":
        return _ok(r.image, r.timing)
    if r.outcome == "skipped":
        reason = r.message + (f" (install: {r.install_command})" if r.install_command else "")
    else:
        kind = r.error_type
        reason = r.message if not kind or r.message.startswith(f"{kind}: ") else f"{kind}: {r.message}"
        reason = reason[:500]
    return {"image": None, "status": r.outcome, "reason": reason, "render_s": None, "wall_s": None}


def cached_render(meta: Mapping[str, Any]) -> dict[str, Any]:
    """A case's render from its cache entry (:meth:`harness.cache.Cache.load_render`), as :func:`case_render`."""
    from harness.images import read_image

    return _ok(read_image(Path(meta["dir"]) / "image.exr"), meta.get("timing"))


def _ok(image: Any, timing: Mapping[str, Any] | None) -> dict[str, Any]:
    def median(name: str) -> float | None:
        return ((timing or {}).get(name) or {}).get("median")

    return {"image": image, "status": "ok", "reason": "", "render_s": median("render_s"), "wall_s": median("wall_s")}


# ---------------------------------------------------------------------------------------------------------
# The client side


def probe_engines(renderers: Sequence[str], adapters: Mapping[str, str] | None = None) -> dict[str, dict[str, Any]]:
    """EngineInfo dicts per renderer (an adapter that cannot even be imported is reported unavailable);
    ``adapters``: renderer → ``"module:Class"`` overriding the registry's."""
    from harness.engines import get_adapter
    from harness.run.cell import load_adapter

    out: dict[str, dict[str, Any]] = {}
    for r in renderers:
        try:
            override = (adapters or {}).get(r)
            out[r] = (load_adapter(r, override) if override else get_adapter(r)).probe().to_dict()
        except Exception as exc:  # noqa: BLE001 - a probe failure is reported, not fatal
            out[r] = {
                "name": r,
                "available": False,
                "version": "",
                "variant": "",
                "reason": f"{type(exc).__name__}: {exc}",
                "install_command": "",
                "details": {},
            }
    return out


def atomic_write_json(path: Path, data: Any, allow_nan: bool = False) -> None:
    """Write JSON to ``path`` via a temporary file in the same directory and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=1, allow_nan=allow_nan, default=_json_default)
            f.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _json_default(x: Any) -> Any:
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def _finite(x: Any) -> Any:
    """JSON has no inf/NaN: non-finite floats become strings ("inf", "nan")."""
    if isinstance(x, float | np.floating) and not np.isfinite(x):
        return "nan" if np.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-." else "-" for ch in text)


def run_stability(
    output: Path,
    renderers: Sequence[str] | None = None,
    quick: bool = False,
    jobs: int = 1,
    executor: str | Executor = "local",
    command: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
    write_images: bool = True,
    variants: Sequence[Variant] | None = None,
    adapters: Mapping[str, str] | None = None,
    force: bool = False,
) -> dict[str, Any]:
    """Run the suite and write ``output/stability.json`` (+ ``output/stability/scenes/*.toml`` and PNGs).

    ``executor``: a spec for :func:`harness.executors.make_executor` or an Executor instance (tests pass a
    synchronous one); ``variants`` overrides the variants of ``renderers``; ``adapters`` (renderer →
    ``"module:Class"``) overrides the registry's adapters, as compare's and sweep's do. Every finished render is
    kept in ``output/.cache`` (compare's cache) the moment it arrives and reused by the next run (``force``:
    render again). Returns the document."""
    t_start = time.perf_counter()
    say = progress or (lambda _msg: None)
    output = Path(output)
    scenes_dir = output / "stability" / "scenes"
    cases = C.select(quick)
    by_id = {c.id: c for c in cases}
    scenes = {c.id: c.build() for c in cases}
    scene_files = {cid: os.path.relpath(write_scene(s, scenes_dir), output) for cid, s in scenes.items()}

    renderers = default_renderers() if renderers is None else list(renderers)
    variants = list(variants) if variants is not None else variants_for(renderers, quick)
    engines = probe_engines(list(dict.fromkeys([*renderers, *(v.engine for v in variants)])), adapters)
    variants = [
        v if _has_grid(v.engine) else replace(v, precision=native_precision(v.engine, engines[v.engine]))
        for v in variants
    ]
    results: list[dict[str, Any]] = []
    from harness.run.scheduler import Scheduler, describe, phase

    def on_event(event: str, **info: Any) -> None:
        line = describe(event, info) or phase(event, info)
        if line:
            say(line)

    rendered: dict[Variant, dict[str, dict[str, Any]]] = {}
    from harness.cache import Cache

    cache = Cache(output / ".cache")
    counts = {"rendered": 0, "reused": 0}

    def finished(r: Any, got: dict[str, dict[str, Any]], case_of: dict[str, str]) -> None:
        if r.outcome == "ok":  # kept at once: an interrupted run loses no finished case
            cache.store_render(r.key, r.image, {"scene_label": case_of[r.key], "renderer": r.renderer,
                                                "timing": r.timing, "engine": r.engine, "host": r.host,
                                                "worker": r.worker, "repeat": 1}, {})
            counts["rendered"] += 1
        got[case_of[r.key]] = case_render(r)

    with Scheduler(executor, jobs, progress=on_event) as scheduler:
        order = [c.id for c in cases]
        items = [(cid, scenes[cid]) for cid in order]
        for v in variants:
            if not engines[v.engine].get("available"):
                continue
            got = rendered.setdefault(v, {})
            todo = []
            for job, (cid, _) in zip(variant_jobs(v, items, (adapters or {}).get(v.engine)), items, strict=True):
                meta = None if force else cache.load_render(job.key)
                if meta is not None:
                    got[cid] = cached_render(meta)
                    counts["reused"] += 1
                else:
                    todo.append((job, cid))
            if todo:
                case_of = {j.key: cid for j, cid in todo}
                scheduler.submit([j for j, _ in todo], lambda r, got=got, case_of=case_of: finished(r, got, case_of))
        scheduler.pump()  # the workers render while the client computes the expectations
        say(f"{len(rendered)} engine variants × {len(cases)} cases: {counts['reused']} reused from the cache, "
            f"{len(rendered) * len(cases) - counts['reused']} submitted")
        expectations = {cid: by_id[cid].expect(scenes[cid]) for cid in order}
        say("analytic expectations computed")
        scheduler.run()
    for v in variants:
        if engines[v.engine].get("available"):
            continue
        reason = engines[v.engine].get("reason") or "engine unavailable"
        for c in cases:
            results.append(_result(c, v, "skipped", reason))
    for v, images in rendered.items():
        base_img = None
        for c in cases:
            r = images[c.id]
            if r["status"] != "ok":
                results.append(_result(c, v, r["status"], r["reason"]))
                continue
            if c.baseline is None and c.family == "scale":
                base_img = r["image"]
            baseline = images.get(c.baseline, {}).get("image") if c.baseline else None
            if baseline is None and c.baseline:
                baseline = base_img
            m = c.measure(r["image"], expectations[c.id], baseline)
            rel_img = None
            if write_images:
                rel_img = _write_png(output, v, c.id, r["image"])
            declared = (c.extra.get("declared_deviations") or {}).get(v.engine)
            if declared and not m.passed and m.metrics.get("deviation_explains"):
                # the engine declares it cannot render this, and renders exactly the setting-off image
                results.append(_result(c, v, "skipped", f"{declared}; measured: {m.summary}", m,
                                       r["render_s"], rel_img, r["wall_s"]))
                continue
            results.append(
                _result(c, v, "pass" if m.passed else "fail", "", m, r["render_s"], rel_img, r["wall_s"])
            )
        n_pass = sum(1 for x in results if (x["engine"], x["variant"], x["status"]) == (v.engine, v.name, "pass"))
        say(f"{v.engine} {v.name}: {n_pass}/{len(cases)} pass")

    doc: dict[str, Any] = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "provenance": _provenance(command, quick, time.perf_counter() - t_start),
        "engines": engines,
        "variants": [v.to_dict() for v in variants],
        "cases": [c.to_dict() for c in cases],
        "scenes": scene_files,
        "results": results,
        "degenerate": C.check_degenerate(),
    }
    attach_mechanisms(doc)
    doc["envelope"] = envelopes(doc)
    doc["provenance"]["elapsed_s"] = round(time.perf_counter() - t_start, 2)
    doc["provenance"]["cache"] = dict(counts)
    doc = _finite(doc)
    atomic_write_json(output / "stability.json", doc)
    return doc


def _result(
    c: C.Case,
    v: Variant,
    status: str,
    reason: str,
    m: C.Measurement | None = None,
    render_s: float | None = None,
    image: str | None = None,
    wall_s: float | None = None,
) -> dict[str, Any]:
    return {
        "case": c.id,
        "family": c.family,
        "param": c.param,
        "engine": v.engine,
        "variant": v.name,
        "precision": v.precision,
        "status": status,
        "reason": reason,
        "error": None if m is None else m.error,
        "error_metric": c.error_metric,
        "metrics": None if m is None else m.metrics,
        "summary": "" if m is None else m.summary,
        "render_s": render_s,
        "wall_s": wall_s,
        "image": image,
        "mechanism": None,
    }


def _write_png(output: Path, v: Variant, case_id: str, image: np.ndarray) -> str | None:
    try:
        from harness.images import write_png
    except ImportError:
        return None
    rel = Path("stability") / "images" / _slug(v.engine) / _slug(v.name) / f"{case_id}.png"
    path = output / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        write_png(path, np.nan_to_num(np.asarray(image, dtype=np.float32), nan=1.0, posinf=1.0, neginf=0.0))
    except Exception:  # noqa: BLE001 - a thumbnail is optional
        return None
    return rel.as_posix()


def _provenance(command: Sequence[str] | None, quick: bool, elapsed: float) -> dict[str, Any]:
    from harness import version

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "rtbench_version": version.version(),
        "rtbench_commit": version.commit(),
        "command": list(command) if command is not None else sys.argv,
        "quick": quick,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu,
        "elapsed_s": round(elapsed, 2),
    }


def register_in_results(output: Path, filename: str = "stability.json") -> bool:
    """Add ``"sections": {"stability": filename}`` to ``output/results.json`` if that file exists (atomic)."""
    path = Path(output) / "results.json"
    if not path.is_file():
        return False
    data = json.loads(path.read_text(encoding="utf-8"))
    sections = data.setdefault("sections", {})
    if sections.get("stability") == filename:
        return True
    sections["stability"] = filename
    atomic_write_json(path, data, allow_nan=True)
    return True
