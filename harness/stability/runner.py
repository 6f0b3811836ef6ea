"""Run the stability cases over engines and variants; write ``stability.json`` (atomically) and the scene files.

Variants: every engine runs its default configuration; the reference tracer runs the full cross product
precision {float64, float32} × quadratic {robust, textbook} × offset {scale-aware, fixed} (8 variants; the quick
mode runs the two robust/scale-aware precisions plus float32-textbook and float64-fixed). Renders go through
``harness.engines.get_adapter(name).render(scene, RenderSettings(precision=…, options={"quadratic": …,
"offset": …}))``.

Work is submitted to an executor (:func:`harness.executors.make_executor`) as one task per (engine, variant) —
a top-level function with plain-data arguments (scene TOML text), so a worker compiles/JITs once and renders
its cases in order. Analytic expectations are computed in the client while the workers render.

``stability.json`` (schema ``rtbench.stability`` v1)::

    {"schema", "schema_version", "provenance": {date, rtbench_version, command, quick, python, platform, cpu,
       elapsed_s}, "engines": {name: EngineInfo dict}, "variants": [{engine, variant, precision, quadratic,
       offset}], "cases": [Case.to_dict()], "scenes": {case_id: relative path of its TOML file},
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
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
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
# The worker side (top-level, picklable, plain data in and out)


def _render_reference_direct(scene: Any, variant: dict[str, Any]) -> tuple[np.ndarray, float]:
    """Fallback while harness.engines.reference.adapter is missing: reference_tracer.render on the canonical dict."""
    import reference_tracer

    res = reference_tracer.render(
        scene.to_dict(),
        precision=variant["precision"],
        quadratic=variant["quadratic"] or "robust",
        offset=variant["offset"] or "scale-aware",
        threads=1,
    )
    return np.asarray(res.image, dtype=np.float32), float(res.timing.get("render_s", 0.0))


def render_group(engine: str, variant: dict[str, Any], items: list[tuple[str, str]]) -> list[dict[str, Any]]:
    """Render ``items`` [(case_id, scene TOML text)] with one engine variant, in order.

    Returns per case ``{"case", "image": (H, W, 3) float32 | None, "status": "ok"|"error"|"skipped",
    "reason", "render_s"}``; never raises for a render failure (it is that case's ``error``)."""
    from harness.engines import get_adapter
    from harness.engines.base import EngineUnavailable, RenderSettings
    from harness.scene import parse_scene

    out: list[dict[str, Any]] = []
    adapter = None
    direct = False
    try:
        adapter = get_adapter(engine)
    except ModuleNotFoundError:
        if not _has_grid(engine):
            raise
        direct = True
    settings = RenderSettings(
        precision=variant["precision"],
        threads=1,
        timeout_s=RENDER_TIMEOUT_S,
        options={k: variant[k] for k in ("quadratic", "offset") if variant.get(k)},
    )
    for case_id, text in items:
        t0 = time.perf_counter()
        try:
            scene = parse_scene(text, f"<{case_id}>")
            if direct:
                image, render_s = _render_reference_direct(scene, variant)
            else:
                assert adapter is not None
                ro = adapter.render(scene, settings)
                image, render_s = (
                    np.asarray(ro.image, dtype=np.float32),
                    float(ro.timing.get("render_s", 0.0)),
                )
            out.append(
                {
                    "case": case_id,
                    "image": image,
                    "status": "ok",
                    "reason": "",
                    "render_s": render_s,
                    "wall_s": time.perf_counter() - t0,
                }
            )
        except EngineUnavailable as exc:
            out.append(
                {
                    "case": case_id,
                    "image": None,
                    "status": "skipped",
                    "reason": str(exc),
                    "render_s": None,
                    "wall_s": time.perf_counter() - t0,
                }
            )
        except Exception as exc:  # noqa: BLE001 - a crashing render is this case's error, not the run's
            msg = getattr(exc, "message", None) or str(exc) or type(exc).__name__
            out.append(
                {
                    "case": case_id,
                    "image": None,
                    "status": "error",
                    "reason": f"{type(exc).__name__}: {msg}"[:500],
                    "render_s": None,
                    "wall_s": time.perf_counter() - t0,
                }
            )
    return out


# ---------------------------------------------------------------------------------------------------------
# The client side


def probe_engines(renderers: Sequence[str]) -> dict[str, dict[str, Any]]:
    """EngineInfo dicts per renderer (an adapter that cannot even be imported is reported unavailable)."""
    from harness.engines import get_adapter

    out: dict[str, dict[str, Any]] = {}
    for r in renderers:
        try:
            out[r] = get_adapter(r).probe().to_dict()
        except ModuleNotFoundError as exc:
            if _has_grid(r):
                out[r] = {
                    "name": r,
                    "available": True,
                    "version": "reference_tracer (direct)",
                    "variant": "",
                    "reason": f"adapter missing ({exc}); called reference_tracer.render directly",
                    "install_command": "",
                    "details": {},
                }
            else:
                out[r] = {
                    "name": r,
                    "available": False,
                    "version": "",
                    "variant": "",
                    "reason": str(exc),
                    "install_command": "",
                    "details": {},
                }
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
) -> dict[str, Any]:
    """Run the suite and write ``output/stability.json`` (+ ``output/stability/scenes/*.toml`` and PNGs).

    ``executor``: a spec for :func:`harness.executors.make_executor` or an Executor instance (tests pass a
    synchronous one); ``variants`` overrides the variants of ``renderers``. Returns the stability document."""
    t_start = time.perf_counter()
    say = progress or (lambda _msg: None)
    output = Path(output)
    scenes_dir = output / "stability" / "scenes"
    cases = C.select(quick)
    by_id = {c.id: c for c in cases}
    scenes = {c.id: c.build() for c in cases}
    scene_files = {cid: os.path.relpath(write_scene(s, scenes_dir), output) for cid, s in scenes.items()}
    texts = {cid: s.to_toml() for cid, s in scenes.items()}

    renderers = default_renderers() if renderers is None else list(renderers)
    variants = list(variants) if variants is not None else variants_for(renderers, quick)
    engines = probe_engines(list(dict.fromkeys([*renderers, *(v.engine for v in variants)])))
    variants = [
        v if _has_grid(v.engine) else replace(v, precision=native_precision(v.engine, engines[v.engine]))
        for v in variants
    ]
    results: list[dict[str, Any]] = []
    futures: list[tuple[Variant, Future[list[dict[str, Any]]]]] = []
    own_executor = isinstance(executor, str)
    ex: Executor
    if isinstance(executor, str):
        from harness.executors import make_executor

        ex = make_executor(executor, jobs)
    else:
        ex = executor
    try:
        order = [c.id for c in cases]
        items = [(cid, texts[cid]) for cid in order]
        for v in variants:
            if not engines[v.engine].get("available"):
                continue
            futures.append((v, ex.submit(render_group, v.engine, v.to_dict(), items)))
        say(f"{len(futures)} engine variants × {len(cases)} cases submitted")
        expectations = {cid: by_id[cid].expect(scenes[cid]) for cid in order}
        say("analytic expectations computed")
        for v in variants:
            if engines[v.engine].get("available"):
                continue
            reason = engines[v.engine].get("reason") or "engine unavailable"
            for c in cases:
                results.append(_result(c, v, "skipped", reason))
        for v, fut in futures:
            try:
                rendered = fut.result()
            except Exception as exc:  # noqa: BLE001 - a dead worker errors its variant's cells only
                for c in cases:
                    results.append(_result(c, v, "error", f"worker failed: {type(exc).__name__}: {exc}"))
                continue
            images = {r["case"]: r for r in rendered}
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
    finally:
        if own_executor:
            ex.shutdown(wait=True)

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
    from harness import __version__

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
        "rtbench_version": __version__,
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
