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
import sys
from pathlib import Path
from typing import Any

from harness.commands.render import _positive_float, _positive_int, resolve_size
from harness.tracing import DEFAULTS, engine_values, format_text, resolve_settings, run_settings, trace_document

EXIT_OK = 0
EXIT_USAGE = 2


class TraceUsageError(ValueError):
    """Bad input to ``rtbench trace``; the message names the option, file or field."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``trace`` options (the reference render's options that change a pixel, defaults as in render)."""
    parser.add_argument("scene", type=Path, metavar="SCENE", help="the scene file (.toml or .nff)")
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
                              f"{there}); run `rtbench compare SCENE --output {results_dir}` with it")
    order = {name: i for i, name in enumerate(doc.get("renderers") or [])}
    records.sort(key=lambda r: order.get(r.get("renderer"), len(order)))
    return {"dir": results_dir, "scene": scenes[scene_name], "records": records}


# ---------------------------------------------------------------------------------------------------------
# Running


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
    given = {k: getattr(args, k) for k in DEFAULTS}
    settings = resolve_settings(given, run_settings(run_info["records"]) if run_info else {})
    try:
        doc = trace_document(scene, x, y, settings, file=str(args.scene))
    except ValueError as exc:
        raise TraceUsageError(str(exc)) from None
    if run_info is not None:
        stale = run_info["scene"].get("hash") not in (None, scene.content_hash())
        doc["results"] = {"dir": str(args.results), "scene_changed": stale,
                          "engines": engine_values(run_info["dir"], run_info["records"], x, y, doc["value"])}
    return doc


