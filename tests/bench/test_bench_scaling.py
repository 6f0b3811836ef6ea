"""Object-count scaling: closest hit of the same rays against 1, 10, 100 and 1 000 spheres, reference tracer
and Mitsuba side by side (how cost grows with the scene).

Rays: ``config()["scaling_rays"]`` (1 M full; quick: 128 k for 1 and 10 spheres, 64 k for 100, 32 k for
1 000) from (0, 0, 30) towards the square [−10, 10]² of
z = 0; spheres: :func:`benchkit.random_spheres` (total cross-section about constant, so the hit rate does not
change with the count). Output per ray: ``t`` and the sphere index. Bound: 28 B/ray (float32 rays).
The reference tracer is expected to use its BVH above its object-count threshold and brute force below it.
"""

from __future__ import annotations

from typing import Any

import benchkit as B
import numpy as np
import pytest
from conftest import Peer, measure

pytestmark = pytest.mark.bench
R = pytest.importorskip("reference_tracer")

COUNTS = [1, 10, 100, 1000]


def _setup(count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    # quick: fewer rays for the costlier counts, so every call lasts long enough (≥ ~1 ms) to time steadily
    n = B.config()["scaling_rays"] if not B.quick() else {1: 1 << 17, 10: 1 << 17, 100: 1 << 16}.get(count, 1 << 15)
    o, d = B.scaling_rays(n)
    centers, radii = B.random_spheres(count)
    return o, d, centers, radii, n


@pytest.mark.parametrize("count", COUNTS)
def test_scaling_reference(benchmark: Any, mitsuba: Peer, count: int) -> None:
    """Closest hit against ``count`` spheres with the reference tracer (BVH above its threshold)."""
    o, d, centers, radii, n = _setup(count)
    packed = R.pack_scene(B.spheres_scene(centers, radii), "float32")  # accel="auto"
    holder: dict[str, Any] = {}

    def work() -> None:
        holder["t"], holder["obj"] = R.closest_hit_batch(packed, o, d)

    peer = mitsuba.query(centers, radii, o, d)
    extra = measure(benchmark, kernel="closest-hit", engine="reference", work=work, n_rays=n,
                    bound_rays=(o, d), rounds=B.config()["scaling_rounds"], source="reference_tracer",
                    peer=peer, peer_info=mitsuba.info(),
                    objects=count, dtype="float32")
    extra["hit_fraction"] = float(np.isfinite(holder["t"]).mean())
    extra["accelerated"] = B.accelerated(count)


@pytest.mark.parametrize("count", COUNTS)
def test_scaling_mitsuba(benchmark: Any, mitsuba: Peer, count: int) -> None:
    """The same query through Mitsuba's ``ray_intersect_preliminary`` (its own BVH), as a benchmark row of its
    own so the report can plot both engines; never slowed down and never gated."""
    o, d, centers, radii, n = _setup(count)
    query = mitsuba.query(centers, radii, o, d)
    if query is None:
        pytest.skip(f"Mitsuba peer unavailable: {mitsuba.reason}")
    measure(benchmark, kernel="closest-hit", engine="mitsuba", work=query, n_rays=n, bound_rays=(o, d),
            rounds=B.config()["scaling_rounds"], source="mitsuba", work_per_call=1, peer_info=mitsuba.info(),
            objects=count, dtype="float32")
