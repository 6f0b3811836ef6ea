"""rtbench render — render one scene with one engine.

Writes OUT.exr (linear float32 RGB) and OUT.png (8-bit sRGB) beside it, plus the engine's generated
inputs in a folder beside the image (OUT.inputs/scene.pov, OUT.inputs/scene.xml + its .ply meshes, ... with
the engine's own file names, so the folder can be rendered by the engine directly) and
OUT.log when the engine printed anything. Prints the timings (render_s, wall_s, startup_s, compile_s), the
rays by kind and the deviations from the lecture model the engine declares for this scene.

Exit codes: 0 rendered; 1 the engine is missing or failed (its message is printed); 2 bad scene or options.

Examples:
  rtbench render scenes/cornell-box.toml --renderer povray
  rtbench render scenes/whitted-1980.toml --renderer reference --precision float32 --scale 0.25
  rtbench render scenes/glass-sphere.toml --renderer mitsuba --width 96 --height 72 --output /tmp/g.exr
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from harness import engines

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2

DEFAULT_OUTPUT_DIR = Path("reports/render")


def _int_at_least(minimum: int, expected: str):
    """An argparse type: an integer ≥ ``minimum``; ``expected`` words the error."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {value}")
        return value

    return parse


_positive_int = _int_at_least(1, "a positive integer")
_non_negative_int = _int_at_least(0, "an integer ≥ 0")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def _readers(setting: str) -> str:
    """The engines whose spec says they read ``setting`` (``EngineSpec.settings``), for the help text."""
    return ", ".join(n for n in engines.names() if setting in engines.spec(n).settings) or "no engine"


