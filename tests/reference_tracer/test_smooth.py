"""Smooth triangles in the reference tracer (reference_tracer/smooth.py, pack.py; README "Smooth patches"):
the interpolation rule at its corners, centre and degenerate case, the packing (unit per-vertex normals, flat
scenes untouched), and renders that agree with the pixel trace in both precisions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import reference_tracer as rt
from harness.scene import load_scene
from reference_tracer import smooth
from reference_tracer.pack import SMOOTH_POLYGON, pack_scene
from reference_tracer.pixel_trace import plain, trace_pixel

ROOT = Path(__file__).resolve().parents[2]
smooth_normal = plain(smooth.smooth_normal)  # a device function: called from Python only as plain code
TRI = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
VN = np.array([[0.0, 0.0, 3.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])


def tables(vn: np.ndarray = VN) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    unit = vn / np.linalg.norm(vn, axis=1, keepdims=True)
    return TRI, np.array([[0, 1, 2]], np.int32), unit.reshape(1, 9)


@pytest.mark.parametrize("corner", [0, 1, 2])
def test_a_corner_has_its_unit_vertex_normal(corner: int) -> None:
    got = smooth_normal(*tables(), 0, tuple(TRI[corner]), (0.0, 0.0, 1.0))
    want = VN[corner] / np.linalg.norm(VN[corner])
    assert np.allclose(got, want, rtol=0, atol=1e-15)


def test_the_centre_is_the_normalised_mean_of_the_unit_normals() -> None:
    unit = VN / np.linalg.norm(VN, axis=1, keepdims=True)
    want = unit.mean(axis=0) / np.linalg.norm(unit.mean(axis=0))
    got = smooth_normal(*tables(), 0, tuple(TRI.mean(axis=0)), (0.0, 0.0, 1.0))
    assert np.allclose(got, want, rtol=0, atol=1e-15)
    raw = VN.mean(axis=0) / np.linalg.norm(VN.mean(axis=0))  # interpolating the raw normals differs
    assert not np.allclose(got, raw, atol=1e-3)


def test_a_vanishing_sum_gives_the_geometric_normal() -> None:
    vn = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    mid = tuple((TRI[0] + TRI[1]) / 2)  # halfway between the two opposite normals: the sum is zero
    assert smooth_normal(*tables(vn), 0, mid, (0.0, 0.0, 1.0)) == (0.0, 0.0, 1.0)


def _quad(normals: Any) -> dict[str, Any]:
    obj: dict[str, Any] = {"type": "polygon", "material": "m",
                           "vertices": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]}
    if normals is not None:
        obj["normals"] = normals
    return {"scene": {"max_depth": 2, "ambient": [0.1, 0.1, 0.1]},
            "camera": {"eye": [0, 0.3, 4], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov": 45, "width": 24,
                       "height": 18},
            "light": [{"position": [2, 3, 4], "intensity": [1, 1, 1]}],
            "material": {"m": {"color": [0.8, 0.4, 0.2], "kd": 0.6, "ks": 0.4, "n": 30, "kr": 0.2}},
            "object": [obj]}


def test_packing_flat_scenes_is_untouched_and_smooth_ones_carry_unit_normals() -> None:
    flat = pack_scene(_quad(None))
    assert not flat.smooth and flat.tri_vnormal.shape == (0, 9) and flat.tri_index.shape[0] == 0
    ps = pack_scene(_quad([[0, 0, 2], [0.5, 0, 1], [0, 0, 0.25], [-1, 1, 3]]))
    assert ps.smooth and ps.obj_type[0] == SMOOTH_POLYGON and ps.tri_index.shape[0] == 2
    assert np.allclose(np.linalg.norm(ps.tri_vnormal.reshape(-1, 3), axis=1), 1.0, rtol=0, atol=1e-15)
    assert ps.tri_smooth.all()


def test_geometric_vertex_normals_render_as_the_flat_polygon() -> None:
    flat = rt.render(_quad(None), threads=1).image
    same = rt.render(_quad([[0, 0, 1]] * 4), threads=1).image
    assert np.abs(flat - same).max() <= 1e-12  # N_s = N_g up to the rounding of b0 + b1 + b2 = 1


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_the_canonical_smooth_scene_traces_as_it_renders(precision: str) -> None:
    d = load_scene(ROOT / "scenes" / "smooth-patches.toml").with_camera(width=40, height=30).to_dict()
    img = rt.render(d, precision=precision, threads=1).image
    tol = 1e-12 if precision == "float64" else 1e-6
    for x, y in [(9, 14), (12, 11), (6, 15), (14, 19), (20, 15), (30, 12)]:
        got = np.asarray(trace_pixel(d, x, y, precision=precision).value, np.float64)
        assert np.allclose(got, img[y, x], rtol=tol, atol=tol), (x, y, got, img[y, x])
