"""reference_tracer.bvh: the builders on preallocated arrays (every primitive in one leaf, boxes that contain
their primitives, the wide collapse) and the quickselect of the median split."""

from __future__ import annotations

import numpy as np
import pytest

from reference_tracer.bvh import WIDTH, _select_median, build_bvh, collapse_bvh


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


def test_median_select_partitions_rows_and_keeps_them_together() -> None:
    rng = np.random.default_rng(7)
    c = np.round(rng.uniform(0, 5, (500, 3)))  # many ties
    b = np.hstack([c - 1.0, c + 1.0])
    ids = rng.permutation(500).astype(np.int32)
    rows = {int(i): (tuple(b[k]), tuple(c[k])) for k, i in enumerate(ids)}
    s, e = 40, 460
    before = ids.copy()
    mid = _select_median(b, c, ids, s, e, 1)
    assert mid == (s + e) // 2
    assert c[s:mid, 1].max() <= c[mid:e, 1].min()
    assert np.array_equal(ids[:s], before[:s]) and np.array_equal(ids[e:], before[e:])
    assert all(rows[int(i)] == (tuple(b[k]), tuple(c[k])) for k, i in enumerate(ids))  # rows moved whole