def ignored_settings(renderer: str, args: argparse.Namespace) -> list[str]:
    """The options given on the command line that ``renderer`` does not read (its spec's ``settings``)."""
    given = {"precision": args.precision != "float64", "samples": args.samples is not None,
             "max_depth": args.max_depth is not None, "spp": args.spp is not None, "seed": args.seed != 0}
    reads = set(engines.spec(renderer).settings)
    return [f"--{name.replace('_', '-')}" for name, on in given.items() if on and name not in reads]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``render`` options."""
    parser.add_argument("scene", type=Path, metavar="SCENE", help="the scene file (.toml or .nff)")
    parser.add_argument("--renderer", "-r", required=True, choices=engines.names(), metavar="NAME",
                        help=f"the engine: {', '.join(engines.names())}")
    parser.add_argument("--output", "-o", type=Path, metavar="OUT.exr",
                        help="the EXR to write (default: reports/render/<scene>-<renderer>.exr of the working "
                             "directory); "
                             "the PNG and the engine inputs go beside it")
    parser.add_argument("--precision", choices=("float64", "float32"), default="float64",
                        help=f"arithmetic precision (default float64; read by {_readers('precision')})")
    parser.add_argument("--samples", type=_positive_int, metavar="N",
                        help="N×N sub-pixel grid per pixel (default: the scene's camera.samples)")
    parser.add_argument("--max-depth", type=_positive_int, metavar="N",
                        help="ray generations, 1 = local shading only (default: the scene's max_depth)")
    parser.add_argument("--spp", type=_positive_int, metavar="N",
                        help=f"samples per pixel of a Monte Carlo engine ({_readers('spp')})")
    parser.add_argument("--threads", type=_non_negative_int, default=0, metavar="N",
                        help="engine threads (default 0 = all cores)")
    parser.add_argument("--timeout", type=_positive_float, default=600.0, metavar="S",
                        help="give up on the engine after S seconds (default 600)")
    parser.add_argument("--seed", type=_non_negative_int, default=0, metavar="N",
                        help="random seed (engines that sample)")
    size = parser.add_argument_group("image size (overrides the scene's camera width/height)")
    size.add_argument("--width", type=_positive_int, metavar="W",
                      help="image width; with no --height the height keeps the scene's aspect ratio")
    size.add_argument("--height", type=_positive_int, metavar="H",
                      help="image height; with no --width the width keeps the scene's aspect ratio")
    size.add_argument("--scale", type=_positive_float, metavar="F",
                      help="multiply the scene's width and height by F (e.g. 0.25 for a quick look)")


def resolve_size(width: int, height: int, args: argparse.Namespace) -> tuple[int, int]:
    """The image size after ``--width/--height/--scale`` (at least 1×1). Raises ValueError on conflicts."""
    if args.scale is not None and (args.width is not None or args.height is not None):
        raise ValueError("--scale cannot be combined with --width/--height")
    if args.scale is not None:
        return max(1, round(width * args.scale)), max(1, round(height * args.scale))
    if args.width is not None and args.height is not None:
        return args.width, args.height
    if args.width is not None:
        return args.width, max(1, round(args.width * height / width))
    if args.height is not None:
        return max(1, round(args.height * width / height)), args.height
    return width, height


def _fmt_seconds(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def run(args: argparse.Namespace) -> int:
    """Load + validate, render, write the images and engine inputs, print the summary."""
    t_start = time.perf_counter()
    from harness.scene import MAX_IMAGE_SIDE, SceneError, load_scene

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        for e in exc.errors:
            print(str(e), file=sys.stderr)
        return EXIT_USAGE

    try:
        width, height = resolve_size(scene.camera.width, scene.camera.height, args)
    except ValueError as exc:
        print(f"rtbench render: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if width > MAX_IMAGE_SIDE or height > MAX_IMAGE_SIDE:
        print(f"rtbench render: image size {width}×{height}: expected sides ≤ {MAX_IMAGE_SIDE}",
              file=sys.stderr)
        return EXIT_USAGE
    if (width, height) != (scene.camera.width, scene.camera.height):
        scene = scene.with_camera(width=width, height=height)

    out: Path = args.output or DEFAULT_OUTPUT_DIR / f"{scene.name}-{args.renderer}.exr"
    if out.suffix.lower() != ".exr":
        print(f"rtbench render: --output {out}: expected a file name ending in .exr", file=sys.stderr)
        return EXIT_USAGE

    from harness.engines import get_adapter
    from harness.engines.base import EngineUnavailable, RenderError, RenderSettings

    ignored = ignored_settings(args.renderer, args)
    if ignored:
        print(f"rtbench render: note: {args.renderer} ignores {', '.join(ignored)} (it reads "
              f"{', '.join(engines.spec(args.renderer).settings) or 'none of them'})", file=sys.stderr)
    settings = RenderSettings(precision=args.precision, samples=args.samples, max_depth=args.max_depth,
                              spp=args.spp, seed=args.seed, threads=args.threads, timeout_s=args.timeout)
    adapter = get_adapter(args.renderer)
    try:
        result = adapter.render(scene, settings)
    except EngineUnavailable as exc:
        print(f"rtbench render: {args.renderer} is not available: {exc.reason}", file=sys.stderr)
        if exc.install_command:
            print(f"  install it with: {exc.install_command}", file=sys.stderr)
        return EXIT_FAILED
    except RenderError as exc:
        what = "timed out" if exc.timed_out else "failed"
        print(f"rtbench render: {args.renderer} {what} on {args.scene}: {exc.message}", file=sys.stderr)
        if exc.log.strip():
            tail = exc.log.strip().splitlines()[-20:]
            print("  engine output (last lines):", file=sys.stderr)
            for line in tail:
                print(f"    {line}", file=sys.stderr)
        return EXIT_FAILED

    import numpy as np

    image = np.asarray(result.image, dtype=np.float32)
    if image.shape != (height, width, 3):
        print(f"rtbench render: {args.renderer} returned an image of shape {image.shape}; "
              f"expected ({height}, {width}, 3)", file=sys.stderr)
        return EXIT_FAILED

    from harness.images import write_render

    exr, png = write_render(out, image)
    inputs = write_engine_inputs(out, result.engine_inputs)
    log_path = None
    if result.log.strip():
        log_path = out.with_name(f"{out.stem}.log")
        log_path.write_text(result.log, encoding="utf-8")

    print_summary(scene, args.renderer, result, image, exr, png, inputs, log_path,
                  time.perf_counter() - t_start)
    return EXIT_OK


def write_engine_inputs(out: Path, engine_inputs: dict[str, str]) -> list[Path]:
    """Write each generated engine input under its own file name into ``<OUT stem>.inputs/`` beside ``out``
    (engine files refer to each other by name: Mitsuba's scene.xml loads its polygons_*.ply)."""
    paths = []
    folder = out.with_name(f"{out.stem}.inputs")
    for name, text in engine_inputs.items():
        path = folder / Path(name).name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


def out_glob(path: Path) -> str:
    """The folder holding the rest of the engine inputs."""
    return str(path.parent) + "/"


def print_summary(scene: Any, renderer: str, result: Any, image: Any, exr: Path, png: Path,
                  inputs: list[Path], log_path: Path | None, total_s: float) -> None:
    """The human-readable result: files, engine, timing, rays, image statistics, deviations."""
    import numpy as np

    info = result.engine
    variant = f"[{info.variant}]" if info.variant else ""
    engine = " ".join(x for x in (info.name or renderer, info.version, variant) if x)
    h, w = image.shape[:2]
    print(f"rendered {scene.name} with {engine} at {w}×{h}")
    print(f"  image       {exr}")
    print(f"  png         {png}")
    shown = inputs if len(inputs) <= 4 else inputs[:3]
    for p in shown:
        print(f"  input       {p}")
    if len(shown) < len(inputs):
        print(f"  input       ... and {len(inputs) - len(shown)} more {out_glob(inputs[0])} files")
    if log_path is not None:
        print(f"  log         {log_path}")
    t = result.timing or {}
    keys = ["render_s", "wall_s", "startup_s", "compile_s"]
    timing = "  ".join(f"{k}={_fmt_seconds(t.get(k))}" for k in keys)
    extra = "  ".join(f"{k}={_fmt_seconds(v)}" for k, v in t.items() if k not in keys)
    print(f"  timing      {timing}{'  ' + extra if extra else ''}  (rtbench total {total_s:.3f})")
    if result.rays:
        print("  rays        " + "  ".join(f"{k}={v:,}" for k, v in result.rays.items()))
    else:
        print("  rays        (not reported by this engine)")
    finite = np.isfinite(image)
    bad = int(image.size - finite.sum())
    vals = image[finite]
    if vals.size:
        over = float(np.mean(image > 1.0))
        print(f"  radiance    min={vals.min():.4g}  mean={vals.mean():.4g}  max={vals.max():.4g}  "
              f"> 1: {100 * over:.2f}% of values" + (f"  NON-FINITE: {bad}" if bad else ""))
    if result.deviations:
        print(f"  deviations  {len(result.deviations)}:")
        for d in result.deviations:
            terms = f" [{', '.join(d.terms)}]" if d.terms else ""
            print(f"    - {d.feature}{terms}: {d.why} Expected effect: {d.expected_effect}")
    else:
        print("  deviations  none")
