"""Orientation: the generated geometry, projected through its own NFF camera (harness/spd/projection.py,
right-handed, up as the file says), lies where SPD's own pictures (docs/*.png, as 64 × 64 masks in
fixtures/spd-masks.npz) have it — and a mirrored picture (left–right or up–down) fits worse, so a mirrored
generator or camera fails. Plus one feature each where the picture names a side: the teapot's spout left and
handle right, the white gear's top face where SPD's white pixels are."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness import spd
from harness.spd.projection import Camera, coverage, parse

MASKS = np.load(Path(__file__).parent / "fixtures" / "spd-masks.npz")
#: database → (size rendered, primitive kinds that are SPD's foreground, least IoU with SPD's mask). Sizes:
#: the picture's own where the outline depends on it (rings' layers, gears' cube is the same at any size),
#: smaller where it does not. IoU floors sit ≈0.05 under the measured values (balls 0.41 and rings 0.39 are
#: low because SPD's masks there come from colour — silver spheres on a yellow floor, saturated rings on a
#: white wall — and reflections blur them).
CASES = {"balls": (3, "s", 0.35), "gears": (2, "scp", 0.9), "mount": (4, "scp", 0.78), "rings": (7, "cs", 0.33),
         "teapot": (4, "scp", 0.9), "tetra": (4, "scp", 0.75), "tree": (7, "scp", 0.85)}
#: how much better than either mirror image ours must fit (the closest measured margin: balls, 0.06)
MARGIN = 0.02


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum()) / max(int((a | b).sum()), 1)


@pytest.mark.parametrize("name", list(CASES))
def test_projection_fits_spds_picture_better_than_its_mirrors(name: str) -> None:
    size, kinds, floor = CASES[name]
    theirs = np.unpackbits(MASKS[name])[:64 * 64].reshape(64, 64).astype(bool)
    ours = coverage(parse(spd.generate(name, size)), 64, kinds)
    fit = _iou(ours, theirs)
    assert fit >= floor, f"{name}: IoU {fit:.3f} with SPD's picture"
    for label, mirrored in (("left-right", ours[:, ::-1]), ("up-down", ours[::-1])):
        assert fit >= _iou(mirrored, theirs) + MARGIN, f"{name}: the {label} mirror fits as well"


def test_teapot_spout_left_handle_right_lid_up() -> None:
    pic = parse(spd.generate("teapot", 4))
    pts = np.concatenate([p for kind, _, p in pic.prims if kind == "p" and len(p) == 3])
    xy, _ = Camera.of(pic).project(pts)
    spout, handle, knob = xy[pts[:, 0] > 2.6].mean(0), xy[pts[:, 0] < -2.4].mean(0), xy[pts[:, 2] > 2.9].mean(0)
    assert spout[0] < -0.5 and handle[0] > 0.3  # SPD docs/teapot.png: spout at the left edge, handle right
    assert knob[1] > 0.5 and abs(knob[0]) < 0.1


def test_white_gear_where_spds_white_pixels_are() -> None:
    # SPD docs/gears.png: its near-white pixels (min channel > 245) have their centroid at (0.134, 0.102) in
    # screen coordinates ([-1, 1]², +y up) — the top face of the one white gear of the top layer.
    pic = parse(spd.generate("gears", 4))
    white_tops = [p for kind, color, p in pic.prims
                  if kind == "p" and color == (1.0, 1.0, 1.0) and len(p) == 144 and p[0, 2] == 1.0]
    assert len(white_tops) == 1
    u, v = Camera.of(pic).project(white_tops[0])[0].mean(0)
    assert abs(u - 0.134) < 0.02 and abs(v - 0.102) < 0.02
