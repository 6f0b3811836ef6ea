"""Polygons as arrays (harness/scene/polygons.py): the vectorised checks agree with the scalar rules, runs of
consecutive polygons are canonical sets whatever built them, and Scene.objects still yields Polygon objects."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from harness.scene import Polygon, Sphere, parse_scene
from harness.scene.polygons import ObjectList, PolygonSet, crossing_edges, validate_polygons
from harness.scene.validate import COINCIDENT_TOL, PLANAR_TOL, PRINTED_PLANAR_TOL
from harness.scene.vectors import _crossing_edges, _newell_normal, _norm, _unit


def _check(polys: list[np.ndarray]) -> tuple[int, str] | None:
    v = np.concatenate(polys)
    off = np.concatenate([[0], np.cumsum([len(p) for p in polys])])
    return validate_polygons(v, off, PLANAR_TOL, PRINTED_PLANAR_TOL, COINCIDENT_TOL)


def test_vectorised_crossing_test_equals_the_scalar_one():
    rng = random.Random(7)
    for _ in range(400):
        n = rng.randint(4, 12)
        pts = [(rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0) for _ in range(n)]
        if rng.random() < 0.5:  # a star-shaped (simple) polygon half the time
            pts = sorted(pts, key=lambda p: math.atan2(p[1], p[0]))
        nrm = _newell_normal(pts)
        if _norm(nrm) == 0.0:
            continue
        extent = max(_norm((a[0] - b[0], a[1] - b[1], a[2] - b[2])) for a in pts for b in pts)
        assert crossing_edges(np.array(pts), np.array(_unit(nrm)), extent) == _crossing_edges(pts, _unit(nrm), extent)


@pytest.mark.parametrize("poly, message", [
    ([[0, 0, 0], [1, 0, 0], [1, 0, 0]], "vertices 1 and 2 coincide"),
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], "degenerate polygon (zero area)"),
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.1]], "non-planar polygon: vertex 1"),  # Newell's plane, from v0
    ([[0, 0, 0], [1, 1, 0], [1, 0, 0], [0, 1, 0]], "degenerate polygon"),  # a bow tie: Newell's area is 0
    ([[math.cos(math.radians(90 + 144 * k)), math.sin(math.radians(90 + 144 * k)), 0] for k in range(5)],
     "self-intersecting polygon: edges 0–1 and 2–3"),  # a pentagram
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0]], "vertices 0 and 3 coincide"),
])
def test_each_rule_names_the_first_bad_polygon(poly, message):
    good = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    bad = _check([good, good + 5, np.array(poly, float), good])
    assert bad is not None and bad[0] == 2 and bad[1].startswith(message), bad
    assert _check([good, good + 5]) is None


def test_printed_rounding_allowance_scales_with_the_coordinates():
    # a unit square at x ≈ 1000 whose corner is off its plane by 1e-3 (%g's rounding there is 5e-3): accepted;
    # the same offset at the origin is 1e-3 of a unit extent: refused
    sq = np.array([[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1e-3 + 1]], float)
    sq[3] = [1e-3, 0, 1]
    assert _check([sq + [1000, 0, 0]]) is None
    assert "non-planar" in _check([sq])[1]


def test_runs_are_canonical_whatever_built_them():
    tri = [((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)), ((0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (0.0, 1.0, 1.0))]
    polys = [Polygon(vertices=t, material=m) for t, m in zip(tri, ("a", "b"), strict=True)]
    sphere = Sphere(center=(0.0, 0.0, 0.0), radius=1.0, material="a")
    one = ObjectList([*polys, sphere])
    two = ObjectList([PolygonSet.of(polys[:1]), PolygonSet.of(polys[1:]), sphere])
    assert one.parts == two.parts and len(one) == 3 and one[1] == polys[1] and list(one) == [*polys, sphere]
    assert [type(p).__name__ for p in one.parts] == ["PolygonSet", "Sphere"]
    # material names are canonical: the used ones, first use first
    s = PolygonSet.build(np.array(tri).reshape(-1, 3), [0, 3, 6], ["x", "b", "a"], [2, 1])
    assert s == PolygonSet.of(polys) and s.materials == ("a", "b")


def test_scene_objects_and_hash_from_toml_tables():
    text = """[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\nfov = 40\nwidth = 8\nheight = 8\n
[material.m]\ncolor = [1, 1, 1]\n
[[object]]\ntype = "polygon"\nvertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nmaterial = "m"\n
[[object]]\ntype = "sphere"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = "m"\n
[[object]]\ntype = "polygon"\nvertices = [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]\nmaterial = "m"\n"""
    scene = parse_scene(text, "t.toml", default_name="t")
    assert [o.type for o in scene.objects] == ["polygon", "sphere", "polygon"]
    assert scene.objects[2].vertices[2] == (1.0, 1.0, 1.0)
    assert [o["type"] for o in scene.to_dict()["object"]] == ["polygon", "sphere", "polygon"]
    again = parse_scene(scene.to_toml(), "u.toml")
    assert again.content_hash() == scene.content_hash() and again == scene
