"""One pixel of a compare run explained: the reference's trace at that run's size and settings, the engines'
values there, and the trace as text (shared by ``rtbench trace`` and the report's pixel inspector).

:func:`run_settings` reads the reference record's settings of a run, :func:`trace_document` traces a pixel
(:func:`reference_tracer.pixel_trace.trace_pixel`) into a JSON-ready dict, :func:`engine_values` reads every
record's image at the pixel, :func:`format_text` prints a trace document for a terminal.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: The reference-render options that change a pixel, with ``rtbench render``'s defaults (None: the scene's).
DEFAULTS: dict[str, Any] = {"precision": "float64", "quadratic": "robust", "offset": "scale-aware",
                            "fixed_epsilon": 1e-4, "accel": "auto", "samples": None, "max_depth": None}


def run_settings(records: list[dict[str, Any]]) -> dict[str, Any]:
    """The reference record's settings (and its options) of a run, restricted to :data:`DEFAULTS`' keys."""
    from harness import engines

    truth = engines.lecture_truth()
    rec = next((r for r in records if r.get("renderer") == truth), None)
    ref = dict((rec or {}).get("settings") or {})
    ref.update(ref.pop("options", None) or {})
    return {k: ref[k] for k in DEFAULTS if ref.get(k) is not None}


def resolve_settings(given: Mapping[str, Any], run: Mapping[str, Any]) -> dict[str, Any]:
    """Each option: given here, else the run's, else :data:`DEFAULTS`."""
    return {k: given[k] if given.get(k) is not None else run.get(k, d) for k, d in DEFAULTS.items()}


def trace_document(scene: Any, x: int, y: int, settings: Mapping[str, Any], file: str = "") -> dict[str, Any]:
    """The trace of pixel (x, y) of ``scene`` (a :class:`harness.scene.Scene` at the size to trace) as a
    JSON-ready dict (:meth:`~reference_tracer.pixel_trace.PixelTrace.to_dict` plus scene and file)."""
    from reference_tracer.pixel_trace import trace_pixel

    trace = trace_pixel(scene.to_dict(), x, y, **settings)
    return {"scene": scene.name, "file": file, **trace.to_dict()}


def _pixel_of(results_dir: Path, rel: str | None, x: int, y: int) -> tuple[list[float] | None, str]:
    """The linear value at (x, y) of the image ``rel`` (relative to the results dir), or (None, why not)."""
    if not rel:
        return None, "no image"
    path = results_dir / rel
    if not path.is_file():
        return None, f"{rel}: missing"
    from harness.images import read_image

    try:
        img = read_image(path)
    except OSError as exc:
        return None, str(exc)
    h, w = img.shape[:2]
    if not (0 <= x < w and 0 <= y < h):
        return None, f"{rel}: {w}×{h}, no pixel ({x}, {y})"
    return [float(v) for v in img[y, x, :3]], ""


def engine_values(results_dir: Path, records: list[dict[str, Any]], x: int, y: int,
                  traced: Any) -> list[dict[str, Any]]:
    """Every record's value at (x, y) (its ``images.exr``, relative to ``results_dir``) and its difference to the
    traced value; the emulated reference images too."""
    out: list[dict[str, Any]] = []
    for r in records:
        images = r.get("images") or {}
        value, why = _pixel_of(results_dir, images.get("exr"), x, y)
        row = {"renderer": r.get("renderer"), "status": r.get("status"), "image": images.get("exr"),
               "value": value, "delta": _delta(value, traced), "note": why,
               "worst_pixel": r.get("worst_pixel") == [x, y]}
        out.append(row)
        emu = r.get("emulation") or {}
        if (emu.get("images") or {}).get("exr"):
            value, why = _pixel_of(results_dir, emu["images"]["exr"], x, y)
            out.append({"renderer": f"{r.get('renderer')} emulated reference", "status": emu.get("status"),
                        "image": emu["images"]["exr"], "value": value, "delta": _delta(value, traced),
                        "note": why or f"the reference with {', '.join(emu.get('deviations') or [])} on",
                        "worst_pixel": False})
    return out


def _delta(value: list[float] | None, traced: tuple[float, ...]) -> list[float] | None:
    if value is None:
        return None
    return [float(v) - float(t) for v, t in zip(value, traced, strict=True)]


# ---------------------------------------------------------------------------------------------------------
# Text


def _n(v: Any) -> str:
    if isinstance(v, str):
        return v
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return f"{v:.6g}"


def _v(v: Any) -> str:
    return "(" + ", ".join(_n(c) for c in v) + ")" if v is not None else "-"


def _obj(doc: dict[str, Any], i: int, material: str) -> str:
    kind = doc["objects"][i]["type"] if 0 <= i < len(doc["objects"]) else "?"
    return f"object[{i}] {kind} '{material}'"


KIND_LABEL = {"primary": "primary", "reflected": "reflected (kr·I_r)", "refracted": "refracted (kt·I_t)",
              "tir": "total internal reflection (1·I_r)"}


