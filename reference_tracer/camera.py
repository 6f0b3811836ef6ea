"""The pinhole camera of the scene format.

``w = normalize(look_at − eye)``, ``u = normalize(w × up)``, ``v = u × w``. Pixel ``(px, py)`` (row 0 at the
top) with sub-pixel offsets ``(sx, sy) ∈ (0, 1)²`` looks through

    x = (2(px + sx)/W − 1)·tan(fov/2)·W/H,    y = (1 − 2(py + sy)/H)·tan(fov/2),
    dir = normalize(w + x·u + y·v).

``samples = n`` uses the n×n grid of sub-pixel centres ``s = (i + ½)/n``, box-filtered (their mean).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numba import njit

from reference_tracer.precision import DEVICE_OPTIONS, lit
from reference_tracer.vecmath import Vec, normalize

#: Layout of the packed camera array: eye (0:3), w (3:6), u (6:9), v (9:12), tan(fov/2) (12), W/H (13).
CAMERA_SIZE = 14


def camera_array(camera: Mapping[str, Any], dtype: type[np.floating]) -> np.ndarray:
    """Pack the scene's ``[camera]`` table (basis computed in float64, then cast to ``dtype``)."""
    eye = np.asarray(camera["eye"], np.float64)
    look_at = np.asarray(camera["look_at"], np.float64)
    up = np.asarray(camera.get("up", (0.0, 1.0, 0.0)), np.float64)
    w = look_at - eye
    w /= np.linalg.norm(w)
    u = np.cross(w, up)
    u /= np.linalg.norm(u)
    v = np.cross(u, w)
    tan_half = math.tan(math.radians(float(camera["fov"])) / 2.0)
    aspect = float(camera["width"]) / float(camera["height"])
    return np.concatenate([eye, w, u, v, [tan_half, aspect]]).astype(dtype)


@njit(**DEVICE_OPTIONS)
def primary_direction(cam: np.ndarray, width: int, height: int, fx: float, fy: float) -> Vec:
    """Unit direction through the image point ``(fx, fy) = (px + sx, py + sy)`` (pixel units, row 0 top)."""
    one = lit(1.0, cam)
    two = lit(2.0, cam)
    x = (two * fx / lit(width, cam) - one) * cam[12] * cam[13]
    y = (one - two * fy / lit(height, cam)) * cam[12]
    return normalize((cam[3] + x * cam[6] + y * cam[9],
                      cam[4] + x * cam[7] + y * cam[10],
                      cam[5] + x * cam[8] + y * cam[11]))
