"""Per-primitive intersection throughput: ray/sphere (textbook and robust quadratic, float32 and float64),
ray/plane, ray/polygon (convex and concave), ray/triangle, and any-hit shadow rays — each with Mitsuba's
answer to the same rays as the peer (where Mitsuba can express the primitive; float32).

Each benchmark intersects ``config()["rays"]`` rays (1 M) with one primitive and writes one ``t`` per ray
(``∞`` = miss). Bytes per ray of the bound (the streaming copy of the same arrays): 6 components read + one
value written = 28 B in float32, 56 B in float64. The float32 ray/sphere benchmarks also time Mitsuba's
``ray_intersect_preliminary`` on the same rays against the same sphere (the peer).
"""

from __future__ import annotations

from typing import Any

import benchkit as B
import mitsuba_peer
import numpy as np
import pytest
from conftest import Peer, measure

pytestmark = pytest.mark.bench
R = pytest.importorskip("reference_tracer")
SRC = "reference_tracer"

DTYPES = {"float32": np.float32, "float64": np.float64}


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("form", ["robust", "textbook"])
def test_sphere(benchmark: Any, mitsuba: Peer, form: str, dtype: str) -> None:
    """1 M rays against 1 unit sphere (about half hit); ``form`` is the quadratic's formulation.

    Bound: 28 B/ray (float32) or 56 B/ray (float64). Peer: Mitsuba llvm on the same rays — in float32 for both
    rows (its llvm_ad_rgb variant is single precision; the float64 row's ``ratio_to_mitsuba`` says
    ``mitsuba_precision = "float32"``)."""
    dt = DTYPES[dtype]
    n = B.config()["rays"]
    o, d = B.sphere_rays(n, dt)
    c = np.zeros(3, dt)
    r = dt(1.0)
    out = np.empty(n, dt)
    textbook = form == "textbook"
    peer = mitsuba.query(np.zeros((1, 3)), np.ones(1), o, d)
    extra = measure(benchmark, kernel=f"sphere-{form}", engine="reference",
                    work=lambda: R.intersect_sphere_batch(o, d, c, r, out_t=out, textbook=textbook),
                    n_rays=n, bound_rays=(o, d), rounds=B.config()["rounds"], source=SRC, peer=peer,
                    peer_info=mitsuba.info(), objects=1, dtype=dtype)
    if dtype != "float32" and "ratio_to_mitsuba" in extra:
        extra["mitsuba_precision"] = "float32"  # Mitsuba's llvm_ad_rgb variant is single precision
    hit = float(np.isfinite(out).mean())
    assert 0.4 < hit < 0.65, f"hit fraction {hit:.3f}: the kernel does not compute what the benchmark claims"
    extra["hit_fraction"] = hit


#: Mitsuba has no infinite plane: its peer is a 2·10⁵-wide square of two triangles in y = 0
PLANE_QUAD = np.array([[-1e5, 0.0, -1e5], [1e5, 0.0, -1e5], [1e5, 0.0, 1e5], [-1e5, 0.0, 1e5]])
PLANE_QUAD_FACES = np.array([[0, 2, 1], [0, 3, 2]])


def test_plane(benchmark: Any, mitsuba: Peer) -> None:
    """1 M rays in random directions from (0, 1, 3) against the plane y = 0 (half hit). Bound 28 B/ray.
    Peer: Mitsuba's closest hit with a 2·10⁵-wide two-triangle square in y = 0 (no infinite plane there)."""
    n = B.config()["rays"]
    o, d = B.plane_rays(n)
    p = np.zeros(3, np.float32)
    nrm = np.array([0.0, 1.0, 0.0], np.float32)
    out = np.empty(n, np.float32)
    peer = mitsuba.query_mesh(PLANE_QUAD, PLANE_QUAD_FACES, o, d)
    measure(benchmark, kernel="plane", engine="reference", work=lambda: B.plane_batch(o, d, p, nrm, out),
            n_rays=n, bound_rays=(o, d), rounds=B.config()["rounds"], source=SRC + "+bench-driver",
            peer=peer, peer_info=mitsuba.info(), objects=1, dtype="float32")
    assert 0.4 < float(np.isfinite(out).mean()) < 0.6


