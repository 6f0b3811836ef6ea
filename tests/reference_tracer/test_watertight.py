"""Watertightness of polygons sharing edges and vertices, in rendered images and in batch queries."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from rt_scenes import material, polygon, scene

import reference_tracer as rt

MAGENTA = (1.0, 0.0, 1.0)


def cube_faces(lo: float = -1.0, hi: float = 1.0, split: bool = False) -> list[list[tuple[float, ...]]]:
    """The 6 faces of an axis-aligned cube (outward normals); with ``split`` each face becomes a fan of 4
    triangles sharing the face centre and the half-diagonals."""
    faces = []
    for axis in range(3):
        for side in (lo, hi):
            u, v = [k for k in range(3) if k != axis]
            quad = []
            for a, b in ((lo, lo), (hi, lo), (hi, hi), (lo, hi)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[v] = side, a, b
                quad.append(tuple(p))
            # Orient outward: normal along +axis for side hi (right-hand rule).
            n = np.cross(np.subtract(quad[1], quad[0]), np.subtract(quad[2], quad[0]))
            if (n[axis] > 0) != (side == hi):
                quad = quad[::-1]
            if split:
                c = tuple(np.mean(quad, axis=0))
                faces += [[c, quad[i], quad[(i + 1) % 4]] for i in range(4)]
            else:
                faces.append(quad)
    return faces


def box_scene(faces: list[list[tuple[float, ...]]], eye: tuple[float, ...], look_at: tuple[float, ...],
              width: int = 48, height: int = 48, fov: float = 60.0) -> dict:
    mats = {"w": material((0.0, 1.0, 0.0), ka=1.0, kd=0.0, ks=0.0)}
    return scene([polygon(f, "w") for f in faces], mats, [], eye=eye, look_at=look_at, width=width,
                 height=height, fov=fov, ambient=(1.0, 1.0, 1.0), background=MAGENTA, max_depth=1)


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("split", [False, True])
@pytest.mark.parametrize("accel", ["none", "bvh"])
def test_no_pixel_sees_through_a_closed_box_from_inside(precision: str, split: bool, accel: str) -> None:
    """From inside a closed cube every primary ray must hit a face; looking into a corner puts three shared
    edges and a shared vertex (the image centre) in view, with many rays along them."""
    for eye, look in (((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), ((0.1, -0.2, 0.3), (-1.0, 1.0, -1.0)),
                      ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))):
        sc = box_scene(cube_faces(split=split), eye, look)
        img = rt.render(sc, precision=precision, accel=accel).image
        see_through = np.all(img == np.asarray(MAGENTA, img.dtype), axis=2)
        assert not see_through.any(), f"{see_through.sum()} pixels see through from {eye} towards {look}"


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_rays_through_shared_edges_and_vertices_of_a_cube_always_hit(precision: str) -> None:
    """Rays from random points inside the cube aimed exactly at its edges and corners and at the fan
    diagonals of the split faces must leave through some face: closest_hit_batch finds one for every ray (a
    crack would return −1). (From outside, a ray aimed at a silhouette edge or corner may legitimately graze
    past it, so the origins are inside.)"""
    dt = np.dtype(precision).type
    rng = np.random.default_rng(5)
    faces = cube_faces(split=True)
    sc = box_scene(faces, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    targets = [np.array(v) for v in itertools.product((-1.0, 1.0), repeat=3)]
    for f in faces:  # midpoints and thirds of every edge (cube edges and fan diagonals)
        for i in range(3):
            a, b = np.array(f[i]), np.array(f[(i + 1) % 3])
            targets += [a + s * (b - a) for s in (0.5, 1 / 3, 0.7)]
    targets = np.array(targets)
    origins, dirs = [], []
    for p in targets:
        for _ in range(12):
            o = rng.uniform(-0.95, 0.95, size=3)
            d = p - o
            origins.append(o)
            dirs.append(d / np.linalg.norm(d))
    o = np.array(origins, dt)
    d = np.array(dirs, dt)
    t, obj = rt.closest_hit_batch(rt.pack_scene(sc, precision), o, d)
    assert (obj >= 0).all(), f"{(obj < 0).sum()} of {len(obj)} rays slipped through"
