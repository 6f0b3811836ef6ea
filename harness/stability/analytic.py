"""Analytic per-pixel expectations for the stability scenes, in float64 and mpmath.

Everything is computed **relative to the eye** (``x − eye`` is exact by Sterbenz's lemma for the nearby values of
a translated scene), with the numerically robust forms below, so the expectation does not depend on where the
scene sits or how large it is. Pixel centres follow docs/TEAM.md exactly::

    x = (2(px+½)/W − 1)·tan(fov/2)·W/H,   y = (1 − 2(py+½)/H)·tan(fov/2),   d = normalize(w + x u + y v)

Forms used (d a unit vector, o the ray origin):

* sphere (Hearn & Baker, *Precision Improvements for Ray/Sphere Intersection*, Ray Tracing Gems ch. 7):
  ``f = o − c``, ``b = −f·d``, ``Δ = r² − |f + b d|²`` (no b² − c cancellation), ``q = b + sign(b)√Δ``,
  roots ``c'/q`` and ``q`` with ``c' = |f|² − r²``;
* plane: ``t = ((q − o)·n) / (d·n)``, a miss when ``d·n = 0``;
* shadow segment P → L against a sphere: blocked iff the perpendicular distance of c from the segment's line is
  below r and the nearest root lies inside (0, |L − P|); its relative margin ``(p⊥ − r)/r`` is recomputed in
  mpmath (50 digits) whenever float64 puts it within 1e-6 of the boundary.

Boundary pixels are excluded: a pixel is *classified* only when the 9 sub-pixel positions at offsets
``{−½, 0, ½}²`` (its corners, edge midpoints and centre) agree on the class, so an engine that samples anywhere
in the pixel is judged only where the answer cannot depend on where it sampled. The extreme-angle scenes
(coverage, silhouette, critical angle) are evaluated exactly in mpmath at the pixel centres instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mpmath
import numpy as np

from harness.scene import Camera, Cylinder, Plane, Scene, Sphere

MP_DPS = 50
#: Sub-pixel offsets (in pixels) whose classes must agree for a pixel to be classified.
SUBSAMPLE_OFFSETS: tuple[tuple[float, float], ...] = tuple(
    (ox, oy) for oy in (-0.5, 0.0, 0.5) for ox in (-0.5, 0.0, 0.5)
)
EXCLUDED = -1  #: class of a boundary pixel (not judged)
EITHER = -2  #: class of a pixel where two outcomes are both correct (exactly coplanar surfaces)

# ---------------------------------------------------------------------------------------------------------
# Camera


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def camera_frame(cam: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(w, u, v, tan(fov/2)) in float64: w = normalize(look_at − eye), u = normalize(w × up), v = u × w."""
    w = _unit(np.subtract(cam.look_at, cam.eye, dtype=np.float64))
    u = _unit(np.cross(w, np.asarray(cam.up, dtype=np.float64)))
    v = np.cross(u, w)
    return w, u, v, math.tan(math.radians(cam.fov) / 2.0)


def primary_dirs(cam: Camera, ox: float = 0.0, oy: float = 0.0) -> np.ndarray:
    """(H, W, 3) unit primary directions through pixel positions (px + ½ + ox, py + ½ + oy)."""
    w, u, v, th = camera_frame(cam)
    W, H = cam.width, cam.height
    x = (2.0 * (np.arange(W) + 0.5 + ox) / W - 1.0) * th * W / H
    y = (1.0 - 2.0 * (np.arange(H) + 0.5 + oy) / H) * th
    d = w[None, None, :] + x[None, :, None] * u[None, None, :] + y[:, None, None] * v[None, None, :]
    return _unit(d)


def _mp_vec(a: Sequence[float]) -> list[mpmath.mpf]:
    return [mpmath.mpf(x) for x in a]


def _mp_dot(a: Sequence[Any], b: Sequence[Any]) -> Any:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _mp_cross(a: Sequence[Any], b: Sequence[Any]) -> list[Any]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _mp_unit(a: Sequence[Any]) -> list[Any]:
    n = mpmath.sqrt(_mp_dot(a, a))
    return [x / n for x in a]


