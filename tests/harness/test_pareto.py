"""The Pareto front (both coordinates minimised) on hand-made point sets, ties included, and against the
O(n²) definition on random sets; "time to reach error ≤ x"."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from harness.pareto import pareto_front, pareto_front_bruteforce, time_to_reach


def test_hand_made_front():
    #        0    1    2    3    4    5    6
    times = [1.0, 2.0, 3.0, 4.0, 2.5, 1.5, 5.0]
    errs = [0.9, 0.5, 0.2, 0.1, 0.6, 0.95, 0.1]
    # 4 (2.5, 0.6) is dominated by 1 (2.0, 0.5); 5 (1.5, 0.95) by 0 (1.0, 0.9); 6 (5.0, 0.1) by 3 (4.0, 0.1)
    assert pareto_front(times, errs) == [0, 1, 2, 3]


def test_ties():
    # identical points: neither dominates the other, both on the front
    assert pareto_front([1.0, 1.0, 2.0], [0.5, 0.5, 0.1]) == [0, 1, 2]
    # same time, larger error: dominated
    assert pareto_front([1.0, 1.0], [0.5, 0.7]) == [0]
    # same error, larger time: dominated
    assert pareto_front([1.0, 3.0], [0.5, 0.5]) == [0]
    # a duplicated dominated point stays off
    assert pareto_front([1.0, 2.0, 2.0], [0.1, 0.5, 0.5]) == [0]


def test_non_finite_points_take_no_part():
    times = [1.0, float("nan"), None, 0.5, 2.0]
    errs = [0.5, 0.0, 0.0, math.inf, 0.1]
    assert pareto_front(times, errs) == [0, 4]
    assert pareto_front([], []) == []
    with pytest.raises(ValueError):
        pareto_front([1.0], [])


def test_single_and_dominating_point():
    assert pareto_front([3.0], [0.3]) == [0]
    assert pareto_front([2.0, 1.0, 3.0], [0.2, 0.1, 0.3]) == [1]


coords = st.floats(min_value=0, max_value=10, allow_nan=False).map(lambda x: round(x, 1))


@given(st.lists(st.tuples(coords, coords), max_size=40))
def test_matches_definition(points):
    ts = [p[0] for p in points]
    es = [p[1] for p in points]
    assert pareto_front(ts, es) == pareto_front_bruteforce(ts, es)


def test_time_to_reach():
    times = [1.0, 2.0, 3.0, 0.5]
    errs = [0.2, 0.04, 0.009, 0.5]
    assert time_to_reach(times, errs, 0.1) == 1
    assert time_to_reach(times, errs, 0.05) == 1
    assert time_to_reach(times, errs, 0.01) == 2
    assert time_to_reach(times, errs, 0.001) is None
    assert time_to_reach(times, errs, 0.2) == 0  # ≤ is inclusive
    assert time_to_reach([1.0, 1.0], [0.05, 0.01], 0.1) == 1  # equal times: the lower error