def _ray_lines(doc: dict[str, Any], ray: dict[str, Any], indent: str) -> list[str]:
    out = [f"{indent}gen {ray['generation']} {KIND_LABEL.get(ray['kind'], ray['kind'])}  weight {_n(ray['weight'])}"
           f"  o={_v(ray['origin'])}  d={_v(ray['direction'])}"]
    ind = indent + "  "
    if ray["attenuation"] is not None:
        out.append(f"{ind}ray_attenuation w(d) = {_n(ray['attenuation'])} at d = {_n(ray['attenuation_distance'])}")
    hit = ray["hit"]
    if hit is None:
        out.append(f"{ind}miss → background {_v(ray['background'])}")
        return out
    out.append(f"{ind}hit {_obj(doc, hit['object'], hit['material'])}  t = {_n(hit['t'])}  "
               f"p = {_v(hit['point'])}  {'entering' if hit['entering'] else 'leaving'}")
    out.append(f"{ind}N_geo = {_v(hit['n_geo'])}  N (shading, faces the ray) = {_v(hit['n_shading'])}")
    out.append(f"{ind}ambient I_a·ka·O_d = {_v(ray['ambient'])}")
    if not ray["lights"]:
        out.append(f"{ind}no direct light (kd = ks = 0)")
    for li in ray["lights"]:
        head = f"{ind}light {li['index']} at {_v(li['position'])}: d = {_n(li['distance'])}  N·L = {_n(li['n_dot_l'])}"
        if li["skipped"]:
            out.append(f"{head}  → adds nothing ({li['skipped']})")
            continue
        out.append(f"{head}  N·H = {_n(li['n_dot_h'])}")
        crossed = ", ".join(f"{_obj(doc, b['object'], b['material'])} kt {_n(b['kt'])} at t {_n(b['t'])}"
                            for b in li["blockers"]) or "nothing"
        out.append(f"{ind}  S = {_n(li['s'])}  (shadow ray crosses {crossed})")
        if li["blocked"]:
            out.append(f"{ind}  → in shadow: adds nothing")
            continue
        out.append(f"{ind}  f_att = {_n(li['f_att'])} (d = {_n(li['distance'])})  diffuse kd·N·L = "
                   f"{_n(li['diffuse'])}  specular ks·(N·H)^n = {_n(li['specular'])}")
        out.append(f"{ind}  S·f_att·I_p·[kd·O_d·N·L + ks·(N·H)^n] = {_v(li['contribution'])}")
    out.append(f"{ind}local = ambient + Σ lights = {_v(ray['local'])}")
    if ray["tir"]:
        out.append(f"{ind}total internal reflection: kr·I_r + kt·I_t replaced by 1·I_r")
    if ray["depth_limited"]:
        out.append(f"{ind}max_depth reached: no kr·I_r / kt·I_t")
    for child in ray["children"]:
        out.extend(_ray_lines(doc, child, ind))
        name = {"reflected": "kr·I_r", "refracted": "kt·I_t", "tir": "1·I_r"}[child["kind"]]
        att = f" × w(d) {_n(child['attenuation'])}" if child["attenuation"] is not None else ""
        out.append(f"{ind}{name} = {_n(child['k'])}{att} × {_v(child['radiance'])} = {_v(child['term'])}")
    if ray["children"]:
        out.append(f"{ind}I = local + " + " + ".join(
            {"reflected": "kr·I_r", "refracted": "kt·I_t", "tir": "1·I_r"}[c["kind"]] for c in ray["children"])
            + f" = {_v(ray['radiance'])}")
    return out


def format_text(doc: dict[str, Any]) -> str:
    """The trace for a terminal."""
    s = doc["settings"]
    lines = [f"trace {doc['scene']} pixel ({doc['x']}, {doc['y']}) of {doc['width']}×{doc['height']}: "
             f"{s['precision']}, {s['quadratic']} quadratic, {s['offset']} offsets, {s['samples']}×{s['samples']} "
             f"samples, max_depth {s['max_depth']}"
             + (f", ray_attenuation {s['ray_attenuation']}" if s["ray_attenuation"] else "")]
    for k, sample in enumerate(doc["samples"]):
        lines.append(f"sample {k + 1}/{len(doc['samples'])} at image point ({_n(sample['fx'])}, {_n(sample['fy'])})"
                     f"  I = {_v(sample['radiance'])}")
        lines.extend(_ray_lines(doc, sample["root"], "  "))
    lines.append(f"pixel = {'mean of the samples' if len(doc['samples']) > 1 else 'I'} = {_v(doc['value'])}")
    lines.append("rays: " + "  ".join(f"{k}={v}" for k, v in doc["rays"].items()))
    res = doc.get("results")
    if res is not None:
        lines.append(f"engines at ({doc['x']}, {doc['y']}) in {res['dir']}  (Δ = engine − trace)"
                     + ("  NOTE: the scene changed since that run" if res["scene_changed"] else ""))
        for e in res["engines"]:
            worst = "  ← the cell's worst pixel" if e["worst_pixel"] else ""
            if e["value"] is None:
                lines.append(f"  {e['renderer']:<28} {e['status'] or '':<19} {e['note']}")
            else:
                lines.append(f"  {e['renderer']:<28} {e['status'] or '':<19} {_v(e['value'])}  Δ {_v(e['delta'])}"
                             f"{worst}")
    return "\n".join(lines)