def primary_dirs_mp(cam: Camera) -> list[list[list[Any]]]:
    """Exact (50-digit) unit primary directions through the pixel centres, from the camera's float64 inputs."""
    with mpmath.workdps(MP_DPS):
        eye, look, up = _mp_vec(cam.eye), _mp_vec(cam.look_at), _mp_vec(cam.up)
        w = _mp_unit([look[i] - eye[i] for i in range(3)])
        u = _mp_unit(_mp_cross(w, up))
        v = _mp_cross(u, w)
        th = mpmath.tan(mpmath.radians(mpmath.mpf(cam.fov)) / 2)
        W, H = cam.width, cam.height
        rows = []
        for py in range(H):
            y = (1 - mpmath.mpf(2 * py + 1) / H) * th
            row = []
            for px in range(W):
                x = (mpmath.mpf(2 * px + 1) / W - 1) * th * W / H
                row.append(_mp_unit([w[i] + x * u[i] + y * v[i] for i in range(3)]))
            rows.append(row)
        return rows


# ---------------------------------------------------------------------------------------------------------
# float64 intersections (eye-relative; o is (3,) or broadcastable to d's shape)


def sphere_t(o: np.ndarray, d: np.ndarray, c: np.ndarray, r: float, tmin: float = 0.0) -> np.ndarray:
    """Nearest root t > tmin of |o + t d − c| = r (Hearn–Baker form), +inf on a miss."""
    f = o - c
    b = -np.sum(f * d, axis=-1)
    perp = f + b[..., None] * d
    disc = r * r - np.sum(perp * perp, axis=-1)
    cc = np.sum(f * f, axis=-1) - r * r
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        q = b + np.where(b >= 0, sq, -sq)
        t0 = np.where(q != 0, cc / q, 0.0)
        t1 = q
    lo, hi = np.minimum(t0, t1), np.maximum(t0, t1)
    t = np.where(lo > tmin, lo, np.where(hi > tmin, hi, np.inf))
    return np.where(disc >= 0, t, np.inf)


