"""Set cover: Chvátal's greedy against the exact ILP (Sec. II-C-3)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.core.set_cover import (
    covered_count,
    greedy_set_cover,
    ilp_set_cover,
    ilp_set_cover_status,
    reduce_instance,
    required_count,
)


def arr(*xs):
    return np.array(xs, dtype=np.int64)


def covers(sets, chosen, universe):
    got = set().union(*(set(sets[j].tolist()) for j in chosen)) if chosen else set()
    return len(got & set(universe.tolist()))


def brute_force_minimum(sets, universe, threshold):
    coverable = set(universe.tolist()) & set().union(*(set(s.tolist()) for s in sets))
    need = required_count(threshold, len(coverable))
    for k in range(len(sets) + 1):
        for combo in itertools.combinations(range(len(sets)), k):
            if covers(sets, list(combo), universe) >= need:
                return k
    raise AssertionError("unreachable: all sets together cover everything coverable")


# --- known answers --------------------------------------------------------------------------------------


def test_required_count_rounds_up_with_float_slack():
    assert required_count(0.95, 20) == 19  # 0.95 * 20 is 18.999999999999996 in floats
    assert required_count(0.95, 21) == 20
    assert required_count(1.0, 7) == 7
    assert required_count(0.5, 0) == 0


def test_greedy_optimal_on_disjoint_and_nested_sets():
    sets = [arr(0, 1, 2), arr(3, 4), arr(5), arr(0, 1)]
    universe = np.arange(6)
    assert greedy_set_cover(sets, universe, 1.0) == [0, 1, 2]
    assert ilp_set_cover(sets, universe, 1.0) == [0, 1, 2]


def test_classic_instance_where_greedy_loses_and_ilp_finds_the_optimum():
    # Two rows of 7 cover everything; greedy is lured by the 8-element set that straddles them.
    rows = [np.arange(0, 7), np.arange(7, 14)]
    lures = [arr(0, 1, 2, 3, 7, 8, 9, 10), arr(4, 5, 11, 12), arr(6, 13)]
    sets = lures + rows
    universe = np.arange(14)
    assert greedy_set_cover(sets, universe, 1.0) == [0, 1, 2]
    result = ilp_set_cover_status(sets, universe, 1.0)
    assert result.chosen == [3, 4] and result.proven_optimal


def test_threshold_below_one_needs_fewer_sets():
    sets = [np.arange(0, 10), np.arange(10, 18), np.arange(18, 20)]
    universe = np.arange(20)
    assert greedy_set_cover(sets, universe, 1.0) == [0, 1, 2]
    assert greedy_set_cover(sets, universe, 0.9) == [0, 1]  # 18 of 20
    assert ilp_set_cover(sets, universe, 0.9) == [0, 1]
    assert greedy_set_cover(sets, universe, 0.5) == [0]
    assert ilp_set_cover(sets, universe, 0.5) == [0]


def test_ilp_prefers_containers_and_the_lowest_of_equal_sets():
    # set 2 lies inside set 0, set 1 equals set 0: only sets 0 and 3 are worth choosing
    sets = [arr(0, 1, 2, 3), arr(0, 1, 2, 3), arr(1, 2), arr(4, 5)]
    result = ilp_set_cover_status(sets, np.arange(6), 1.0)
    assert result.chosen == [0, 3] and result.proven_optimal


def test_ilp_proves_optimality_by_bound_or_by_search():
    # disjoint sets: greedy is optimal and meets the LP bound, no branching needed
    easy = ilp_set_cover_status([arr(0, 1), arr(2, 3), arr(4)], np.arange(5), 1.0)
    assert easy.proven_optimal and "LP bound" in easy.message
    # the classic instance: greedy's 3 sets must be beaten by the search
    rows = [np.arange(0, 7), np.arange(7, 14)]
    lures = [arr(0, 1, 2, 3, 7, 8, 9, 10), arr(4, 5, 11, 12), arr(6, 13)]
    hard = ilp_set_cover_status(lures + rows, np.arange(14), 1.0)
    assert hard.proven_optimal and hard.chosen == [3, 4] and "LP bound" not in hard.message


def test_uncoverable_elements_are_left_out_of_the_universe():
    # 100 and 101 are in no set: "cover everything" means everything coverable
    sets = [arr(0, 1), arr(2, 3)]
    universe = arr(0, 1, 2, 3, 100, 101)
    assert greedy_set_cover(sets, universe, 1.0) == [0, 1]
    assert ilp_set_cover(sets, universe, 1.0) == [0, 1]
    inst = reduce_instance(sets, universe, 1.0)
    assert (inst.n_universe, inst.n_coverable, inst.required) == (6, 4, 4)


def test_ties_go_to_the_lowest_index():
    sets = [arr(5, 6), arr(0, 1), arr(0, 1), arr(5, 6)]
    assert greedy_set_cover(sets, arr(0, 1, 5, 6), 0.5) == [0]
    assert greedy_set_cover(sets, arr(0, 1, 5, 6), 1.0) == [0, 1]


def test_elements_outside_the_universe_and_duplicates_are_ignored():
    sets = [arr(1, 1, 2, 99), arr(3, 2, -5)]
    assert greedy_set_cover(sets, arr(3, 1, 2, 2), 1.0) == [0, 1]


def test_empty_inputs():
    assert greedy_set_cover([], arr(1, 2), 1.0) == []
    assert ilp_set_cover([arr()], arr(1, 2), 1.0) == []
    assert greedy_set_cover([arr(1)], arr(), 1.0) == []


def test_element_classes_merge_identical_membership_exactly():
    sets = [np.arange(0, 50), np.arange(25, 75)]
    inst = reduce_instance(sets, np.arange(100), 1.0)
    # classes: only set 0 (25 cells), both (25), only set 1 (25); 25 cells uncoverable
    assert sorted(inst.weights.tolist()) == [25, 25, 25]
    assert inst.incidence.shape == (2, 3) and inst.n_coverable == 75
    assert covered_count(inst, [0]) == 50 and covered_count(inst, [0, 1]) == 75


def test_validation_names_the_bad_value():
    with pytest.raises(ValueError, match="threshold"):
        greedy_set_cover([arr(1)], arr(1), 0.0)
    with pytest.raises(ValueError, match="threshold"):
        ilp_set_cover([arr(1)], arr(1), 1.5)
    with pytest.raises(ValueError, match=r"sets\[1\]"):
        greedy_set_cover([arr(1), np.array([0.5])], arr(1), 1.0)
    with pytest.raises(ValueError, match="universe"):
        greedy_set_cover([arr(1)], np.ones((2, 2), dtype=int), 1.0)
    with pytest.raises(ValueError, match="time_limit_s"):
        ilp_set_cover([arr(1)], arr(1), 1.0, time_limit_s=0.0)
    with pytest.raises(ValueError, match="required"):
        reduce_instance([arr(1)], arr(1, 2), 1.0, required=2)


def test_time_limit_is_reported_and_the_answer_still_covers():
    rng = np.random.default_rng(7)
    universe = np.arange(3000)
    sets = [np.unique(rng.integers(0, 3000, 120)) for _ in range(300)]
    result = ilp_set_cover_status(sets, universe, 0.97, time_limit_s=1e-3)
    assert not result.proven_optimal
    inst = reduce_instance(sets, universe, 0.97)
    assert covered_count(inst, result.chosen) >= inst.required
    # a stopped solver's incumbent can be poor: never worse than greedy
    assert len(result.chosen) <= len(greedy_set_cover(sets, universe, 0.97))


# --- properties: greedy against the exact optimum ------------------------------------------------------


@st.composite
def instances(draw):
    n_elem = draw(st.integers(1, 14))
    n_sets = draw(st.integers(1, 7))
    sets = [
        np.array(sorted(draw(st.sets(st.integers(0, n_elem + 2), max_size=n_elem))), dtype=np.int64)
        for _ in range(n_sets)
    ]
    threshold = draw(st.sampled_from([0.5, 0.8, 0.95, 1.0]))
    return sets, np.arange(n_elem), threshold


@settings(max_examples=80, deadline=None)
@given(instances())
def test_both_cover_the_threshold_ilp_is_minimum_and_greedy_never_beats_it(instance):
    sets, universe, threshold = instance
    inst = reduce_instance(sets, universe, threshold)
    greedy = greedy_set_cover(sets, universe, threshold)
    exact = ilp_set_cover_status(sets, universe, threshold)
    assert exact.proven_optimal
    for chosen in (greedy, exact.chosen):
        assert chosen == sorted(set(chosen)) and all(0 <= j < len(sets) for j in chosen)
        assert covers(sets, chosen, universe) >= inst.required
        assert covered_count(inst, chosen) == covers(sets, chosen, universe)
    assert len(exact.chosen) == brute_force_minimum(sets, universe, threshold)
    assert len(greedy) >= len(exact.chosen)