@pytest.mark.parametrize("shape", ["convex", "concave"])
def test_polygon(benchmark: Any, mitsuba: Peer, shape: str) -> None:
    """1 M rays at the square [−1.2, 1.2]² against a convex hexagon (6 vertices) or a concave 8-vertex
    polygon in z = 0: plane hit + even–odd inside test. Bound 28 B/ray (the vertices stay in cache).
    Peer: Mitsuba's closest hit with the polygon ear-clipped into a triangle mesh."""
    n = B.config()["rays"]
    o, d = B.polygon_rays(n)
    verts = np.ascontiguousarray(B.CONVEX_POLYGON if shape == "convex" else B.CONCAVE_POLYGON, np.float32)
    nrm = B.newell_normal(verts.astype(np.float64)).astype(np.float32)
    out = np.empty(n, np.float32)
    peer = mitsuba.query_mesh(verts, mitsuba_peer.ear_clip(verts[:, :2]), o, d)
    measure(benchmark, kernel=f"polygon-{shape}", engine="reference",
            work=lambda: B.polygon_batch(o, d, verts, nrm, out), n_rays=n, bound_rays=(o, d),
            rounds=B.config()["rounds"], source=SRC + "+bench-driver", peer=peer,
            peer_info=mitsuba.info(), objects=1,
            vertices=len(verts), dtype="float32")
    hit = float(np.isfinite(out).mean())
    assert 0.2 < hit < 0.8, f"hit fraction {hit:.3f}"


def test_triangle(benchmark: Any, mitsuba: Peer) -> None:
    """1 M rays at the square [−1.2, 1.2]² against one triangle in z = 0 (watertight Woop). 28 B/ray.
    Peer: Mitsuba's closest hit with the same one-triangle mesh."""
    n = B.config()["rays"]
    o, d = B.polygon_rays(n)
    v = np.ascontiguousarray(B.TRIANGLE, np.float32)
    out = np.empty(n, np.float32)
    peer = mitsuba.query_mesh(v, np.array([[0, 1, 2]]), o, d)
    measure(benchmark, kernel="triangle", engine="reference",
            work=lambda: R.intersect_triangle_batch(o, d, v[0], v[1], v[2], out_t=out), n_rays=n,
            bound_rays=(o, d), rounds=B.config()["rounds"], source=SRC, peer=peer, peer_info=mitsuba.info(),
            objects=1, dtype="float32")
    hit = float(np.isfinite(out).mean())
    assert 0.2 < hit < 0.6, f"hit fraction {hit:.3f}"


def test_any_hit_shadow(benchmark: Any, mitsuba: Peer) -> None:
    """1 M (quick: 32 k) shadow rays from floor points to a point light against 10 spheres (the canonical
    scene's three and a ring of seven): any hit with 0 < t < distance to the light, early exit
    (``any_hit_batch``; 10 spheres ≤ BVH_THRESHOLD: brute force). Output: one bool per ray.
    Bound 28 B/ray (the ray arrays; the per-ray tmax adds 4 B/ray the bound does not stream).
    Peer: Mitsuba's any-hit ``scene.ray_test`` with ``maxt`` = distance to the light."""
    n = B.config()["shadow_rays"]
    o, d, tmax = B.shadow_rays(n)
    centers, radii = B.shadow_blockers()
    packed = R.pack_scene(B.spheres_scene(centers, radii), "float32")
    holder: dict[str, np.ndarray] = {}

    def work() -> None:
        holder["out"] = R.any_hit_batch(packed, o, d, tmax=tmax)

    peer = mitsuba.query_shadow(centers, radii, o, d, tmax)
    extra = measure(benchmark, kernel="any-hit-shadow", engine="reference", work=work, n_rays=n,
                    bound_rays=(o, d), rounds=B.config()["rounds"], source=SRC, peer=peer,
                    peer_info=mitsuba.info(), objects=len(radii),
                    dtype="float32")
    frac = float(holder["out"].mean())
    assert 0.02 < frac < 0.9, f"occluded fraction {frac:.3f}"
    extra["occluded_fraction"] = frac
