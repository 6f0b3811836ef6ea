"""The stability suite's scene families, written as ordinary scenes (validated by :mod:`harness.scene`).

Every generator returns a :class:`~harness.scene.Scene` built with :func:`~harness.scene.scene_from_dict`, so the
scene passes the same validation as a file and :func:`write_scene` writes it as a TOML scene file that any engine
(and ``rtbench render``) can run. Shading is chosen so that the expectation is analytic:

* **shadow scene** (scale and translation sweeps): a sphere (c = (0, 1, 0), r = 0.5) over the plane y = 0 under
  one point light L = (5, 5, 0), ambient 0, diffuse only (``kd``, no ``ks``/``kr``/``kt``), ``max_depth`` 1,
  attenuation (1, 0, 0) so that ``f_att ≡ 1`` at every scale (no attenuation applies, so the light intensity is
  not rescaled; ``physical_falloff=True`` multiplies it by s² for engines with an inverse-square point light).
  Every length (eye, look_at, centres, radius, plane point, light) becomes ``s·x + T``.
* **flat scenes** (coverage, silhouette, planes, coplanar, cracks, refraction backdrop): materials with
  ``ka = 1, kd = 0`` under ambient ``I_a = 1`` and no light, so a hit pixel is exactly ``O_d`` and a miss is the
  background: coverage is a pixel count.
* **ray-attenuation scene** (segment length sweep): a mirror plane z = 0 (kr = 1, no local shading), the eye at
  z = s/2 looking down at it, and a flat ambient backdrop plane z = s facing it (behind the eye, seen only in the
  mirror), ``ray_attenuation`` :data:`RAY_ATTENUATION` fixed: the mirror ray's segment is s/|d_z|, so s from
  1e-6 to 1e6 takes w(d) from 1 − 1e-7 down to ~1e-11 (pixel = w(d)·O_back, no cancellation).
* **degenerate inputs** are TOML *text* (NaN and inf are TOML literals) that validation must reject.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harness.scene import Scene, scene_from_dict

Vec3 = tuple[float, float, float]

#: The shadow scene at scale 1 (scene units).
SHADOW_SPHERE_CENTER: Vec3 = (0.0, 1.0, 0.0)
SHADOW_SPHERE_RADIUS = 0.5
SHADOW_LIGHT: Vec3 = (5.0, 5.0, 0.0)
SHADOW_EYE: Vec3 = (0.0, 3.0, 5.0)
SHADOW_LOOK_AT: Vec3 = (-0.7, 0.4, 0.0)
#: The smallest feature of the shadow scene: the sphere–plane gap (0.5 at scale 1).
SHADOW_GAP = SHADOW_SPHERE_CENTER[1] - SHADOW_SPHERE_RADIUS
#: Direction along which the translation sweep moves the scene: T = distance · TRANSLATION_DIR.
TRANSLATION_DIR: Vec3 = (1.0 / math.sqrt(3.0), 1.0 / math.sqrt(3.0), 1.0 / math.sqrt(3.0))

FLAT_SPHERE = (1.0, 0.6, 0.2)
FLAT_PLANE = (0.2, 0.9, 0.3)
FLAT_BACK = (0.9, 0.2, 0.2)
BACKGROUND = (0.05, 0.1, 0.6)


def _lin(p: Sequence[float], s: float, t: Sequence[float]) -> list[float]:
    return [s * p[0] + t[0], s * p[1] + t[1], s * p[2] + t[2]]


def _flat(color: Sequence[float]) -> dict[str, Any]:
    return {"color": list(color), "ka": 1.0, "kd": 0.0, "ks": 0.0, "kr": 0.0, "kt": 0.0}


def _name(prefix: str, x: float) -> str:
    """A scene name in [a-z0-9-]+ for a parameter value: 1e-06 → ``m6``-style exponents."""
    if x == 0:
        return f"{prefix}-0"
    e = math.log10(abs(x))
    if abs(e - round(e)) < 1e-9:
        k = int(round(e))
        return f"{prefix}-1e{'m' if k < 0 else 'p'}{abs(k)}"
    return f"{prefix}-" + f"{x:.3g}".replace(".", "d").replace("-", "m").replace("+", "p")


def shadow_scene(
    scale: float = 1.0,
    translation: float = 0.0,
    width: int = 64,
    height: int = 48,
    physical_falloff: bool = False,
) -> Scene:
    """The sphere-over-plane shadow scene scaled by ``scale`` and moved ``translation`` from the origin.

    Lengths become ``s·x + T`` with ``T = translation · TRANSLATION_DIR``; the plane normal stays (0, 1, 0).
    Diffuse Lambert shading: ``I = kd O_d (N·L) I_p`` where lit, 0 in the cast shadow (ambient 0).
    """
    s = float(scale)
    t = tuple(translation * k for k in TRANSLATION_DIR)
    name = _name("stab-scale", s) if translation == 0 else _name("stab-move", translation)
    intensity = s * s if physical_falloff else 1.0
    d = {
        "scene": {
            "name": name,
            "max_depth": 1,
            "ambient": [0.0, 0.0, 0.0],
            "background": [0.0, 0.0, 0.0],
            "description": f"sphere over plane, one light, scale {s:g}, moved {translation:g} from the "
            "origin; diffuse only",
        },
        "camera": {
            "eye": _lin(SHADOW_EYE, s, t),
            "look_at": _lin(SHADOW_LOOK_AT, s, t),
            "up": [0.0, 1.0, 0.0],
            "fov": 45.0,
            "width": width,
            "height": height,
            "samples": 1,
        },
        "light": [
            {
                "position": _lin(SHADOW_LIGHT, s, t),
                "intensity": [intensity] * 3,
                "attenuation": [1.0, 0.0, 0.0],
            }
        ],
        "material": {
            "ball": {"color": [0.9, 0.5, 0.3], "ka": 0.0, "kd": 0.8, "ks": 0.0, "kr": 0.0, "kt": 0.0},
            "floor": {"color": [0.8, 0.8, 0.8], "ka": 0.0, "kd": 0.8, "ks": 0.0, "kr": 0.0, "kt": 0.0},
        },
        "object": [
            {
                "type": "sphere",
                "center": _lin(SHADOW_SPHERE_CENTER, s, t),
                "radius": s * SHADOW_SPHERE_RADIUS,
                "material": "ball",
            },
            {
                "type": "plane",
                "point": _lin((0.0, 0.0, 0.0), s, t),
                "normal": [0.0, 1.0, 0.0],
                "material": "floor",
            },
        ],
    }
    return scene_from_dict(d, f"<{name}>")


@dataclass(frozen=True)
class CoverageGeometry:
    """A sphere of radius ``r`` at distance ``D`` on the optical axis, seen with a disc of ``radius_px`` pixels."""

    r: float
    D: float
    radius_px: float
    width: int
    height: int

    @property
    def tan_alpha(self) -> float:
        """tan of the angular radius: r / √(D² − r²)."""
        return self.r / math.sqrt((self.D - self.r) * (self.D + self.r))

    @property
    def fov_deg(self) -> float:
        """Vertical fov so that the silhouette disc has ``radius_px`` pixels: tan(fov/2) = tan α · H / (2 R_px)."""
        return math.degrees(2.0 * math.atan(self.tan_alpha * self.height / (2.0 * self.radius_px)))


#: Disc radius in pixels for the coverage scenes (no pixel centre lies within 0.15 px of the circle; the lattice
#: count 332 differs from the disc area πR² = 331.998 by 0.0005 %).
COVERAGE_RADIUS_PX = 10.28
COVERAGE_SIZE = (48, 48)


def coverage_scene(
    r: float, D: float, radius_px: float = COVERAGE_RADIUS_PX, size: tuple[int, int] = COVERAGE_SIZE
) -> tuple[Scene, CoverageGeometry]:
    """A flat-shaded sphere of radius ``r`` centred at (0, 0, −D), camera at the origin looking along −z."""
    w, h = size
    g = CoverageGeometry(r=r, D=D, radius_px=radius_px, width=w, height=h)
    name = f"stab-cover-r{_name('', r)[1:]}-d{_name('', D)[1:]}".replace("--", "-")
    d = {
        "scene": {
            "name": name,
            "max_depth": 1,
            "ambient": [1.0, 1.0, 1.0],
            "background": list(BACKGROUND),
            "description": f"sphere r = {r:g} at distance {D:g} (r/D = {r / D:g}), disc of {radius_px} px",
        },
        "camera": {
            "eye": [0.0, 0.0, 0.0],
            "look_at": [0.0, 0.0, -1.0],
            "up": [0.0, 1.0, 0.0],
            "fov": g.fov_deg,
            "width": w,
            "height": h,
            "samples": 1,
        },
        "material": {"flat": _flat(FLAT_SPHERE)},
        "object": [{"type": "sphere", "center": [0.0, 0.0, -D], "radius": r, "material": "flat"}],
    }
    return scene_from_dict(d, f"<{name}>"), g


#: Silhouette scene: unit sphere at the origin seen from (0, 0, SILHOUETTE_DISTANCE).
SILHOUETTE_DISTANCE = 10.0


def silhouette_scene(span_rel: float, width: int = 64, height: int = 8) -> Scene:
    """Camera aimed along the ray tangent to a unit sphere; the image spans perpendicular distances
    p ∈ r·(1 ± span_rel) horizontally (left half hits, right half misses).

    The tangent ray from E = (0, 0, D) leaves at angle α = asin(r/D) from the −z axis; p(φ) = D sin(α + φ), so
    a half-width of ``span_rel`` in p is a half-angle φ = span_rel·r / (D cos α).
    """
    D = SILHOUETTE_DISTANCE
    alpha = math.asin(1.0 / D)
    half_angle = span_rel / (D * math.cos(alpha))
    fov = math.degrees(2.0 * math.atan(math.tan(half_angle) * height / width))
    look = (math.sin(alpha), 0.0, D - math.cos(alpha))
    name = _name("stab-silhouette", span_rel)
    d = {
        "scene": {
            "name": name,
            "max_depth": 1,
            "ambient": [1.0, 1.0, 1.0],
            "background": list(BACKGROUND),
            "description": f"grazing rays at the silhouette of a unit sphere, p = r(1 ± {span_rel:g})",
        },
        "camera": {
            "eye": [0.0, 0.0, D],
            "look_at": list(look),
            "up": [0.0, 1.0, 0.0],
            "fov": fov,
            "width": width,
            "height": height,
            "samples": 1,
        },
        "material": {"flat": _flat(FLAT_SPHERE)},
        "object": [{"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 1.0, "material": "flat"}],
    }
    return scene_from_dict(d, f"<{name}>")


#: Refraction-exit scene: glass sphere (r = 1, ior 1.5) at the origin, backdrop square at z = −4 (half side 1.5).
REFRACTION_IOR = 1.5
BACKDROP_Z = -4.0
BACKDROP_HALF = 1.5


#: ``[scene] ray_attenuation`` of the ray-attenuation family: all three terms matter somewhere in the sweep.
RAY_ATTENUATION: Vec3 = (1.0, 0.1, 0.02)


def ray_attenuation_scene(segment: float = 1.0, width: int = 48, height: int = 36) -> Scene:
    """A mirror reflecting a flat backdrop over a segment of ``segment``/|d_z| (module docstring)."""
    s = float(segment)
    name = _name("stab-rayatt", s)
    d = {
        "scene": {"name": name, "max_depth": 2, "ambient": [1.0, 1.0, 1.0], "background": list(BACKGROUND),
                  "description": f"mirror rays attenuated over segments of {s:g}/|d_z|",
                  "ray_attenuation": list(RAY_ATTENUATION)},
        "camera": {"eye": [0.0, 0.0, 0.5 * s], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                   "width": width, "height": height, "samples": 1},
        "material": {"mirror": {"color": [1.0, 1.0, 1.0], "ka": 0.0, "kd": 0.0, "ks": 0.0, "kr": 1.0,
                                "kt": 0.0},
                     "back": _flat(FLAT_BACK)},
        "object": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "material": "mirror"},
                   {"type": "plane", "point": [0.0, 0.0, s], "normal": [0.0, 0.0, -1.0], "material": "back"}],
    }
    return scene_from_dict(d, f"<{name}>")


#: The smooth patch's corners (× scale) and its raw vertex normals (unequal lengths: an engine must normalise
#: each), and the light (× scale): N_s·L stays ≥ 0.5 over the whole patch, so every pixel is lit.
SMOOTH_CORNERS = ((-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (1.0, 1.0, 0.0), (-1.0, 1.0, 0.0))
SMOOTH_NORMALS = ((-0.3, -0.3, 1.0), (0.8, -0.4, 2.0), (0.1, 0.2, 0.5), (-0.6, 0.9, 3.0))
SMOOTH_LIGHT = (0.5, 0.8, 4.0)
#: The grazing view: the camera low over the patch on −y; the vertex normals lean towards +y (away from it), so
#: on the far part of the patch N_s·V < 0 while N_g·V > 0 (a shading normal facing away at a silhouette).
GRAZING_EYE = (0.0, -2.4, 0.55)
GRAZING_NORMALS = ((0.0, 0.2, 1.0), (0.1, 0.3, 2.0), (0.0, 4.0, 0.6), (-0.1, 3.0, 0.2))
GRAZING_LIGHT = (0.4, -3.0, 0.35)


def smooth_patch_scene(scale: float = 1.0, width: int = 48, height: int = 36, grazing: bool = False) -> Scene:
    """A smooth quad (``normals``: two canonical triangles) of half-size ``scale`` in z = 0 filling the view
    from z = 2·scale, lit by one point light at ``SMOOTH_LIGHT``·scale, diffuse only (kd = 1, white): every
    pixel is ``N_s·L`` of the interpolated normal, the same image at every scale. ``grazing``: seen from
    ``GRAZING_EYE``·scale with ``GRAZING_NORMALS`` and ``GRAZING_LIGHT``: N_s turns away from the viewer on
    the far part (flipped by its own sign, README "Smooth patches"), the background above the patch."""
    s = float(scale)
    name = _name("stab-smooth-grazing" if grazing else "stab-smooth", s)
    eye = [c * s for c in GRAZING_EYE] if grazing else [0.0, 0.0, 2.0 * s]
    d = {
        "scene": {"name": name, "max_depth": 1, "ambient": [0.0, 0.0, 0.0], "background": list(BACKGROUND),
                  "description": f"a smooth-shaded quad at scale {s:g}"},
        "camera": {"eye": eye, "look_at": [0.0, 0.3 * s if grazing else 0.0, 0.0],
                   "up": [0.0, 0.0, 1.0] if grazing else [0.0, 1.0, 0.0], "fov": 40.0,
                   "width": width, "height": height, "samples": 1},
        "light": [{"position": [c * s for c in (GRAZING_LIGHT if grazing else SMOOTH_LIGHT)],
                   "intensity": [1.0, 1.0, 1.0]}],
        "material": {"patch": {"color": [1.0, 1.0, 1.0], "ka": 0.0, "kd": 1.0, "ks": 0.0, "kr": 0.0, "kt": 0.0}},
        "object": [{"type": "polygon", "vertices": [[c * s for c in v] for v in SMOOTH_CORNERS],
                    "normals": [list(n) for n in (GRAZING_NORMALS if grazing else SMOOTH_NORMALS)],
                    "material": "patch"}],
    }
    return scene_from_dict(d, f"<{name}>")


def refraction_scene(scale: float = 1.0, width: int = 48, height: int = 48) -> Scene:
    """A clear glass sphere (kt = 1, no local shading) in front of a flat square backdrop.

    A pixel is the backdrop colour when its ray, refracted in and out of the sphere (Snell, eta 1/ior then ior),
    hits the square, and the background otherwise; ``max_depth`` 4 covers primary → inside → exit → backdrop.
    """
    s = float(scale)
    half = BACKDROP_HALF
    square = [
        [-half, -half, BACKDROP_Z],
        [half, -half, BACKDROP_Z],
        [half, half, BACKDROP_Z],
        [-half, half, BACKDROP_Z],
    ]
    name = _name("stab-refract", s)
    d = {
        "scene": {
            "name": name,
            "max_depth": 4,
            "ambient": [1.0, 1.0, 1.0],
            "background": list(BACKGROUND),
            "description": f"rays leaving a glass sphere from inside, scale {s:g}",
        },
        "camera": {
            "eye": [0.0, 0.0, 6.0 * s],
            "look_at": [0.0, 0.0, 0.0],
            "up": [0.0, 1.0, 0.0],
            "fov": 25.0,
            "width": width,
            "height": height,
            "samples": 1,
        },
        "material": {
            "glass": {
                "color": [1.0, 1.0, 1.0],
                "ka": 0.0,
                "kd": 0.0,
                "ks": 0.0,
                "kr": 0.0,
                "kt": 1.0,
                "ior": REFRACTION_IOR,
            },
            "back": _flat(FLAT_BACK),
        },
        "object": [
            {"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": s, "material": "glass"},
            {"type": "polygon", "vertices": [[s * c for c in v] for v in square], "material": "back"},
        ],
    }
    return scene_from_dict(d, f"<{name}>")


TIR_IOR = 1.5
TIR_EYE: Vec3 = (0.0, -1.0, 0.0)
TIR_FLOOR_Y = -2.0


def tir_scene(half_span_rad: float = 1e-6, width: int = 64, height: int = 8) -> Scene:
    """Rays inside glass (below the plane y = 0, normal +y, ior 1.5) meeting it within ±``half_span_rad`` of the
    critical angle θc = asin(1/ior); the image columns sweep the incidence angle θc + atan(x).

    TIR (ior·sin θ > 1): the kt-weighted mirror ray goes down to the flat floor y = −2 (its colour);
    otherwise the refracted ray leaves upwards into nothing (the background). Rays travel *with* the plane's
    normal, so they are leaving the glass (eta = ior) by the lecture convention.
    """
    theta_c = math.asin(1.0 / TIR_IOR)
    fov = math.degrees(2.0 * math.atan(math.tan(half_span_rad) * height / width))
    e = TIR_EYE
    look = (e[0] + math.sin(theta_c), e[1] + math.cos(theta_c), e[2])
    d = {
        "scene": {
            "name": "stab-tir",
            "max_depth": 3,
            "ambient": [1.0, 1.0, 1.0],
            "background": list(BACKGROUND),
            "description": f"total internal reflection within ±{half_span_rad:g} rad of the critical angle",
        },
        "camera": {
            "eye": list(e),
            "look_at": list(look),
            "up": [0.0, 0.0, 1.0],
            "fov": fov,
            "width": width,
            "height": height,
            "samples": 1,
        },
        "material": {
            "glass": {
                "color": [1.0, 1.0, 1.0],
                "ka": 0.0,
                "kd": 0.0,
                "ks": 0.0,
                "kr": 0.0,
                "kt": 1.0,
                "ior": TIR_IOR,
            },
            "floor": _flat(FLAT_PLANE),
        },
        "object": [
            {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "glass"},
            {
                "type": "plane",
                "point": [0.0, TIR_FLOOR_Y, 0.0],
                "normal": [0.0, 1.0, 0.0],
                "material": "floor",
            },
        ],
    }
    return scene_from_dict(d, "<stab-tir>")


def plane_view_scene(height_above: float, width: int = 64, height: int = 49) -> Scene:
    """A camera looking exactly along the plane y = 0 from height ``height_above`` (0 = eye in the plane).

    ``height`` is odd, so the middle row's rays are exactly parallel to the plane (d·n = 0): it and every row
    above must be background; every row below sees the plane (flat colour).
    """
    h0 = float(height_above)
    name = "stab-plane-eye-in-plane" if h0 == 0 else _name("stab-plane-along", h0)
    d = {
        "scene": {
            "name": name,
            "max_depth": 1,
            "ambient": [1.0, 1.0, 1.0],
            "background": list(BACKGROUND),
            "description": f"camera looking exactly along a plane from height {h0:g}",
        },
        "camera": {
            "eye": [0.0, h0, 0.0],
            "look_at": [0.0, h0, -1.0],
            "up": [0.0, 1.0, 0.0],
            "fov": 40.0,
            "width": width,
            "height": height,
            "samples": 1,
        },
        "material": {"flat": _flat(FLAT_PLANE)},
        "object": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "flat"}],
    }
    return scene_from_dict(d, f"<{name}>")


def coplanar_scene(delta: float, width: int = 64, height: int = 48) -> Scene:
    """Two overlapping squares in the floor plane: ``back`` at y = 0 (x, z ∈ [−1, 1]) and ``front`` at y = δ
    (x, z ∈ [−0.5, 1.5]), seen from (0, 3, 4). δ > 0: the overlap must show ``front``; δ = 0 (coplanar): every
    overlap pixel must show one of the two (no hole), the mix is reported."""
    back = [[-1.0, 0.0, -1.0], [-1.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 0.0, -1.0]]
    front = [[-0.5, delta, -0.5], [-0.5, delta, 1.5], [1.5, delta, 1.5], [1.5, delta, -0.5]]
    name = "stab-coplanar" if delta == 0 else _name("stab-near-coplanar", delta)
    d = {
        "scene": {
            "name": name,
            "max_depth": 1,
            "ambient": [1.0, 1.0, 1.0],
            "background": list(BACKGROUND),
            "description": f"two overlapping squares {delta:g} apart",
        },
        "camera": {
            "eye": [0.0, 3.0, 4.0],
            "look_at": [0.25, 0.0, 0.25],
            "up": [0.0, 1.0, 0.0],
            "fov": 40.0,
            "width": width,
            "height": height,
            "samples": 1,
        },
        "material": {"back": _flat(FLAT_BACK), "front": _flat(FLAT_PLANE)},
        "object": [
            {"type": "polygon", "vertices": back, "material": "back"},
            {"type": "polygon", "vertices": front, "material": "front"},
        ],
    }
    return scene_from_dict(d, f"<{name}>")


def octahedron_faces(center: Sequence[float] = (0.0, 0.0, 0.0), size: float = 1.0) -> list[list[list[float]]]:
    """The 8 outward-facing triangles of the octahedron with vertices c ± size·e_i (shared edges and vertices)."""
    c = center
    px, nx = [c[0] + size, c[1], c[2]], [c[0] - size, c[1], c[2]]
    py, ny = [c[0], c[1] + size, c[2]], [c[0], c[1] - size, c[2]]
    pz, nz = [c[0], c[1], c[2] + size], [c[0], c[1], c[2] - size]
    faces = []
    for a, b in ((px, py), (py, nx), (nx, ny), (ny, px)):
        faces.append([a, b, pz])  # counter-clockwise seen from +z: outward
        faces.append([b, a, nz])
    return faces


def cube_faces(size: float = 1.0) -> list[list[list[float]]]:
    """The 6 outward-facing quads of the cube [−size, size]³."""
    s = size
    return [
        [[s, -s, -s], [s, s, -s], [s, s, s], [s, -s, s]],
        [[-s, -s, -s], [-s, -s, s], [-s, s, s], [-s, s, -s]],
        [[-s, s, -s], [-s, s, s], [s, s, s], [s, s, -s]],
        [[-s, -s, -s], [s, -s, -s], [s, -s, s], [-s, -s, s]],
        [[-s, -s, s], [s, -s, s], [s, s, s], [-s, s, s]],
        [[-s, -s, -s], [-s, s, -s], [s, s, -s], [s, -s, -s]],
    ]


def crack_scene(kind: str, translation: float = 0.0, size: int = 49) -> Scene:
    """A closed polygon surface (``"octahedron"``: 8 triangles; ``"cube"``: 6 quads) in flat colour.

    Octahedron: camera on the +z axis with an odd image, so the middle row and column of rays lie exactly in the
    planes x = 0 and y = 0 that hold four shared edges, and the centre ray hits the shared vertex (0, 0, 1).
    Cube: seen along its body diagonal, the centre ray hits the vertex shared by three quads.
    A background pixel inside the silhouette is a crack.
    """
    t = [translation * k for k in TRANSLATION_DIR]
    if kind == "octahedron":
        faces = octahedron_faces()
        eye, fov, up = [0.0, 0.0, 5.0], 28.0, [0.0, 1.0, 0.0]
    elif kind == "cube":
        faces = cube_faces()
        eye, fov, up = [5.0, 5.0, 5.0], 30.0, [0.0, 1.0, 0.0]
    else:
        raise ValueError(f"unknown crack surface {kind!r}; expected 'octahedron' or 'cube'")
    faces = [[[v[i] + t[i] for i in range(3)] for v in f] for f in faces]
    name = f"stab-crack-{kind}" + ("" if translation == 0 else _name("", translation))
    d = {
        "scene": {
            "name": name,
            "max_depth": 1,
            "ambient": [1.0, 1.0, 1.0],
            "background": list(BACKGROUND),
            "description": f"closed {kind} of polygons sharing edges and vertices, moved {translation:g}",
        },
        "camera": {
            "eye": [eye[i] + t[i] for i in range(3)],
            "look_at": list(t),
            "up": up,
            "fov": fov,
            "width": size,
            "height": size,
            "samples": 1,
        },
        "material": {"flat": _flat(FLAT_SPHERE)},
        "object": [{"type": "polygon", "vertices": f, "material": "flat"} for f in faces],
    }
    return scene_from_dict(d, f"<{name}>")


# ---------------------------------------------------------------------------------------------------------
# Open cylinders (issue 26): seen along the axis from outside, and at grazing incidence

#: The axis view: the cylinder r = s spans z ∈ [−CYL_NEAR·s, −CYL_FAR·s] on the camera's axis (eye-relative), so
#: the eye sees its inside wall where 1/CYL_FAR < tan θ < 1/CYL_NEAR (θ from the axis): an annulus, through
#: whose hole the far open end shows the background.
CYL_NEAR, CYL_FAR = 2.0, 6.0
CYL_AXIS_FOV = 70.0  # tan 35° = 0.70 > 1/CYL_NEAR: the whole annulus is in view


def cylinder_axis_scene(scale: float = 1.0, translation: float = 0.0, size: int = 48) -> Scene:
    """A flat-colour open cylinder of radius ``scale`` seen along its axis from outside (module constants), the
    whole scene moved ``translation`` along TRANSLATION_DIR."""
    t = [translation * k for k in TRANSLATION_DIR]
    name = f"stab-cyl-axis{_name('', scale)}" + ("" if translation == 0 else f"-t{_name('', translation)[1:]}")
    d = {
        "scene": {"name": name.replace("--", "-"), "max_depth": 1, "ambient": [1.0, 1.0, 1.0],
                  "background": list(BACKGROUND),
                  "description": f"open cylinder r = {scale:g} along the view axis, moved {translation:g}"},
        "camera": {"eye": list(t), "look_at": [t[0], t[1], t[2] - scale], "up": [0.0, 1.0, 0.0],
                   "fov": CYL_AXIS_FOV, "width": size, "height": size, "samples": 1},
        "material": {"flat": _flat(FLAT_SPHERE)},
        "object": [{"type": "cylinder", "base": [t[0], t[1], t[2] - CYL_NEAR * scale],
                    "apex": [t[0], t[1], t[2] - CYL_FAR * scale], "radius": scale, "material": "flat"}],
    }
    return scene_from_dict(d, f"<{name}>")


def cylinder_grazing_scene(span_rel: float, width: int = 64, height: int = 8) -> Scene:
    """Camera aimed along the ray tangent to a unit open cylinder (axis y, height ±10) from distance
    SILHOUETTE_DISTANCE; the columns span perpendicular distances r·(1 ± span_rel) from the axis (left half
    hits, right half misses), as :func:`silhouette_scene` does for the sphere."""
    D, r = SILHOUETTE_DISTANCE, 1.0
    alpha = math.asin(r / D)
    phi = span_rel * r / (D * math.cos(alpha))
    look = [-math.sin(alpha), 0.0, -math.cos(alpha)]
    tan_half_h = math.tan(phi)
    fov = math.degrees(2.0 * math.atan(tan_half_h * height / width))
    name = f"stab-cyl-grazing{_name('', span_rel)}".replace("--", "-")
    d = {
        "scene": {"name": name, "max_depth": 1, "ambient": [1.0, 1.0, 1.0], "background": list(BACKGROUND),
                  "description": f"rays tangent to an open cylinder within r(1 ± {span_rel:g})"},
        "camera": {"eye": [0.0, 0.0, D], "look_at": [look[0], 0.0, D + look[2]], "up": [0.0, 1.0, 0.0],
                   "fov": fov, "width": width, "height": height, "samples": 1},
        "material": {"flat": _flat(FLAT_SPHERE)},
        "object": [{"type": "cylinder", "base": [0.0, -10.0, 0.0], "apex": [0.0, 10.0, 0.0], "radius": r,
                    "material": "flat"}],
    }
    return scene_from_dict(d, f"<{name}>")


# ---------------------------------------------------------------------------------------------------------
# Degenerate input (TOML text: validation must raise SceneError naming the field)

_DEGENERATE_BASE = """\
[scene]
name = "stab-degenerate"
max_depth = 1

