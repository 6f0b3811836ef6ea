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


@pytest.mark.parametrize("threads", [1, 2])
def test_the_parallel_phase_builds_the_serial_tree(threads: int) -> None:
    """Subtrees built as tasks on Python threads (``task_limit``) give the serial build's tree: the same
    primitive order and, after the wide collapse (which follows child links, not node rows), the same nodes."""
    import numba

    rng = np.random.default_rng(11)
    c = rng.uniform(-5, 5, (20000, 3))
    bounds = np.hstack([c - 0.05, c + 0.05])
    serial = collapse_bvh(*build_bvh(bounds, task_limit=0)[:2])
    prims_serial = build_bvh(bounds, task_limit=0)[2]
    previous = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        nb, info, prims = build_bvh(bounds, task_limit=600)
    finally:
        numba.set_num_threads(previous)
    assert np.count_nonzero(info[:, 1] == -1) > 0  # the tasks' node ranges left unused rows: the phase ran
    assert np.array_equal(prims, prims_serial)
    for a, b in zip(collapse_bvh(nb, info), serial, strict=True):
        assert np.array_equal(a, b)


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
