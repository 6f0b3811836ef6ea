"""The NFF camera as a pinhole projection, and a coarse painter's-algorithm picture of SPD output — the
geometry-level orientation check against SPD's own pictures (docs/*.png of the SPD repository), made
without a renderer.

Camera (NFF.TXT): the eye at ``from`` looks at ``at``; ``up`` is made perpendicular to the view direction;
``angle`` is the full field of view (aspect 1). Right-handed: with forward f and up u the screen's right is
f × u — looking along +y with +z up, +x is to the right. A point p maps to the screen as
((p − e)·r, (p − e)·u) / ((p − e)·f) / tan(angle/2) ∈ [−1, 1]², +y up; pixels count rows down from the top.

This reads only the layout SPD writes (:mod:`harness.spd.nff`: one-line ``c``, ``p``/``pp`` blocks); it is
not an NFF reader (harness/scene/nff_format.py is).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Picture:
    eye: np.ndarray
    at: np.ndarray
    up: np.ndarray
    angle: float
    #: (kind, colour, points (k, 3)), kind ∈ s c p; a sphere's points: centre and (r, 0, 0)
    prims: list[tuple[str, tuple[float, float, float], np.ndarray]] = field(default_factory=list)


def parse(text: str) -> Picture:
    lines = text.splitlines()
    vec = {}
    color = (1.0, 1.0, 1.0)
    pic = Picture(np.zeros(3), np.zeros(3), np.zeros(3), 45.0)
    i = 0
    while i < len(lines):
        tok = lines[i].split()
        i += 1
        if not tok:
            continue
        head = tok[0]
        if head in ("from", "at", "up"):
            vec[head] = np.array([float(t) for t in tok[1:4]])
        elif head == "angle":
            pic.angle = float(tok[1])
        elif head == "f":
            color = (float(tok[1]), float(tok[2]), float(tok[3]))
        elif head == "s":
            x, y, z, r = (float(t) for t in tok[1:5])
            pic.prims.append(("s", color, np.array([[x, y, z], [r, 0.0, 0.0]])))
        elif head == "c":
            v = [float(t) for t in tok[1:9]]
            pic.prims.append(("c", color, np.array([v[0:3], v[4:7], [v[3], v[7], 0.0]])))
        elif head in ("p", "pp"):
            n = int(tok[1])
            pts = np.array([[float(t) for t in lines[i + k].split()[:3]] for k in range(n)])
            i += n
            pic.prims.append(("p", color, pts))
    pic.eye, pic.at, pic.up = vec["from"], vec["at"], vec["up"]
    return pic


@dataclass(frozen=True)
class Camera:
    eye: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    tan_half: float

    @classmethod
    def of(cls, pic: Picture) -> Camera:
        f = pic.at - pic.eye
        f = f / np.linalg.norm(f)
        r = np.cross(f, pic.up)
        r = r / np.linalg.norm(r)
        u = np.cross(r, f)
        return cls(pic.eye, f, r, u, math.tan(math.radians(pic.angle) / 2.0))

    def project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Screen coordinates (n, 2) in [−1, 1]² (+x right, +y up) and depth (n,) along the view."""
        d = np.asarray(pts, dtype=np.float64).reshape(-1, 3) - self.eye
        z = d @ self.forward
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = np.stack([d @ self.right, d @ self.up], axis=1) / (z[:, None] * self.tan_half)
        return xy, z


def screen_points(pic: Picture, kinds: str = "scp") -> np.ndarray:
    """Every primitive's projected centre (n, 2), in file order (for centroid/extent checks)."""
    cam = Camera.of(pic)
    centres = [p[0] if k == "s" else p[:2].mean(axis=0) if k == "c" else p.mean(axis=0)
               for k, _, p in pic.prims if k in kinds]
    return cam.project(np.array(centres))[0]


#: the picture's near plane (distance along the view): polygons reaching behind the eye are clipped to it
NEAR = 1e-3


