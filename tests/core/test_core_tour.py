"""The route (paper Sec. III-B): an open path from the robot by 2-opt and Or-opt, against exact search."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.core.paths import GridGraph, pairwise_path_lengths
from planner.core.tour import (
    UNREACHABLE_REASON,
    brute_force_open_path,
    held_karp_open_path,
    improve_open_path,
    nearest_neighbour_order,
    open_path_length,
    plan_route,
)
from planner.grid import GridSpec


def euclidean(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    return np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))


points_strategy = st.integers(0, 8).flatmap(
    lambda n: st.lists(
        st.tuples(st.floats(-50, 50, allow_nan=False), st.floats(-50, 50, allow_nan=False)),
        min_size=n + 1,
        max_size=n + 1,
    )
)


def test_points_on_a_line_are_visited_in_order():
    dist = euclidean([(0, 0), (3, 0), (1, 0), (5, 0), (2, 0), (4, 0)])
    route = plan_route(dist)
    assert route.order == (2, 4, 1, 5, 3)
    assert route.length_m == pytest.approx(5.0)
    assert route.dropped == ()


def test_robot_in_the_middle_of_a_line_takes_the_short_side_first():
    # Targets at -1, 2, 3: going left first costs 1 + 3 + 1 = 5, right first 2 + 1 + 4 = 7.
    dist = euclidean([(0, 0), (2, 0), (-1, 0), (3, 0)])
    route = plan_route(dist)
    assert route.order == (2, 1, 3)
    assert route.length_m == pytest.approx(5.0)
    assert held_karp_open_path(dist) == ((2, 1, 3), pytest.approx(5.0))


def test_square_is_walked_round_not_across():
    # Robot at one corner of the unit square; the open path along three sides has length 3.
    dist = euclidean([(0, 0), (1, 1), (0, 1), (1, 0)])
    route = plan_route(dist)
    assert route.length_m == pytest.approx(3.0)
    assert route.order in ((2, 1, 3), (3, 1, 2))


def test_nearest_neighbour_trap_is_repaired():
    # NN from the robot goes right to 1 then must come all the way back past the robot.
    dist = euclidean([(0, 0), (1, 0), (-1.5, 0), (-3, 0), (-4.5, 0), (8, 0)])
    nn = nearest_neighbour_order(dist)
    route = plan_route(dist)
    assert nn == (1, 2, 3, 4, 5)
    assert route.length_m < open_path_length(dist, nn)
    assert route.length_m == pytest.approx(held_karp_open_path(dist)[1])


def test_unreachable_targets_are_dropped_with_a_reason():
    dist = euclidean([(0, 0), (1, 0), (50, 50), (2, 0)])
    dist[2, :] = dist[:, 2] = np.inf
    dist[2, 2] = 0.0
    route = plan_route(dist)
    assert route.order == (1, 3)
    assert route.dropped == ((2, UNREACHABLE_REASON),)
    assert route.length_m == pytest.approx(2.0)


def test_no_targets_and_only_unreachable_ones():
    assert plan_route(np.zeros((1, 1))) == plan_route(np.zeros((1, 1)))
    assert plan_route(np.zeros((1, 1))).order == ()
    dist = np.array([[0.0, np.inf], [np.inf, 0.0]])
    route = plan_route(dist)
    assert (
        route.order == () and route.length_m == 0.0 and route.dropped == ((1, UNREACHABLE_REASON),)
    )


def test_bad_matrices_are_refused_with_the_offending_entry():
    with pytest.raises(ValueError, match="symmetric"):
        plan_route(np.array([[0.0, 1.0], [2.0, 0.0]]))
    with pytest.raises(ValueError, match="NaN"):
        plan_route(np.array([[0.0, np.nan], [np.nan, 0.0]]))
    with pytest.raises(ValueError, match="negative"):
        plan_route(np.array([[0.0, -1.0], [-1.0, 0.0]]))
    with pytest.raises(ValueError, match="square"):
        plan_route(np.zeros((2, 3)))
    # Both reachable from the robot but not from each other: not path lengths.
    dist = np.array([[0.0, 1.0, 1.0], [1.0, 0.0, np.inf], [1.0, np.inf, 0.0]])
    with pytest.raises(ValueError, match="not from each other"):
        plan_route(dist)


def test_held_karp_matches_hand_computed_asymmetric_case():
    dist = np.array([[0, 1, 10, 10], [10, 0, 1, 10], [10, 10, 0, 1], [1, 10, 10, 0]], dtype=float)
    assert held_karp_open_path(dist) == ((1, 2, 3), 3.0)
    assert brute_force_open_path(dist) == ((1, 2, 3), 3.0)


@settings(max_examples=60, deadline=None)
@given(points=points_strategy)
def test_held_karp_equals_brute_force(points):
    dist = euclidean(points)
    hk_order, hk_len = held_karp_open_path(dist)
    _, bf_len = brute_force_open_path(dist)
    assert hk_len == pytest.approx(bf_len, rel=1e-12, abs=1e-12)
    assert open_path_length(dist, hk_order) == pytest.approx(hk_len, rel=1e-12, abs=1e-12)
    assert sorted(hk_order) == list(range(1, len(points)))


def _is_local_optimum(dist: np.ndarray, order: tuple[int, ...]) -> bool:
    """Independent check: no 2-opt reversal and no Or-opt move of 1-3 targets shortens the path."""
    base = open_path_length(dist, order)
    tol = 1e-9 * (1 + base)
    seq = list(order)
    m = len(seq)
    for i, j in itertools.combinations(range(m), 2):
        cand = seq[:i] + seq[i : j + 1][::-1] + seq[j + 1 :]
        if open_path_length(dist, cand) < base - tol:
            return False
    for length in (1, 2, 3):
        for i in range(m - length + 1):
            seg, rest = seq[i : i + length], seq[:i] + seq[i + length :]
            for k in range(len(rest) + 1):
                for piece in (seg, seg[::-1]):
                    if open_path_length(dist, rest[:k] + piece + rest[k:]) < base - tol:
                        return False
    return True


@settings(max_examples=100, deadline=None)
@given(points=points_strategy, seed=st.integers(0, 2**32 - 1))
def test_route_properties_on_random_metric_instances(points, seed):
    dist = euclidean(points)
    n = len(points) - 1
    route = plan_route(dist)
    assert sorted(route.order) == list(range(1, n + 1))
    assert route.length_m == pytest.approx(
        open_path_length(dist, route.order), rel=1e-12, abs=1e-12
    )
    slack = 1e-9 * (1 + route.length_m)
    assert route.length_m <= open_path_length(dist, nearest_neighbour_order(dist)) + slack
    assert route.length_m <= open_path_length(dist, tuple(range(1, n + 1))) + slack
    assert _is_local_optimum(dist, route.order)
    optimum = brute_force_open_path(dist)[1]
    assert route.length_m >= optimum - slack
    # With random restarts the result is within a few per cent of the optimum.
    restarted = plan_route(dist, np.random.default_rng(seed))
    assert restarted.length_m <= route.length_m + slack
    assert restarted.length_m <= 1.05 * optimum + slack


def test_mean_quality_on_a_fixed_set_against_held_karp():
    rng = np.random.default_rng(12345)
    ratios = []
    for _ in range(60):
        dist = euclidean(rng.uniform(0, 20, size=(11, 2)))
        ratios.append(plan_route(dist).length_m / held_karp_open_path(dist)[1])
    assert min(ratios) >= 1 - 1e-12
    assert np.mean(ratios) <= 1.01


def test_same_seed_same_route():
    dist = euclidean(np.random.default_rng(3).uniform(0, 10, size=(10, 2)))
    a = plan_route(dist, np.random.default_rng(9))
    b = plan_route(dist, np.random.default_rng(9))
    assert a == b


def test_improvement_never_lengthens_its_start():
    dist = euclidean(np.random.default_rng(4).uniform(0, 10, size=(9, 2)))
    start = (8, 1, 7, 2, 6, 3, 5, 4)
    order, length = improve_open_path(dist, start)
    assert sorted(order) == list(range(1, 9))
    assert length <= open_path_length(dist, start)


def test_route_on_grid_path_lengths_matches_held_karp():
    # Two rooms joined by a door; path lengths, not straight lines, decide the order.
    mask = np.ones((20, 30), dtype=bool)
    mask[:, 15] = False
    mask[17:19, 15] = True
    spec = GridSpec(0.1, 0.0, 0.0, 20, 30)
    pts = np.array([[2, 2], [2, 17], [10, 12], [18, 25], [5, 28], [15, 5], [8, 20]])
    dist = pairwise_path_lengths(GridGraph(mask, spec), pts)
    assert np.all(np.isfinite(dist))
    route = plan_route(dist)
    exact = held_karp_open_path(dist)
    assert route.length_m == pytest.approx(exact[1])
    # (2, 17) is 1.5 m from (2, 2) in a straight line but only reachable through the door at the top.
    assert dist[0, 1] > 2 * 1.5
    assert math.isclose(route.length_m, open_path_length(dist, route.order))
