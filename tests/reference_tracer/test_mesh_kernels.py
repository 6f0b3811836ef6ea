"""Meshes in the reference tracer: packed as arrays, hit exactly, watertight, and a triangle is a lecture polygon.

* The batch closest hit on a mesh equals the brute-force minimum of the single-triangle kernel (the same Woop
  test, ``intersect_triangle_batch``) over every triangle, **bit for bit**, with and without the BVH, in both
  precisions; the reported triangle is one whose own ``t`` is that minimum (at a shared edge either counts).
* A mesh renders like the same triangles given as polygon objects — not bit for bit: a polygon's ``t`` is its
  plane's ``((v₀ − o)·n)/(d·n)`` and its inside test the crossing rule, a mesh triangle's ``t`` is Woop's
  barycentric ``(U A_z + V B_z + W C_z)/det``; the two ``t`` differ by a few ulps, so the images agree to
  rounding (bound below), and the ray counts are equal.
* Watertight: every ray from inside the closed icosphere hits it, including rays aimed exactly at its shared
  vertices and at its edges (lost rays are counted: 0).
* The pixel trace of a mesh scene equals the kernel's pixel (≤ 1e-12) and names the triangle it hit.
"""

from __future__ import annotations

import numpy as np
import pytest
from rt_scenes import material, scene

import reference_tracer as rt
from harness.bench.meshes import icosphere
from reference_tracer.batch import any_hit_batch, closest_hit_batch, intersect_triangle_batch
from reference_tracer.bvh import LANES
from reference_tracer.pack import accel_path, pack_scene, packed_bytes, prim_object
from reference_tracer.pixel_trace import trace_pixel

#: Image agreement of a mesh and the same triangles as polygons (float64): t differs by a few ulps
#: (≈ 1e-15 relative), which moves hit points and shading by the same relative amount through ≤ max_depth
#: generations; 1e-9 is that with six orders of magnitude to spare, and far below any visible difference.
MESH_VS_POLYGON_TOL = 1e-9


def _mesh(levels: int = 1, **kw: object) -> dict:
    v, f = icosphere(levels, amplitude=0.1, **kw)
    return {"type": "mesh", "vertices": v, "triangles": f, "material": "m"}


def _rays(n: int, seed: int, dt: type) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    o = rng.normal(size=(n, 3)) * 0.3 + [0.0, 0.0, 4.0]
    target = rng.uniform(-1.2, 1.2, (n, 3))
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o.astype(dt), d.astype(dt)


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("accel", ["none", "bvh"])
def test_mesh_closest_hit_equals_brute_force_triangles_bit_for_bit(precision: str, accel: str) -> None:
    dt = np.dtype(precision).type
    obj = _mesh(2)
    sc = {"material": {"m": material()}, "object": [obj]}
    ps = pack_scene(sc, precision, accel=accel)
    assert accel_path(ps)["path"] == ("bvh" if accel == "bvh" else "brute-force")
    assert accel_path(ps)["leaf_lanes"] == (LANES if accel == "bvh" else 1)  # the lane walk is what is tested
    o, d = _rays(3000, 1, dt)
    t, ob, tri = closest_hit_batch(ps, o, d, triangles=True)
    per_tri = np.stack([intersect_triangle_batch(o, d, *obj["vertices"][k]) for k in obj["triangles"]], 1)
    best = per_tri.min(axis=1)
    assert np.array_equal(t, best)
    hit = np.isfinite(best)
    assert 0.3 < hit.mean() < 0.9  # both branches exercised
    assert np.all(ob[hit] == 0) and np.all(ob[~hit] == -1) and np.all(tri[~hit] == -1)
    assert np.array_equal(per_tri[np.flatnonzero(hit), tri[hit]], best[hit])  # the triangle reported has that t


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_leaves_past_the_lane_width_are_tested_whole(precision: str) -> None:
    """Triangles with one common box centroid cannot be split (the builder's ``ext = 0`` leaf), so a BVH leaf
    holds more than LANES of them: the lane walk must test every chunk. Closest and any hit equal brute force."""
    dt = np.dtype(precision).type
    n = 3 * LANES + 3
    # every triangle spans the box [−1, 1]³ (so all have one box, one centroid): a, b on y = −1, c on y = 1
    x = np.linspace(-1.0, 1.0, n)
    zs = np.array([[-1.0, 1.0, 0.0], [1.0, -1.0, 0.5], [-1.0, 0.25, 1.0], [1.0, -0.5, -1.0]])[np.arange(n) % 4]
    verts = np.stack([np.column_stack([-np.ones(n), -np.ones(n), zs[:, 0]]),
                      np.column_stack([np.ones(n), -np.ones(n), zs[:, 1]]),
                      np.column_stack([x, np.ones(n), zs[:, 2]])], 1).reshape(-1, 3)
    tris = np.arange(3 * n).reshape(n, 3)
    obj = {"type": "mesh", "vertices": verts, "triangles": tris, "material": "m"}
    ps = pack_scene({"material": {"m": material()}, "object": [obj]}, precision, accel="bvh")
    assert ps.lane_leaves and ps.node_count.max() > LANES  # the case under test exists
    rng = np.random.default_rng(3)
    o = np.column_stack([rng.uniform(-1.5, 1.5, (4000, 2)), np.full(4000, 5.0)]).astype(dt)
    d = np.tile(np.array([0.0, 0.0, -1.0], dt), (4000, 1))
    t, ob, tri = closest_hit_batch(ps, o, d, triangles=True)
    per_tri = np.stack([intersect_triangle_batch(o, d, *verts[k]) for k in tris], 1)
    assert np.array_equal(t, per_tri.min(axis=1))
    hit = np.isfinite(t)
    assert 0.2 < hit.mean() < 0.95
    assert np.array_equal(per_tri[np.flatnonzero(hit), tri[hit]], t[hit])
    assert np.array_equal(any_hit_batch(ps, o, d), hit)