[camera]
eye = [0.0, 0.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov = {fov}
width = 8
height = 6

[[light]]
position = {light}
intensity = [1.0, 1.0, 1.0]

[material.m]
color = [1.0, 1.0, 1.0]

[[object]]
{obj}
material = "m"
"""

_SPHERE = 'type = "sphere"\ncenter = {center}\nradius = {radius}'
_POLY = 'type = "polygon"\nvertices = {verts}'
_PLANE = 'type = "plane"\npoint = [0.0, 0.0, 0.0]\nnormal = {normal}'


@dataclass(frozen=True)
class DegenerateInput:
    """One invalid scene: its TOML text and the field the SceneError must name."""

    name: str
    text: str
    field: str
    what: str


def _degenerate(
    name: str, field: str, what: str, obj: str, fov: str = "40.0", light: str = "[1.0, 1.0, 5.0]"
) -> DegenerateInput:
    return DegenerateInput(name, _DEGENERATE_BASE.format(fov=fov, light=light, obj=obj), field, what)


def degenerate_inputs() -> list[DegenerateInput]:
    """Zero-area polygons, r = 0, negative r, NaN and inf: each must be rejected by validation."""
    sphere = _SPHERE.format
    return [
        _degenerate("sphere-r-zero", "object[0].radius", "r = 0", sphere(center="[0.0, 0.0, 0.0]", radius="0.0")),
        _degenerate("sphere-r-negative", "object[0].radius", "r < 0", sphere(center="[0.0, 0.0, 0.0]", radius="-1.0")),
        _degenerate("sphere-r-nan", "object[0].radius", "r = NaN", sphere(center="[0.0, 0.0, 0.0]", radius="nan")),
        _degenerate("sphere-r-inf", "object[0].radius", "r = inf", sphere(center="[0.0, 0.0, 0.0]", radius="inf")),
        _degenerate(
            "sphere-center-nan",
            "object[0].center[1]",
            "centre with NaN",
            sphere(center="[0.0, nan, 0.0]", radius="1.0"),
        ),
        _degenerate(
            "sphere-center-inf",
            "object[0].center[2]",
            "centre with -inf",
            sphere(center="[0.0, 0.0, -inf]", radius="1.0"),
        ),
        _degenerate(
            "polygon-collinear",
            "object[0].vertices",
            "zero-area polygon (collinear vertices)",
            _POLY.format(verts="[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]"),
        ),
        _degenerate(
            "polygon-repeated-vertex",
            "object[0].vertices",
            "zero-area polygon (repeated vertex)",
            _POLY.format(verts="[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]]"),
        ),
        _degenerate(
            "polygon-vertex-nan",
            "object[0].vertices[1][0]",
            "polygon vertex with NaN",
            _POLY.format(verts="[[0.0, 0.0, 0.0], [nan, 0.0, 0.0], [1.0, 1.0, 0.0]]"),
        ),
        _degenerate(
            "plane-normal-zero",
            "object[0].normal",
            "zero plane normal",
            _PLANE.format(normal="[0.0, 0.0, 0.0]"),
        ),
        _degenerate(
            "plane-normal-inf",
            "object[0].normal[1]",
            "plane normal with inf",
            _PLANE.format(normal="[0.0, inf, 0.0]"),
        ),
        _degenerate(
            "light-position-nan",
            "light[0].position[0]",
            "light position NaN",
            sphere(center="[0.0, 0.0, 0.0]", radius="1.0"),
            light="[nan, 1.0, 5.0]",
        ),
        _degenerate(
            "camera-fov-nan",
            "camera.fov",
            "fov = NaN",
            sphere(center="[0.0, 0.0, 0.0]", radius="1.0"),
            fov="nan",
        ),
    ]


def write_scene(scene: Scene, directory: Path) -> Path:
    """Write ``scene`` as ``directory/<name>.toml`` (atomic rename); returns the path."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{scene.name}.toml"
    tmp = path.with_suffix(".toml.tmp")
    tmp.write_text(scene.to_toml(), encoding="utf-8")
    tmp.replace(path)
    return path