def plane_t(o: np.ndarray, d: np.ndarray, q: np.ndarray, n: np.ndarray, tmin: float = 0.0) -> np.ndarray:
    """t of the hit with the plane through q with normal n (+inf when parallel or behind)."""
    dn = np.sum(d * n, axis=-1)
    num = np.sum((q - o) * n, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(dn != 0, num / np.where(dn != 0, dn, 1.0), np.inf)
    return np.where(t > tmin, t, np.inf)


def convex_polygon_t(
    o: np.ndarray, d: np.ndarray, verts: np.ndarray, tol: float = 1e-9, tmin: float = 0.0
) -> np.ndarray:
    """t of the hit with a convex planar polygon; the inside test accepts points up to ``tol``·extent outside an
    edge (the analytic expectation must never crack)."""
    n = np.cross(verts[1] - verts[0], verts[2] - verts[0])
    if np.linalg.norm(n) == 0:
        n = np.cross(verts[2] - verts[0], verts[3] - verts[0])
    n = n / np.linalg.norm(n)
    t = plane_t(o, d, verts[0], n, tmin)
    with np.errstate(invalid="ignore"):
        p = o + np.where(np.isfinite(t), t, 0.0)[..., None] * d
    extent = float(np.max(np.linalg.norm(verts - verts[0], axis=-1)))
    inside = np.isfinite(t)
    k = len(verts)
    for i in range(k):
        a, b = verts[i], verts[(i + 1) % k]
        edge_n = np.cross(n, b - a)
        edge_n = edge_n / np.linalg.norm(edge_n)
        inside &= np.sum((p - a) * edge_n, axis=-1) >= -tol * extent
    return np.where(inside, t, np.inf)


def segment_blocked_by_sphere(
    p: np.ndarray, light: np.ndarray, c: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray]:
    """(blocked, relative margin (p⊥ − r)/r) of the segment p → light against the sphere (c, r)."""
    seg = light - p
    length = np.linalg.norm(seg, axis=-1)
    d = seg / length[..., None]
    f = p - c
    b = -np.sum(f * d, axis=-1)
    perp = np.linalg.norm(f + b[..., None] * d, axis=-1)
    margin = (perp - r) / r
    t = sphere_t(p, d, c, r)
    return (perp < r) & (t < length), margin


def segment_blocked_mp(p: Sequence[float], light: Sequence[float], c: Sequence[float], r: float) -> bool:
    """The same shadow test in 50-digit arithmetic on the float64 inputs."""
    with mpmath.workdps(MP_DPS):
        P, L, C, R = _mp_vec(p), _mp_vec(light), _mp_vec(c), mpmath.mpf(r)
        seg = [L[i] - P[i] for i in range(3)]
        length = mpmath.sqrt(_mp_dot(seg, seg))
        d = [x / length for x in seg]
        f = [P[i] - C[i] for i in range(3)]
        b = -_mp_dot(f, d)
        perp = [f[i] + b * d[i] for i in range(3)]
        disc = R * R - _mp_dot(perp, perp)
        if disc < 0:
            return False
        t_near = b - mpmath.sqrt(disc)
        t_far = b + mpmath.sqrt(disc)
        return bool((0 < t_near < length) or (0 < t_far < length))


def ray_sphere_exact(
    o: Sequence[float], d: Sequence[float], c: Sequence[float], r: float, tmin: float = 0.0
) -> mpmath.mpf | None:
    """Exact nearest root t > tmin of the ray o + t d (d as given, not renormalised) with the sphere (c, r),
    computed in 50-digit arithmetic from the float64 inputs; None on a miss."""
    with mpmath.workdps(MP_DPS):
        O, D, C, R = _mp_vec(o), _mp_vec(d), _mp_vec(c), mpmath.mpf(r)
        f = [O[i] - C[i] for i in range(3)]
        a = _mp_dot(D, D)
        b = _mp_dot(f, D)
        cc = _mp_dot(f, f) - R * R
        disc = b * b - a * cc
        if disc < 0:
            return None
        sq = mpmath.sqrt(disc)
        for t in sorted(((-b - sq) / a, (-b + sq) / a)):
            if t > tmin:
                return t
        return None


def ray_plane_exact(
    o: Sequence[float], d: Sequence[float], q: Sequence[float], n: Sequence[float], tmin: float = 0.0
) -> mpmath.mpf | None:
    """Exact t of the ray with the plane through q with normal n; None when parallel or t ≤ tmin."""
    with mpmath.workdps(MP_DPS):
        O, D, Q, N = _mp_vec(o), _mp_vec(d), _mp_vec(q), _mp_vec(n)
        dn = _mp_dot(D, N)
        if dn == 0:
            return None
        t = _mp_dot([Q[i] - O[i] for i in range(3)], N) / dn
        return t if t > tmin else None


# ---------------------------------------------------------------------------------------------------------
# Expectations


@dataclass
class Expectation:
    """Per-pixel expectation. ``classes`` (H, W): a class id, :data:`EXCLUDED` or :data:`EITHER`;
    ``palette``: class id → its exact linear RGB colour (flat scenes); ``expected`` (H, W, 3): the analytic
    value at the pixel centre (shaded scenes); ``extra``: family-specific arrays and figures."""

    classes: np.ndarray
    labels: dict[int, str]
    palette: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    expected: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _only(scene: Scene, kind: type) -> list[Any]:
    return [o for o in scene.objects if isinstance(o, kind)]


def _rel(scene: Scene, p: Sequence[float]) -> np.ndarray:
    return np.subtract(p, scene.camera.eye, dtype=np.float64)


def _agree(per_offset: list[np.ndarray]) -> np.ndarray:
    """The centre class where all sub-pixel classes agree, EXCLUDED elsewhere."""
    stack = np.stack(per_offset)
    centre = per_offset[len(per_offset) // 2]
    return np.where(np.all(stack == centre[None], axis=0), centre, EXCLUDED)


SHADOW_LABELS = {0: "background", 1: "sphere", 2: "plane-lit", 3: "plane-shadow"}


def shadow_expectation(scene: Scene) -> Expectation:
    """Sphere over plane under one light: classes background / sphere / lit plane / shadowed plane, and the
    analytic Lambert value ``kd O_d max(0, N·L̂) f_att I_p`` (0 in the shadow) at every pixel centre.

    ``extra["unshadowed"]``: the plane's Lambert value ignoring the blocker (the value a leaking pixel shows);
    ``extra["n_dot_l"]``: N·L̂ at the centre hit (acne is only judged where N·L̂ ≥ 0.1); ``extra["t"]``: the
    distance from the eye to the centre hit (+inf for the background)."""
    (sph,), (pl,), (light,) = _only(scene, Sphere), _only(scene, Plane), scene.lights
    c, q, n = _rel(scene, sph.center), _rel(scene, pl.point), np.asarray(pl.normal, dtype=np.float64)
    L = _rel(scene, light.position)
    o = np.zeros(3)
    per = []
    centre: dict[str, np.ndarray] = {}
    for ox, oy in SUBSAMPLE_OFFSETS:
        d = primary_dirs(scene.camera, ox, oy)
        ts, tp = sphere_t(o, d, c, sph.radius), plane_t(o, d, q, n)
        cls = np.where(np.isfinite(ts) & (ts <= tp), 1, np.where(np.isfinite(tp), 2, 0))
        pp = np.where(np.isfinite(tp), tp, 0.0)[..., None] * d
        blocked, margin = segment_blocked_by_sphere(pp, L, c, sph.radius)
        cls = np.where((cls == 2) & blocked, 3, cls)
        per.append(cls)
        if (ox, oy) == (0.0, 0.0):
            centre = {"d": d, "ts": ts, "tp": tp, "margin": margin, "cls": cls, "pp": pp}
    classes = _agree(per)
    # certify the centre shadow decisions that float64 puts close to the sphere's edge
    cls_c = centre["cls"]
    for py, px in zip(*np.nonzero(np.isin(cls_c, (2, 3)) & (np.abs(centre["margin"]) < 1e-6)), strict=True):
        blocked_mp = segment_blocked_mp(centre["pp"][py, px], L, c, sph.radius)
        if (cls_c[py, px] == 3) != blocked_mp:
            classes[py, px] = EXCLUDED
    mats = scene.materials
    H, W = cls_c.shape
    expected = np.zeros((H, W, 3))
    unshadowed = np.zeros((H, W, 3))
    n_dot_l = np.zeros((H, W))
    d = centre["d"]
    ip = np.asarray(light.intensity, dtype=np.float64)
    for k, (obj, t) in ((1, (sph, centre["ts"])), (2, (pl, centre["tp"]))):
        mask = np.isin(cls_c, (k, 3)) if k == 2 else cls_c == 1
        if not mask.any():
            continue
        p = np.where(mask, np.where(np.isfinite(t), t, 0.0), 0.0)[..., None] * d
        normal = (p - c) / sph.radius if k == 1 else np.broadcast_to(n, p.shape)
        normal = np.where(np.sum(normal * d, axis=-1, keepdims=True) > 0, -normal, normal)  # face the ray
        to_l = L - p
        dist = np.linalg.norm(to_l, axis=-1)
        ndl = np.sum(normal * to_l, axis=-1) / dist
        att = np.vectorize(light.f_att)(dist)
        m = mats[obj.material]
        val = m.kd * np.asarray(m.color)[None, None, :] * np.maximum(ndl, 0.0)[..., None] * att[..., None] * ip
        if k == 1:
            expected[mask] = val[mask]
        else:
            unshadowed[mask] = val[mask]
            expected[cls_c == 2] = val[cls_c == 2]
        n_dot_l[mask] = ndl[mask]
    bg = np.asarray(scene.background, dtype=np.float64)
    expected[cls_c == 0] = bg
    return Expectation(
        classes=classes,
        labels=SHADOW_LABELS,
        expected=expected,
        extra={"unshadowed": unshadowed, "n_dot_l": n_dot_l, "t": np.where(cls_c == 1, centre["ts"], centre["tp"])},
    )


def coverage_expectation(scene: Scene) -> Expectation:
    """A sphere centred on the optical axis (camera at the origin looking along −z, up +y): the pixel-centre ray
    (x, y, −1) hits iff (x² + y²)(D² − r²) ≤ r², evaluated exactly in mpmath on the float64 fov, r and D.

    ``extra``: ``analytic_count`` (pixel centres inside the disc), ``disc_area_px`` = π R² with
    R = tan α · H / (2 tan(fov/2)), ``min_margin_px`` (closest pixel centre to the circle, in pixels)."""
    (sph,) = _only(scene, Sphere)
    cam = scene.camera
    if tuple(cam.eye) != (0.0, 0.0, 0.0) or cam.look_at[:2] != (0.0, 0.0) or sph.center[:2] != (0.0, 0.0):
        raise ValueError("coverage_expectation needs the sphere on the −z axis of a camera at the origin")
    W, H = cam.width, cam.height
    with mpmath.workdps(MP_DPS):
        th = mpmath.tan(mpmath.radians(mpmath.mpf(cam.fov)) / 2)
        r, D = mpmath.mpf(sph.radius), -mpmath.mpf(sph.center[2])
        tan2 = r * r / (D * D - r * r)
        pix = 2 * th / H  # one pixel in tangent units
        R = mpmath.sqrt(tan2) / pix
        xs = [(mpmath.mpf(2 * px + 1) / W - 1) * th * W / H for px in range(W)]
        ys = [(1 - mpmath.mpf(2 * py + 1) / H) * th for py in range(H)]
        classes = np.zeros((H, W), dtype=np.int64)
        margin = mpmath.inf
        for py in range(H):
            for px in range(W):
                rho2 = xs[px] ** 2 + ys[py] ** 2
                classes[py, px] = 1 if rho2 <= tan2 else 0
                margin = min(margin, abs(mpmath.sqrt(rho2) / pix - R))
        area = float(mpmath.pi * R * R)
    flat = scene.materials[sph.material].color
    return Expectation(
        classes=classes,
        labels={0: "background", 1: "sphere"},
        palette={0: scene.background, 1: flat},
        extra={
            "analytic_count": int(classes.sum()),
            "disc_area_px": area,
            "radius_px": float(R),
            "min_margin_px": float(margin),
        },
    )


def silhouette_expectation(scene: Scene, band_rel: float) -> Expectation:
    """Hit iff the exact perpendicular distance p of the sphere's centre from the pixel-centre ray is below r;
    pixels with |p − r| < band_rel·r are excluded. ``extra["p_rel"]`` = (p − r)/r per pixel."""
    (sph,) = _only(scene, Sphere)
    dirs = primary_dirs_mp(scene.camera)
    H, W = scene.camera.height, scene.camera.width
    classes = np.zeros((H, W), dtype=np.int64)
    p_rel = np.zeros((H, W))
    with mpmath.workdps(MP_DPS):
        f = [mpmath.mpf(scene.camera.eye[i]) - mpmath.mpf(sph.center[i]) for i in range(3)]
        r = mpmath.mpf(sph.radius)
        for py in range(H):
            for px in range(W):
                d = dirs[py][px]
                b = _mp_dot(f, d)
                perp = [f[i] - b * d[i] for i in range(3)]
                p = mpmath.sqrt(_mp_dot(perp, perp))
                rel = (p - r) / r
                p_rel[py, px] = float(rel)
                hit = rel < 0 and b < 0
                classes[py, px] = EXCLUDED if abs(rel) < band_rel else int(hit)
    flat = scene.materials[sph.material].color
    return Expectation(
        classes=classes,
        labels={0: "background", 1: "sphere"},
        palette={0: scene.background, 1: flat},
        extra={"p_rel": p_rel},
    )


def tir_expectation(scene: Scene, band_rad: float) -> Expectation:
    """Class 1 (TIR: the floor colour) iff ior·sin θ > 1 for the exact incidence angle θ of the pixel-centre ray
    on the glass plane; 0 (refracted out: the background) otherwise; |θ − θc| < band_rad is excluded.
    ``extra["theta_minus_critical"]`` = θ − θc (rad) per pixel."""
    glass, floor = _only(scene, Plane)
    ior = scene.materials[glass.material].ior
    dirs = primary_dirs_mp(scene.camera)
    H, W = scene.camera.height, scene.camera.width
    classes = np.zeros((H, W), dtype=np.int64)
    delta = np.zeros((H, W))
    with mpmath.workdps(MP_DPS):
        n = _mp_vec(glass.normal)
        theta_c = mpmath.asin(1 / mpmath.mpf(ior))
        for py in range(H):
            for px in range(W):
                cos_i = _mp_dot(dirs[py][px], n)
                theta = mpmath.acos(cos_i)
                dt = theta - theta_c
                delta[py, px] = float(dt)
                classes[py, px] = EXCLUDED if abs(dt) < band_rad else int(dt > 0)
    return Expectation(
        classes=classes,
        labels={0: "refracted (background)", 1: "TIR (floor)"},
        palette={0: scene.background, 1: scene.materials[floor.material].color},
        extra={"theta_minus_critical": delta, "theta_c": float(math.asin(1.0 / ior))},
    )


def plane_view_expectation(scene: Scene) -> Expectation:
    """Camera looking along a plane: rows whose exact direction has d·n < 0 see the plane (class 1), d·n ≥ 0 the
    background (class 0; the middle row of an odd image is exactly parallel). With the eye *in* the plane every
    ray starts on it: both outcomes are accepted (EITHER), but each row must be uniform and never NaN."""
    (pl,) = _only(scene, Plane)
    dirs = primary_dirs_mp(scene.camera)
    H, W = scene.camera.height, scene.camera.width
    in_plane = float(np.dot(np.subtract(scene.camera.eye, pl.point), pl.normal)) == 0.0
    classes = np.zeros((H, W), dtype=np.int64)
    with mpmath.workdps(MP_DPS):
        n = _mp_vec(pl.normal)
        for py in range(H):
            for px in range(W):
                dn = _mp_dot(dirs[py][px], n)
                classes[py, px] = EITHER if in_plane else int(dn < 0)
    return Expectation(
        classes=classes,
        labels={0: "background", 1: "plane"},
        palette={0: scene.background, 1: scene.materials[pl.material].color},
        extra={"in_plane": in_plane},
    )


def coplanar_expectation(scene: Scene) -> Expectation:
    """Two squares (object 0 ``back``, object 1 ``front``): class 2 (front) where the front one is hit and nearer
    or alone, 1 (back) where only the back one is hit, 0 background; EITHER in the overlap when they coincide."""
    back, front = (np.asarray(p.vertices, dtype=np.float64) - np.asarray(scene.camera.eye) for p in scene.objects)
    o = np.zeros(3)
    coplanar = bool(np.array_equal(back[:, 1], front[:, 1]))
    per = []
    for ox, oy in SUBSAMPLE_OFFSETS:
        d = primary_dirs(scene.camera, ox, oy)
        tb, tf = convex_polygon_t(o, d, back, tol=0.0), convex_polygon_t(o, d, front, tol=0.0)
        cls = np.where(np.isfinite(tf) & (tf <= tb), 2, np.where(np.isfinite(tb), 1, 0))
        if coplanar:
            cls = np.where(np.isfinite(tf) & np.isfinite(tb), EITHER, cls)
        per.append(cls)
    classes = _agree(per)
    mb, mf = (scene.materials[p.material].color for p in scene.objects)
    return Expectation(
        classes=classes,
        labels={0: "background", 1: "back", 2: "front"},
        palette={0: scene.background, 1: mb, 2: mf},
        extra={"coplanar": coplanar},
    )


def closed_surface_expectation(scene: Scene) -> Expectation:
    """A closed polygon surface: class 1 where every sub-pixel ray hits some face (tolerant inside test, so the
    expectation itself never cracks), 0 where none does."""
    faces = [np.asarray(p.vertices, dtype=np.float64) - np.asarray(scene.camera.eye) for p in scene.objects]
    o = np.zeros(3)
    per = []
    for ox, oy in SUBSAMPLE_OFFSETS:
        d = primary_dirs(scene.camera, ox, oy)
        hit = np.zeros(d.shape[:2], dtype=bool)
        for f in faces:
            hit |= np.isfinite(convex_polygon_t(o, d, f, tol=1e-9))
        per.append(hit.astype(np.int64))
    classes = _agree(per)
    color = scene.materials[scene.objects[0].material].color
    return Expectation(classes=classes, labels={0: "background", 1: "surface"}, palette={0: scene.background, 1: color})


def cylinder_axis_expectation(scene: Scene) -> Expectation:
    """The open cylinder seen along its axis (generators.cylinder_axis_scene): eye-relative, a ray of direction d
    meets the wall (from inside: the eye is on the axis) at axial distance ``s = r·|d·e|/|d_⊥|`` from the eye, so
    it is class 1 iff the near rim's distance ≤ s ≤ the far rim's (a ratio of the ray's own components: no
    dependence on scale or translation); pixels whose 9 sub-pixel rays disagree are excluded."""
    (cyl,) = _only(scene, Cylinder)
    b, a = _rel(scene, cyl.base), _rel(scene, cyl.apex)
    e = _unit(a - b)
    near, far = float(np.dot(b, e)), float(np.dot(a, e))
    per = []
    for ox, oy in SUBSAMPLE_OFFSETS:
        d = primary_dirs(scene.camera, ox, oy)
        de = d @ e
        dp = np.linalg.norm(d - de[..., None] * e, axis=-1)
        with np.errstate(divide="ignore"):
            s = cyl.radius * de / dp
        per.append(((de > 0) & (s >= near) & (s <= far)).astype(np.int64))
    color = scene.materials[cyl.material].color
    return Expectation(classes=_agree(per), labels={0: "background", 1: "inside wall"},
                       palette={0: scene.background, 1: color})


def cylinder_grazing_expectation(scene: Scene, band_rel: float) -> Expectation:
    """Hit iff the exact distance between the pixel-centre ray's line and the cylinder's axis is below r (mpmath;
    the rims are far outside the view): pixels with |p − r| < band_rel·r excluded."""
    (cyl,) = _only(scene, Cylinder)
    dirs = primary_dirs_mp(scene.camera)
    H, W = scene.camera.height, scene.camera.width
    classes = np.zeros((H, W), dtype=np.int64)
    with mpmath.workdps(MP_DPS):
        f = [mpmath.mpf(scene.camera.eye[i]) - mpmath.mpf(cyl.base[i]) for i in range(3)]
        e = _mp_unit([mpmath.mpf(cyl.apex[i]) - mpmath.mpf(cyl.base[i]) for i in range(3)])
        r = mpmath.mpf(cyl.radius)
        for py in range(H):
            for px in range(W):
                n = _mp_cross(dirs[py][px], e)
                p = abs(_mp_dot(f, n)) / mpmath.sqrt(_mp_dot(n, n))
                rel = (p - r) / r
                classes[py, px] = EXCLUDED if abs(rel) < band_rel else int(rel < 0)
    return Expectation(classes=classes, labels={0: "background", 1: "cylinder"},
                       palette={0: scene.background, 1: scene.materials[cyl.material].color})


def _refract(d: np.ndarray, n: np.ndarray, eta: float) -> tuple[np.ndarray, np.ndarray]:
    """Snell: (direction, tir) with n facing against d; on TIR the mirror direction (lecture convention)."""
    cos_i = -np.sum(d * n, axis=-1)
    k = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
    tir = k < 0
    t = eta * d + (eta * cos_i - np.sqrt(np.maximum(k, 0.0)))[..., None] * n
    mirror = d + 2.0 * cos_i[..., None] * n
    return np.where(tir[..., None], mirror, t), tir


def ray_attenuation_expectation(scene: Scene) -> Expectation:
    """The ray-attenuation scene (:func:`~harness.stability.generators.ray_attenuation_scene`): every pixel
    sees the mirror z = 0 from z = s/2, its mirror ray travels d = s/|d_z| to the backdrop z = s, and the pixel
    is ``kr·w(d)·O_back`` (backdrop ambient 1·ka·O_back), w(d) = min(1, 1/(c1 + c2 d + c3 d²)), in float64.
    ``extra["segment"]``: d per pixel; ``extra["w"]``: w(d); ``extra["primary_t"]``: the primary ray's distance
    to the mirror (s/2/|d_z|), against which an engine's minimum hit distance is checked; ``palette``: the
    background (class 0, what a pixel whose primary ray is lost shows) and the miss value of the mirror ray
    ``kr·w(∞)·background`` (class 2, what a pixel whose reflected ray is lost shows)."""
    from harness.scene import ray_attenuation_weight

    mirror, back = scene.objects
    s = float(back.point[2])
    c = scene.ray_attenuation or (1.0, 0.0, 0.0)
    kr = scene.materials[mirror.material].kr
    o_back = np.asarray(scene.materials[back.material].color, dtype=np.float64)
    dz = np.abs(primary_dirs(scene.camera)[..., 2])
    seg = s / dz
    w = np.vectorize(lambda x: ray_attenuation_weight(c, float(x)))(seg)
    expected = kr * w[..., None] * o_back
    w_miss = ray_attenuation_weight(c, math.inf)
    palette = {0: tuple(scene.background), 2: tuple(kr * w_miss * b for b in scene.background)}
    return Expectation(classes=np.ones(seg.shape, dtype=np.int64),
                       labels={0: "background (primary ray lost)", 1: "mirrored backdrop",
                               2: "mirror-ray miss (reflected ray lost)"},
                       palette=palette, expected=expected,
                       extra={"segment": seg, "w": w, "primary_t": 0.5 * s / dz})


def smooth_patch_expectation(scene: Scene) -> Expectation:
    """The smooth-patch scene (:func:`~harness.stability.generators.smooth_patch_scene`), in float64 relative to
    the eye and divided by the scale (the image is scale-invariant): each pixel centre's ray meets z = 0 at
    ``p``; in the canonical triangle holding ``p`` (:func:`reference_tracer.triangulate.ear_clip`, the
    definition of a patch) its barycentric weights blend the unit vertex normals, normalised: ``N_s``; the pixel
    is ``kd·O_d·N_s·L`` (N_s faces the camera at every pixel here, no flip)."""
    from reference_tracer.triangulate import ear_clip

    (poly,) = scene.objects
    s = float(np.abs(np.asarray(poly.vertices)).max())  # the half-size: the scene divided by it is scale 1
    v = np.asarray(poly.vertices, dtype=np.float64) / s
    n = np.asarray(poly.normals, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    light = np.asarray(scene.lights[0].position, dtype=np.float64) / s
    eye = np.asarray(scene.camera.eye, dtype=np.float64) / s
    color = np.asarray(scene.materials[poly.material].color, dtype=np.float64)
    kd = scene.materials[poly.material].kd
    tris = ear_clip(v.tolist())

    def shade(ox: float, oy: float) -> tuple[np.ndarray, np.ndarray]:
        d = primary_dirs(scene.camera, ox, oy)
        with np.errstate(divide="ignore", invalid="ignore"):
            p = eye + (-eye[2] / d[..., 2])[..., None] * d
        hit = np.zeros(p.shape[:2], bool)
        val = np.zeros(p.shape[:2])
        for a, b, c in tris:
            e1, e2 = v[b] - v[a], v[c] - v[a]
            nn = np.cross(e1, e2)
            q = p - v[a]
            b1 = (np.cross(q, e2) * nn).sum(axis=-1) / (nn @ nn)
            b2 = (np.cross(e1, q) * nn).sum(axis=-1) / (nn @ nn)
            b0 = 1.0 - b1 - b2
            inside = (b0 >= 0) & (b1 >= 0) & (b2 >= 0) & (-eye[2] / d[..., 2] > 0)
            ns = _unit(b0[..., None] * n[a] + b1[..., None] * n[b] + b2[..., None] * n[c])
            ns = np.where(((ns * d).sum(axis=-1) > 0)[..., None], -ns, ns)  # flipped by its own sign
            lv = _unit(light - p)
            val = np.where(inside, np.maximum((ns * lv).sum(axis=-1), 0.0), val)  # N·L ≤ 0 adds nothing
            hit |= inside
        return hit, val

    hit, val = shade(0.0, 0.0)
    agree = np.all([shade(ox, oy)[0] == hit for ox, oy in SUBSAMPLE_OFFSETS], axis=0)
    classes = np.where(agree, hit.astype(np.int64), EXCLUDED)  # the patch's edge pixels are not judged
    expected = np.where(hit[..., None], kd * val[..., None] * color, np.asarray(scene.background))
    return Expectation(classes=classes, labels={0: "background", 1: "smooth patch"},
                       palette={0: tuple(scene.background)}, expected=expected)


def refraction_expectation(scene: Scene) -> Expectation:
    """Glass sphere (object 0) before a square (object 1): class 1 when the ray — refracted in (eta = 1/ior),
    across the sphere (exit at t = −2 (p − c)·d, exact for a point on the sphere) and out (eta = ior) — hits
    the square, else 0 (background)."""
    sph, sq = scene.objects
    ior = scene.materials[sph.material].ior
    c = _rel(scene, sph.center)
    square = np.asarray(sq.vertices, dtype=np.float64) - np.asarray(scene.camera.eye)
    o = np.zeros(3)
    per = []
    for ox, oy in SUBSAMPLE_OFFSETS:
        d = primary_dirs(scene.camera, ox, oy)
        ts = sphere_t(o, d, c, sph.radius)
        through = np.isfinite(ts)
        p1 = np.where(through, ts, 0.0)[..., None] * d
        n1 = (p1 - c) / sph.radius
        d1, _ = _refract(d, n1, 1.0 / ior)
        d1 = _unit(d1)
        t_exit = -2.0 * np.sum((p1 - c) * d1, axis=-1)
        p2 = p1 + t_exit[..., None] * d1
        n2 = (p2 - c) / sph.radius
        d2, _ = _refract(d1, -n2, ior)
        d2 = _unit(d2)
        direct = np.isfinite(convex_polygon_t(o, d, square))
        bent = np.isfinite(convex_polygon_t(p2, d2, square))
        per.append(np.where(through, bent, direct).astype(np.int64))
    classes = _agree(per)
    return Expectation(
        classes=classes,
        labels={0: "background", 1: "backdrop"},
        palette={0: scene.background, 1: scene.materials[sq.material].color},
    )
