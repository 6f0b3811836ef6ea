"""rtbench trace — the reference tracer's ray tree for one pixel, term by term, beside every engine's value there.

    I = I_a ka O_d + Σ_i S_i f_att,i I_p,i [kd O_d (N·L_i) + ks (N·H_i)^n] + kr I_r + kt I_t

Prints, generation by generation, every ray of the pixel's Whitted tree (reference_tracer/pixel_trace.py: the
kernel's own numerics, equal to `rtbench render --renderer reference`'s pixel): each hit (object, t, point,
geometric and shading normal, entering or leaving), per light N·L, N·H, S_i with the blockers its shadow segment
crosses, f_att and its distance, the diffuse and specular terms; kr·I_r, kt·I_t, total internal reflection,
the ray_attenuation weight w(d) where the scene sets it; and the totals. With samples n the pixel is the mean of
its n×n sub-pixel rays: each is traced.

--results DIR reads DIR/results.json (the last `rtbench compare --output DIR`) and the images it names, and
shows every engine's linear value at that pixel and its difference to the trace. The trace then runs at the
size and with the reference settings of that run (precision, samples, max_depth, quadratic, offset), unless an
option here says otherwise; an image size other than the run's is refused (its pixels would be others).

Exit codes: 0 traced; 2 bad scene, options, pixel or results directory (the message names which).

Examples:
  rtbench trace scenes/glass-sphere.toml --pixel 160 120
  rtbench trace scenes/glass-sphere.toml --pixel 40 30 --results reports/latest
  rtbench trace scenes/whitted-1980.toml --pixel 10 20 --scale 0.25 --samples 2 --json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from harness.commands.render import _positive_float, _positive_int, resolve_size

EXIT_OK = 0
EXIT_USAGE = 2


class TraceUsageError(ValueError):
    """Bad input to ``rtbench trace``; the message names the option, file or field."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``trace`` options (the reference render's options that change a pixel, defaults as in render)."""
    parser.add_argument("scene", type=Path, metavar="SCENE.toml", help="the scene file")
    parser.add_argument("--pixel", nargs=2, type=int, required=True, metavar=("X", "Y"),
                        help="the pixel: column X, row Y from the top (0-based)")
    parser.add_argument("--results", type=Path, metavar="DIR",
                        help="a `rtbench compare` output directory: show every engine's value at the pixel")
    parser.add_argument("--json", action="store_true", help="print the trace as JSON (for tools)")
    parser.add_argument("--precision", choices=("float64", "float32"), default=None,
                        help="reference tracer arithmetic (default float64, or the --results run's)")
    parser.add_argument("--quadratic", choices=("robust", "textbook"), default=None,
                        help="sphere quadratic (default robust, or the --results run's)")
    parser.add_argument("--offset", choices=("scale-aware", "fixed"), default=None,
                        help="secondary-ray offsets (default scale-aware, or the --results run's)")
    parser.add_argument("--fixed-epsilon", type=_positive_float, default=None, metavar="E",
                        help="t_min of --offset fixed (default 1e-4)")
    parser.add_argument("--accel", choices=("auto", "bvh", "none"), default=None,
                        help="closest-hit acceleration (default auto)")
    parser.add_argument("--samples", type=_positive_int, metavar="N",
                        help="N×N sub-pixel grid per pixel, each ray traced (default: the scene's camera.samples)")
    parser.add_argument("--max-depth", type=_positive_int, metavar="N",
                        help="ray generations, 1 = local shading only (default: the scene's max_depth)")
    size = parser.add_argument_group("image size (overrides the scene's camera width/height, as in render)")
    size.add_argument("--width", type=_positive_int, metavar="W", help="image width")
    size.add_argument("--height", type=_positive_int, metavar="H", help="image height")
    size.add_argument("--scale", type=_positive_float, metavar="F", help="multiply width and height by F")


# ---------------------------------------------------------------------------------------------------------
# The compare run's images


def _load_run(results_dir: Path, scene_name: str) -> dict[str, Any]:
    """The run's entry for ``scene_name``: {"dir", "scene" (its results.json scenes entry), "records"}."""
    from harness.results import load_results

    path = results_dir / "results.json"
    if not results_dir.is_dir():
        raise TraceUsageError(f"--results {results_dir}: not a directory")
    if not path.is_file():
        raise TraceUsageError(f"--results {results_dir}: no results.json (run `rtbench compare --output "
                              f"{results_dir}` first)")
    try:
        doc = load_results(path)
    except (ValueError, OSError) as exc:
        raise TraceUsageError(f"--results {results_dir}: {exc}") from None
    scenes = doc.get("scenes") or {}
    records = [r for r in doc.get("records") or [] if r.get("scene") == scene_name]
    if scene_name not in scenes or not records:
        there = ", ".join(sorted(scenes)) or "none"
        raise TraceUsageError(f"--results {results_dir}: results.json has no scene {scene_name!r} (scenes there: "
                              f"{there}); run `rtbench compare SCENE.toml --output {results_dir}` with it")
    order = {name: i for i, name in enumerate(doc.get("renderers") or [])}
    records.sort(key=lambda r: order.get(r.get("renderer"), len(order)))
    return {"dir": results_dir, "scene": scenes[scene_name], "records": records}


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


