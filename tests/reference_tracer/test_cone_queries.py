"""Open cylinders and cones wired into the reference tracer (pack, scene queries, surface point, render): the
packed row and box, closest hit from outside and inside, the self-hit rule of an open surface (left inward: the
far wall only; left outward: nothing), the shadow transmittance (kt² through a transmissive open cylinder, kt
from inside), BVH against brute force, and a render seen from inside the cylinder (the normal faces the ray),
in both precisions. The kernel itself (cone.py) has its own mpmath-oracle tests (test_cone.py)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import reference_tracer as rt
from reference_tracer.cone import cone_row
from reference_tracer.pack import CONE, pack_scene
from reference_tracer.pixel_trace import closest_hit_entry, trace_pixel, transmittance_entry
from tests.reference_tracer.rt_scenes import material, scene

PRECISIONS = ("float64", "float32")


def cylinder(base: tuple[float, ...], apex: tuple[float, ...], radius: float, mat: str = "m") -> dict[str, Any]:
    return {"type": "cylinder", "base": list(base), "apex": list(apex), "radius": radius, "material": mat}


def cone(base: tuple[float, ...], rb: float, apex: tuple[float, ...], ra: float, mat: str = "m") -> dict[str, Any]:
    return {"type": "cone", "base": list(base), "base_radius": rb, "apex": list(apex), "apex_radius": ra,
            "material": mat}


def _scene(objects: list[dict[str, Any]], kt: float = 0.0, **kw: Any) -> dict[str, Any]:
    return scene(objects, {"m": material(kt=kt, ior=1.0)}, [{"position": (0.0, 10.0, 0.0)}], **kw)


def _ray(dt: type, *xs: float) -> tuple[Any, ...]:
    return tuple(dt(x) for x in xs)


def test_a_cylinder_packs_as_a_cone_with_equal_radii() -> None:
    sc = _scene([cylinder((1.0, 0.0, 0.0), (1.0, 2.0, 0.0), 0.5), cone((0.0, 0.0, 0.0), 0.5, (0.0, 2.0, 0.0), 0.5)])
    ps = pack_scene(sc, accel="bvh")
    assert list(ps.obj_type) == [CONE, CONE] and ps.cones.shape == (2, 15)
    np.testing.assert_array_equal(ps.cones[0], cone_row((1.0, 0.0, 0.0), 0.5, (1.0, 2.0, 0.0), 0.5))
    assert ps.cones[0, 14] == 0.0  # slope k = 0: a cylinder
    assert ps.use_bvh and sorted(ps.bvh_prims.tolist()) == [0, 1]


@pytest.mark.parametrize("precision", PRECISIONS)
def test_closest_hit_from_outside_and_the_self_hit_rule(precision: str) -> None:
    """A ray along −x through a unit cylinder about the y axis: near wall at t = 4, far wall at t = 6. Leaving the
    near wall inward (the ray goes on into the cylinder) finds the far wall; leaving the far wall outward finds
    nothing — both without any tmin, by the crossing labels alone."""
    dt = np.dtype(precision).type
    ps = pack_scene(_scene([cylinder((0.0, -1.0, 0.0), (0.0, 1.0, 0.0), 1.0)]), precision)
    o, d = _ray(dt, 5.0, 0.0, 0.0), _ray(dt, -1.0, 0.0, 0.0)
    zero, inf = dt(0.0), dt(np.inf)
    t, obj = closest_hit_entry(ps, o, d, zero, inf, np.int64(-1), False, False)
    assert obj == 0 and t == pytest.approx(4.0, rel=1e-6)
    o2 = _ray(dt, 1.0, 0.0, 0.0)  # on the near wall, leaving inward
    t, obj = closest_hit_entry(ps, o2, d, zero, inf, np.int64(0), True, False)
    assert obj == 0 and t == pytest.approx(2.0, rel=1e-6)
    o3 = _ray(dt, -1.0, 0.0, 0.0)  # on the far wall, leaving outward
    assert closest_hit_entry(ps, o3, d, zero, inf, np.int64(0), False, False)[1] == -1
    # along the axis, from inside: no wall in front (escapes through the open end)
    assert closest_hit_entry(ps, _ray(dt, 0.0, 0.0, 0.0), _ray(dt, 0.0, 1.0, 0.0), zero, inf, np.int64(-1), False,
                             False)[1] == -1


@pytest.mark.parametrize("precision", PRECISIONS)
def test_transmittance_through_an_open_cylinder_is_kt_squared_and_kt_from_inside(precision: str) -> None:
    dt = np.dtype(precision).type
    ps = pack_scene(_scene([cylinder((0.0, -1.0, 0.0), (0.0, 1.0, 0.0), 1.0)], kt=0.5), precision)
    zero = dt(0.0)
    d = _ray(dt, -1.0, 0.0, 0.0)
    s = transmittance_entry(ps, _ray(dt, 5.0, 0.0, 0.0), d, zero, dt(10.0), np.int64(-1), False, False)
    assert s == pytest.approx(0.25, rel=1e-6)
    s = transmittance_entry(ps, _ray(dt, 0.5, 0.0, 0.0), d, zero, dt(10.0), np.int64(-1), False, False)
    assert s == pytest.approx(0.5, rel=1e-6)
    # leaving the near wall inward: only the far wall is crossed
    s = transmittance_entry(ps, _ray(dt, 1.0, 0.0, 0.0), d, zero, dt(10.0), np.int64(0), True, False)
    assert s == pytest.approx(0.5, rel=1e-6)
    # through the open end (along the axis, above the rim): nothing
    s = transmittance_entry(ps, _ray(dt, 0.0, -5.0, 0.0), _ray(dt, 0.0, 1.0, 0.0), zero, dt(10.0), np.int64(-1),
                            False, False)
    assert s == 1.0


@pytest.mark.parametrize("precision", PRECISIONS)
def test_bvh_and_brute_force_agree_on_many_cones(precision: str) -> None:
    rng = np.random.default_rng(26)
    objs = []
    for _ in range(24):
        b = rng.uniform(-3, 3, 3)
        a = b + rng.normal(size=3)
        rb, ra = rng.uniform(0.0, 0.6, 2)
        objs.append(cone(tuple(b), float(rb) + 0.05, tuple(a), float(ra)) if rng.random() < 0.7 else
                    cylinder(tuple(b), tuple(a), float(rb) + 0.05))
    sc = _scene(objs)
    dt = np.dtype(precision).type
    p_bvh, p_none = pack_scene(sc, precision, accel="bvh"), pack_scene(sc, precision, accel="none")
    assert p_bvh.use_bvh and not p_none.use_bvh
    hits = 0
    for _ in range(400):
        o = rng.uniform(-6, 6, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        args = (_ray(dt, *o), _ray(dt, *d), dt(0.0), dt(np.inf), np.int64(-1), False, False)
        a, b = closest_hit_entry(p_bvh, *args), closest_hit_entry(p_none, *args)
        assert a == b
        hits += a[1] >= 0
    assert hits > 40


@pytest.mark.parametrize("precision", PRECISIONS)
def test_seen_from_inside_the_normal_faces_the_ray(precision: str) -> None:
    """The eye on the axis of a long open cylinder, looking along it: the wall is seen from inside (leaving,
    n_geo away from the ray's side, the shading normal flipped to face it), the far open end shows the
    background; with only ambient light the wall is exactly I_a ka O_d."""
    sc = _scene([cylinder((0.0, 0.0, -20.0), (0.0, 0.0, 20.0), 1.0)], eye=(0.0, 0.0, 0.0), look_at=(0.0, 0.0, -1.0),
                fov=60.0, width=9, height=9, background=(0.25, 0.5, 0.75))
    sc["light"] = []
    img = rt.render(sc, precision=precision).image
    np.testing.assert_allclose(img[4, 4], (0.25, 0.5, 0.75), rtol=1e-6)  # the open end, 20 units away
    np.testing.assert_allclose(img[0, 0], (0.008, 0.008, 0.008), rtol=1e-5)  # ambient 0.1 · ka 0.1 · 0.8
    tr = trace_pixel(sc, 0, 0, precision=precision)
    hit = tr.samples[0].root.hit
    assert hit is not None and hit.kind == "cylinder" and not hit.entering
    d = tr.samples[0].root.direction
    assert sum(a * b for a, b in zip(hit.n_geo, d, strict=True)) > 0 > sum(
        a * b for a, b in zip(hit.n_shading, d, strict=True))
    assert math.isclose(math.hypot(hit.point[0], hit.point[1]), 1.0, rel_tol=1e-6)