def _clip_near(ring: np.ndarray, cam: Camera, near: float) -> np.ndarray:
    """Sutherland–Hodgman clip of a polygon to depth ≥ ``near``."""
    depth = (ring - cam.eye) @ cam.forward
    if (depth >= near).all():
        return ring
    out = []
    for k in range(len(ring)):
        a, b, da, db = ring[k], ring[(k + 1) % len(ring)], depth[k], depth[(k + 1) % len(ring)]
        if da >= near:
            out.append(a)
        if (da >= near) != (db >= near):
            out.append(a + (b - a) * (near - da) / (db - da))
    return np.array(out)


def coverage(pic: Picture, size: int = 64, kinds: str = "scp") -> np.ndarray:
    """(size, size) bool: the pixels the primitives of ``kinds`` (s sphere, c cone, p polygon) cover."""
    sub = Picture(pic.eye, pic.at, pic.up, pic.angle, [p for p in pic.prims if p[0] in kinds])
    for i, (kind, _, pts) in enumerate(sub.prims):
        sub.prims[i] = (kind, (1.0, 1.0, 1.0), pts)
    return render(sub, size, flat=True)[:, :, 1] == 255


def render(pic: Picture, size: int = 256, flat: bool = False) -> np.ndarray:
    """A flat-coloured painter's-algorithm image (size, size, 3) uint8 of the primitives, far to near,
    background SPD blue; shading by the facing of each polygon (enough to read the shapes); ``flat``:
    no shading, black background."""
    from skimage.draw import disk, polygon

    cam = Camera.of(pic)
    img = np.zeros((size, size, 3), dtype=np.float64)
    if not flat:
        img[:] = (0.078, 0.361, 0.753)
    items = []
    for kind, color, pts in pic.prims:
        if kind == "s":
            xy, z = cam.project(pts[:1])
            if z[0] <= 0:
                continue
            rad = pts[1, 0] / (z[0] * cam.tan_half) * size / 2.0
            items.append((z[0] + pts[1, 0], kind, color, xy[0], rad, 1.0))
        else:
            ring = pts[:2] if kind == "c" else pts
            if kind == "p":
                ring = _clip_near(ring, cam, NEAR)
                if len(ring) < 3:
                    continue
            xy, z = cam.project(ring)
            if (z <= 0).any():
                continue
            shade = 1.0
            if kind == "p" and len(pts) >= 3 and not flat:
                n = np.cross(pts[1] - pts[0], pts[2] - pts[0])
                nn = np.linalg.norm(n)
                if nn > 0:
                    shade = 0.35 + 0.65 * abs(float(n @ cam.forward)) / nn
            width = 0.0
            if kind == "c":
                width = float(pts[2, 0]) / (float(z.mean()) * cam.tan_half)
            items.append((float(z.max()), kind, color, xy, width, shade))
    items.sort(key=lambda t: -t[0])  # farthest point first: a floor under the objects is painted before them
    for _, kind, color, xy, extra, shade in items:
        col = np.array(color) * shade
        if kind == "s":
            cx, cy = (xy[0] + 1) * size / 2, (1 - xy[1]) * size / 2
            rr, cc = disk((cy, cx), max(float(extra), 0.5), shape=img.shape[:2])
            img[rr, cc] = col if flat else col * 0.9
        elif kind == "c":
            a, b = xy
            d = b - a
            nrm = np.array([-d[1], d[0]])
            ln = np.linalg.norm(nrm)
            nrm = nrm / ln * extra if ln > 0 else nrm
            quad = np.array([a + nrm, b + nrm, b - nrm, a - nrm])
            rr, cc = polygon((1 - quad[:, 1]) * size / 2, (quad[:, 0] + 1) * size / 2, shape=img.shape[:2])
            img[rr, cc] = col
        else:
            rr, cc = polygon((1 - xy[:, 1]) * size / 2, (xy[:, 0] + 1) * size / 2, shape=img.shape[:2])
            img[rr, cc] = col
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)