def engine_values(run: dict[str, Any], x: int, y: int, traced: tuple[float, ...]) -> list[dict[str, Any]]:
    """Every record's value at (x, y), its difference to the trace; the emulated reference images too."""
    out: list[dict[str, Any]] = []
    for r in run["records"]:
        images = r.get("images") or {}
        value, why = _pixel_of(run["dir"], images.get("exr"), x, y)
        row = {"renderer": r.get("renderer"), "status": r.get("status"), "image": images.get("exr"),
               "value": value, "delta": _delta(value, traced), "note": why,
               "worst_pixel": r.get("worst_pixel") == [x, y]}
        out.append(row)
        emu = r.get("emulation") or {}
        if (emu.get("images") or {}).get("exr"):
            value, why = _pixel_of(run["dir"], emu["images"]["exr"], x, y)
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
# Running


def _settings(args: argparse.Namespace, run: dict[str, Any] | None) -> dict[str, Any]:
    """The trace's options: this command's, else the --results run's reference settings, else render's."""
    ref: dict[str, Any] = {}
    if run is not None:
        rec = next((r for r in run["records"] if r.get("renderer") == "reference"), None)
        ref = dict((rec or {}).get("settings") or {})
        ref.update(ref.pop("options", None) or {})
    defaults = {"precision": "float64", "quadratic": "robust", "offset": "scale-aware", "fixed_epsilon": 1e-4,
                "accel": "auto", "samples": None, "max_depth": None}
    out = {}
    for key, default in defaults.items():
        given = getattr(args, key)
        out[key] = given if given is not None else (ref.get(key) if ref.get(key) is not None else default)
    return out


def run(args: argparse.Namespace) -> int:
    """Load the scene, size it, trace the pixel, print (text or JSON)."""
    try:
        doc = _trace(args)
    except TraceUsageError as exc:
        print(f"rtbench trace: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.json:
        from harness.results import jsonable

        print(json.dumps(jsonable(doc), indent=1, allow_nan=False))
    else:
        print(format_text(doc))
    return EXIT_OK


def _trace(args: argparse.Namespace) -> dict[str, Any]:
    from harness.scene import MAX_IMAGE_SIDE, SceneError, load_scene

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        raise TraceUsageError("\n".join(str(e) for e in exc.errors)) from None
    run_info = _load_run(args.results, scene.name) if args.results is not None else None
    try:
        width, height = resolve_size(scene.camera.width, scene.camera.height, args)
    except ValueError as exc:
        raise TraceUsageError(str(exc)) from None
    if run_info is not None:
        rw, rh = run_info["scene"].get("width"), run_info["scene"].get("height")
        if isinstance(rw, int) and isinstance(rh, int):
            sized = args.width is not None or args.height is not None or args.scale is not None
            if sized and (width, height) != (rw, rh):
                raise TraceUsageError(f"--width/--height/--scale give {width}×{height}, but the --results run "
                                      f"rendered {scene.name} at {rw}×{rh}: drop them to trace that run's pixel")
            width, height = rw, rh
    if width > MAX_IMAGE_SIDE or height > MAX_IMAGE_SIDE:
        raise TraceUsageError(f"image size {width}×{height}: expected sides ≤ {MAX_IMAGE_SIDE}")
    x, y = args.pixel
    if not (0 <= x < width and 0 <= y < height):
        raise TraceUsageError(f"--pixel {x} {y}: outside the {width}×{height} image of {scene.name} "
                              f"(X in 0..{width - 1}, Y in 0..{height - 1})")
    if (width, height) != (scene.camera.width, scene.camera.height):
        scene = scene.with_camera(width=width, height=height)
    settings = _settings(args, run_info)

    from reference_tracer.pixel_trace import trace_pixel

    try:
        trace = trace_pixel(scene.to_dict(), x, y, **settings)
    except ValueError as exc:
        raise TraceUsageError(str(exc)) from None
    doc: dict[str, Any] = {"scene": scene.name, "file": str(args.scene), **trace.to_dict()}
    if run_info is not None:
        stale = run_info["scene"].get("hash") not in (None, scene.content_hash())
        doc["results"] = {"dir": str(args.results), "scene_changed": stale,
                          "engines": engine_values(run_info, x, y, trace.value)}
    return doc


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