def test_triangles_after_other_objects_keep_their_object_ids() -> None:
    obj = _mesh(1)
    sc = {"material": {"m": material()}, "object": [
        {"type": "sphere", "center": [0.0, 0.0, -5.0], "radius": 0.5, "material": "m"},
        {"type": "plane", "point": [0.0, -3.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "m"}, obj,
        {"type": "sphere", "center": [3.0, 0.0, 0.0], "radius": 0.5, "material": "m"}]}
    ps = pack_scene(sc, accel="bvh")
    assert ps.tri_base == 4 and ps.tri_index.shape[0] == len(obj["triangles"])
    tris = ps.bvh_prims[ps.bvh_prims >= ps.tri_base]
    assert np.array_equal(tris, ps.tri_base + np.arange(tris.size))  # triangles stored in leaf order
    assert sorted(ps.tri_local.tolist()) == list(range(len(obj["triangles"])))
    o = np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 5.0], [3.0, 0.0, 5.0], [0.0, 0.0, 5.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    t, ob = closest_hit_batch(ps, o, d)
    assert ob.tolist() == [2, 1, 3, -1]
    assert prim_object(ps, ps.tri_base) == 2 and prim_object(ps, 1) == 1


def test_a_ray_leaving_a_triangle_excludes_only_that_triangle() -> None:
    """From a point on one triangle, towards the inside: the ray must find the far side of the closed mesh (the
    mesh's other triangles), not its own triangle and not nothing."""
    from device import python_callable

    from reference_tracer.scene_query import closest_hit as device_closest_hit

    closest_hit = python_callable(device_closest_hit)

    ps = pack_scene({"material": {"m": material()}, "object": [_mesh(2)]}, accel="bvh")
    for k in range(0, ps.tri_index.shape[0], 17):
        a, b, c = ps.tri_verts[ps.tri_index[k]]
        p = (a + b + c) / 3.0
        n = ps.tri_normal[k]
        prim = ps.tri_base + k
        t, hit = closest_hit(ps, tuple(p), tuple(-n), 0.0, np.inf, prim, True, False)
        assert hit >= ps.tri_base and hit != prim and 1.0 < t < 3.0
        t_self, hit_self = closest_hit(ps, tuple(p), tuple(n), 0.0, np.inf, prim, False, False)
        assert hit_self == -1  # outward from a convex-ish closed mesh: nothing else in the way


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_closed_mesh_is_watertight_at_shared_vertices_and_edges(precision: str) -> None:
    """Rays from the centre of the closed icosphere: towards every vertex (the ray passes exactly through the
    vertex, shared by 5 or 6 triangles), every edge midpoint (on the shared edge to rounding) and random
    directions. Every one must hit (Woop's test: a ray through a shared edge or vertex hits at least one of its
    triangles); a lost ray is counted."""
    dt = np.dtype(precision).type
    obj = _mesh(3)
    v, f = obj["vertices"], obj["triangles"]
    edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    rng = np.random.default_rng(3)
    dirs = np.concatenate([v, 0.5 * (v[edges[:, 0]] + v[edges[:, 1]]), rng.normal(size=(4000, 3))])
    dirs = (dirs / np.linalg.norm(dirs, axis=1, keepdims=True)).astype(dt)
    o = np.zeros_like(dirs)
    for accel in ("bvh", "none"):
        t, ob = closest_hit_batch(pack_scene({"material": {"m": material()}, "object": [obj]}, precision,
                                             accel=accel), o, dirs)
        lost = int(np.count_nonzero(ob < 0))
        assert lost == 0, f"{lost} rays through shared vertices/edges lost ({accel})"
        assert np.all((t > 0.8) & (t < 1.2))
        occluded = any_hit_batch(pack_scene({"material": {"m": material()}, "object": [obj]}, precision,
                                            accel=accel), o, dirs, tmax=np.full(len(o), 2.0, dt))
        assert occluded.all()


def _mesh_scene(as_polygons: bool, width: int = 32, height: int = 24) -> dict:
    obj = _mesh(1)
    v, f = obj["vertices"], obj["triangles"]
    names = ["glass" if k % 3 else "mirror" for k in range(len(f))]
    if as_polygons:
        objs = [{"type": "polygon", "vertices": v[t].tolist(), "material": nm} for t, nm in zip(f, names, strict=True)]
    else:
        objs = [{**obj, "material": "glass", "triangle_materials": names}]
    mats = {"glass": material((0.9, 0.9, 1.0), ks=0.3, kr=0.2, kt=0.6, ior=1.5),
            "mirror": material((1.0, 0.6, 0.6), ks=0.5, kr=0.5), "floor": material((0.5, 0.8, 0.5))}
    objs.append({"type": "plane", "point": [0.0, -1.2, 0.0], "normal": [0.0, 1.0, 0.0], "material": "floor"})
    return scene(objs, mats, [{"position": [2.0, 4.0, 4.0]}, {"position": [-3.0, 2.0, 1.0]}],
                 width=width, height=height)


@pytest.mark.parametrize("accel", ["none", "bvh"])
def test_mesh_renders_like_the_same_triangles_as_polygons(accel: str) -> None:
    a = rt.render(_mesh_scene(False), accel=accel)
    b = rt.render(_mesh_scene(True), accel=accel)
    assert a.rays == b.rays
    assert a.rays["refracted"] > 0 and a.rays["reflected"] > 0
    assert a.info["accel"]["path"] == ("bvh" if accel == "bvh" else "brute-force")
    np.testing.assert_allclose(a.image, b.image, rtol=0, atol=MESH_VS_POLYGON_TOL)
    # per-triangle materials are used: the mirror triangles are redder than the glass ones somewhere
    assert np.any(np.abs(a.image[..., 0] - a.image[..., 2]) > 0.05)


def test_pixel_trace_of_a_mesh_equals_the_kernel_and_names_the_triangle() -> None:
    sc = _mesh_scene(False, 24, 18)
    image = rt.render(sc).image
    rng = np.random.default_rng(5)
    seen_triangles = set()
    for x, y in [(12, 9), *zip(rng.integers(0, 24, 30), rng.integers(0, 18, 30), strict=True)]:
        tr = trace_pixel(sc, int(x), int(y))
        np.testing.assert_allclose(np.asarray(tr.value), image[y, x], rtol=0, atol=1e-12)
        hit = tr.samples[0].root.hit
        if hit is not None and hit.kind == "mesh":
            assert hit.object == 0 and 0 <= hit.triangle < len(sc["object"][0]["triangles"])
            assert hit.material == sc["object"][0]["triangle_materials"][hit.triangle]
            seen_triangles.add(hit.triangle)
    assert len(seen_triangles) >= 5


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_packed_mesh_and_bvh_fit_in_200_bytes_per_triangle(precision: str) -> None:
    obj = _mesh(5)
    ps = pack_scene({"material": {"m": material()}, "object": [obj]}, precision)
    per_tri = packed_bytes(ps)["total"] / len(obj["triangles"])
    assert accel_path(ps)["path"] == "bvh"
    assert per_tri <= 200.0, per_tri
