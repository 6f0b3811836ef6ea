"""reference_tracer.bvh: the builders on preallocated arrays (every primitive in one leaf, boxes that contain
their primitives, the wide collapse) and the stable sort of the median split."""

from __future__ import annotations

import numpy as np
import pytest

from reference_tracer.bvh import WIDTH, _sort_by_key, build_bvh, collapse_bvh


@pytest.mark.parametrize("n", [1, 2, 5, 64, 3000])
def test_every_primitive_is_in_exactly_one_leaf_inside_its_boxes(n: int) -> None:
    rng = np.random.default_rng(n)
    c = rng.uniform(-5, 5, (n, 3))
    c[: n // 3, 0] = 1.0  # ties on one axis
    r = rng.uniform(0.01, 0.5, (n, 1))
    bounds = np.hstack([c - r, c + r])
    nb, info, prims = build_bvh(bounds)
    assert sorted(prims.tolist()) == list(range(n))
    seen = np.zeros(n, np.int64)
    for node in range(nb.shape[0]):
        first, count = info[node, 0], info[node, 1]
        if count > 0:
            leaf = prims[first:first + count]
            seen[leaf] += 1
            assert np.all(bounds[leaf, :3] >= nb[node, :3]) and np.all(bounds[leaf, 3:] <= nb[node, 3:])
    assert np.all(seen == 1)
    wb, wc, wn = collapse_bvh(nb, info)
    assert wb.shape[1:] == (6, WIDTH) and wc.shape == wn.shape == (wb.shape[0], WIDTH)
    assert int(wn[wn > 0].sum()) == n  # the wide leaves hold every primitive once
    empty = wn < 0
    assert np.all(np.isinf(wb[:, :3, :][np.broadcast_to(empty[:, None, :], wb[:, :3, :].shape)]))


def test_median_split_sort_is_stable_and_ordered() -> None:
    rng = np.random.default_rng(7)
    key = np.round(rng.uniform(0, 5, 500))  # many ties
    prims = rng.permutation(500).astype(np.int32)
    s, e = 40, 460
    expect = prims.copy()
    expect[s:e] = prims[s:e][np.argsort(key[prims[s:e]], kind="stable")]
    scratch = np.empty(500, np.int32), np.empty(500), np.empty(500)
    _sort_by_key(prims, s, e, key, *scratch)
    assert np.array_equal(prims, expect)
