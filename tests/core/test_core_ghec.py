"""GHEC solver (Sec. II-C-3) with hand-made disc coverage: determinism, invariants, stopping rules."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.core.ghec import sampling_weights, solve_ghec
from planner.core.set_cover import greedy_set_cover
from planner.grid import GridSpec

SPEC = GridSpec(0.1, 0.0, 0.0, 40, 60)  # a 6 m x 4 m room of 0.1 m cells


def disc_cover(spec, radius_m):
    """Coverage = every cell centre within radius_m of the viewpoint (no walls)."""
    rr, cc = np.mgrid[0 : spec.rows, 0 : spec.cols]
    centres = spec.cell_to_world(np.stack([rr, cc], axis=-1)).reshape(-1, 2)

    def cover(xy):
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        d = np.linalg.norm(centres[None, :, :] - xy[:, None, :], axis=2)
        return [np.flatnonzero(row <= radius_m) for row in d]

    return cover


def wall_band(spec, width_cells):
    """Target cells: a band along the four walls of the room (like the informative region)."""
    mask = np.zeros(spec.shape, dtype=bool)
    mask[:width_cells], mask[-width_cells:] = True, True
    mask[:, :width_cells], mask[:, -width_cells:] = True, True
    return mask


def interior_cells(spec, margin_cells):
    rr, cc = np.mgrid[
        margin_cells : spec.rows - margin_cells, margin_cells : spec.cols - margin_cells
    ]
    return spec.cell_to_world(np.stack([rr.ravel(), cc.ravel()], axis=1))


TARGET = wall_band(SPEC, 5)
SAMPLES = interior_cells(SPEC, 3)
COVER = disc_cover(SPEC, 1.6)
CANDIDATES = SPEC.cell_to_world(np.array([[20, 10], [20, 30], [20, 50], [10, 30]]))


def run(seed=0, **kw):
    args = dict(spec=SPEC, solver="greedy", hausdorff_tolerance_m=0.25, max_iterations=10)
    args.update(kw)
    return solve_ghec(CANDIDATES, TARGET, COVER, SAMPLES, 0.95, np.random.default_rng(seed), **args)


def rows_in(points, pool):
    return all((np.abs(pool - p).max(axis=1) < 1e-9).any() for p in points)


def seen_share(points, target, cover):
    seen = np.zeros(target.size, dtype=bool)
    for cells in cover(points):
        seen[cells] = True
    return np.count_nonzero(seen & target.ravel()) / np.count_nonzero(target)


def test_same_seed_same_viewpoints():
    a, b = run(seed=3), run(seed=3)
    assert np.array_equal(a.viewpoints_xy_m, b.viewpoints_xy_m)
    assert np.array_equal(a.aux_candidates_xy_m, b.aux_candidates_xy_m)
    assert np.array_equal(a.coverage_count, b.coverage_count)
    assert (a.iterations, a.viewpoint_counts, a.stop_reason) == (
        b.iterations,
        b.viewpoint_counts,
        b.stop_reason,
    )


def test_result_covers_the_threshold_and_reports_it():
    r = run(seed=1)
    assert r.viewpoints_xy_m.shape[1] == 2 and len(r.viewpoints_xy_m) == r.viewpoint_counts[-1]
    assert rows_in(r.viewpoints_xy_m, np.concatenate([CANDIDATES, SAMPLES]))
    assert r.covered_fraction == pytest.approx(seen_share(r.viewpoints_xy_m, TARGET, COVER))
    assert r.covered_fraction >= 0.95 * r.coverable_fraction - 1e-12
    assert r.coverage_count.dtype == np.uint16 and r.coverage_count.shape == SPEC.shape
    assert not r.coverage_count[~TARGET].any()  # the map counts target cells only
    # auxiliary candidates: as many as candidates, distinct, from the sample space
    aux = r.aux_candidates_xy_m
    assert aux.shape == (len(CANDIDATES), 2) and rows_in(aux, SAMPLES)
    assert len(np.unique(aux, axis=0)) == len(aux)


def test_ghec_beats_the_candidates_alone_when_they_are_poorly_placed():
    # four candidates huddled in a corner see little; sampling spreads from the lit area
    corner = SPEC.cell_to_world(np.array([[6, 6], [6, 8], [8, 6], [8, 8]]))
    alone = seen_share(corner, TARGET, COVER)
    r = solve_ghec(corner, TARGET, COVER, SAMPLES, 0.95, np.random.default_rng(0), spec=SPEC,
                   hausdorff_tolerance_m=0.01, max_iterations=10)  # fmt: skip
    assert r.coverable_fraction > alone + 0.2
    assert r.covered_fraction > alone + 0.2


def test_stop_reasons():
    r = run(hausdorff_tolerance_m=100.0)
    assert r.iterations == 2 and r.stop_reason.startswith("converged: Hausdorff ")
    assert r.stop_reason.endswith("m < 100.00 m after 2 iterations")
    one = run(max_iterations=1)
    assert (
        one.iterations == 1
        and one.stop_reason == "iteration cap 1 reached; Hausdorff n/a (one solve)"
    )
    capped = run(max_iterations=2, hausdorff_tolerance_m=1e-9)
    if capped.stop_reason.startswith("iteration cap"):
        assert capped.stop_reason.startswith("iteration cap 2 reached; Hausdorff ")
    else:  # successive solutions identical: Hausdorff 0 is below any tolerance
        assert "Hausdorff 0.00 m" in capped.stop_reason


def test_no_samples_means_set_cover_over_the_candidates():
    r = solve_ghec(
        CANDIDATES, TARGET, COVER, np.zeros((0, 2)), 0.95, np.random.default_rng(0), spec=SPEC
    )
    chosen = greedy_set_cover(COVER(CANDIDATES), np.flatnonzero(TARGET), 0.95)
    assert np.array_equal(r.viewpoints_xy_m, CANDIDATES[chosen])
    assert r.aux_candidates_xy_m.shape == (0, 2) and r.stop_reason.startswith("converged")


def test_ilp_solver_runs_and_meets_the_threshold():
    r = run(seed=2, solver="ilp")
    assert r.covered_fraction >= 0.95 * r.coverable_fraction - 1e-12
    assert "ILP stopped" not in r.stop_reason
    assert rows_in(r.viewpoints_xy_m, np.concatenate([CANDIDATES, SAMPLES]))


def test_nothing_to_cover_and_no_candidates():
    r = solve_ghec(
        CANDIDATES,
        np.zeros(SPEC.shape, bool),
        COVER,
        SAMPLES,
        0.95,
        np.random.default_rng(0),
        spec=SPEC,
    )
    assert r.viewpoints_xy_m.shape == (0, 2) and r.covered_fraction == 1.0 and r.iterations == 0
    assert r.stop_reason.startswith("nothing to cover")
    r = solve_ghec(
        np.zeros((0, 2)), TARGET, COVER, SAMPLES, 0.95, np.random.default_rng(0), spec=SPEC
    )
    assert r.viewpoints_xy_m.shape == (0, 2) and r.stop_reason.startswith("no candidates")


def test_validation_names_the_bad_argument():
    rng = np.random.default_rng(0)
    cases = [
        (dict(candidates_xy_m=np.zeros((3, 3))), "candidates_xy_m"),
        (dict(target_mask=TARGET.astype(np.uint8)), "target_mask"),
        (dict(sample_space_xy=np.array([[100.0, 0.0]])), "outside the grid"),
        (dict(coverage_threshold=0.0), "coverage_threshold"),
        (dict(solver="annealing"), "solver"),
        (dict(hausdorff_tolerance_m=0.0), "hausdorff_tolerance_m"),
        (dict(max_iterations=0), "max_iterations"),
        (dict(rng=np.random.RandomState(0)), "rng"),
    ]
    for override, message in cases:
        args = dict(candidates_xy_m=CANDIDATES, target_mask=TARGET, cover=COVER, sample_space_xy=SAMPLES,
                    coverage_threshold=0.95, rng=rng, spec=SPEC)  # fmt: skip
        args.update(override)
        with pytest.raises(ValueError, match=message):
            solve_ghec(**args)


def test_sampling_weights_follow_the_windowed_coverage_map():
    counts = np.zeros((20, 20))
    counts[10, 10] = 9.0
    rc = np.array([[10, 10], [10, 11], [11, 12], [10, 14], [0, 0]])
    w = sampling_weights(counts, rc, window_px=1, floor=0.01)
    top = 1.0  # the 3x3 mean of a single 9 is 1
    assert w[0] == pytest.approx(top * 1.01) and w[1] == pytest.approx(top * 1.01)
    assert w[2] == pytest.approx(0.01 * top)  # two cells away: outside the window, the floor
    assert w[3] == w[4] == pytest.approx(0.01 * top)
    assert np.array_equal(sampling_weights(np.zeros((5, 5)), rc[:1] // 3, 2, 0.01), [1.0])
    bright = np.zeros((20, 20))
    bright[0:5, 0:5] = 1.0
    w = sampling_weights(bright, np.array([[2, 2], [15, 15]]), window_px=2, floor=0.0)
    assert w[0] == pytest.approx(1.0) and w[1] == 0.0


# --- property: every viewpoint is reachable free space -------------------------------------------------


@st.composite
def scenes(draw):
    spec = GridSpec(0.1, 0.0, 0.0, draw(st.integers(8, 20)), draw(st.integers(8, 20)))
    target = np.zeros(spec.shape, dtype=bool)
    for _ in range(draw(st.integers(1, 4))):
        r, c = draw(st.integers(0, spec.rows - 1)), draw(st.integers(0, spec.cols - 1))
        target[r : r + draw(st.integers(1, 6)), c : c + draw(st.integers(1, 6))] = True
    reachable = np.zeros(spec.shape, dtype=bool)
    r, c = draw(st.integers(0, spec.rows - 2)), draw(st.integers(0, spec.cols - 2))
    reachable[r : r + draw(st.integers(1, 8)), c : c + draw(st.integers(1, 8))] = True
    samples = spec.cell_to_world(np.argwhere(reachable))
    n_cand = draw(st.integers(1, min(5, len(samples))))
    cand = samples[draw(st.permutations(range(len(samples))))[:n_cand]]
    radius = draw(st.floats(0.15, 1.0))
    return spec, target, samples, cand, radius, draw(st.integers(0, 2**32 - 1))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.sampled_from(["greedy", "ilp"]))
def test_every_viewpoint_is_a_candidate_or_a_sample_and_threshold_is_met(scene, solver):
    spec, target, samples, cand, radius, seed = scene
    cover = disc_cover(spec, radius)
    r = solve_ghec(cand, target, cover, samples, 0.9, np.random.default_rng(seed), spec=spec,
                   solver=solver, max_iterations=4)  # fmt: skip
    assert rows_in(r.viewpoints_xy_m, np.concatenate([cand, samples]))
    assert rows_in(r.aux_candidates_xy_m, samples)
    assert (
        r.covered_fraction == pytest.approx(seen_share(r.viewpoints_xy_m, target, cover))
        if len(r.viewpoints_xy_m)
        else r.covered_fraction == 0.0
    )
    assert r.covered_fraction >= 0.9 * r.coverable_fraction - 1e-12
    assert 1 <= r.iterations <= 4 and len(r.viewpoint_counts) == r.iterations


def test_threshold_of_all_counts_uncoverable_cells():
    # A strip of target cells no sample or candidate can see (beyond every disc) makes the coverable
    # share < 1; "all" must then cover more of the coverable cells than "coverable" does, and reach
    # the threshold of all cells whenever the pool can.
    target = TARGET.copy()
    cover = disc_cover(SPEC, 1.6)
    samples = SAMPLES[SAMPLES[:, 0] < 4.0]  # nothing samples the east end
    by_coverable = solve_ghec(
        CANDIDATES[:2], target, cover, samples, 0.9, np.random.default_rng(1), spec=SPEC
    )
    by_all = solve_ghec(
        CANDIDATES[:2],
        target,
        cover,
        samples,
        0.9,
        np.random.default_rng(1),
        spec=SPEC,
        threshold_of="all",
    )
    assert by_coverable.coverable_fraction < 1.0
    assert by_all.covered_fraction >= min(0.9, by_all.coverable_fraction) - 1e-9
    assert by_all.covered_fraction >= by_coverable.covered_fraction - 1e-9
    with pytest.raises(ValueError, match="threshold_of"):
        solve_ghec(
            CANDIDATES,
            TARGET,
            COVER,
            SAMPLES,
            0.9,
            np.random.default_rng(0),
            spec=SPEC,
            threshold_of="some",
        )


def test_at_the_cap_the_smallest_adequate_solution_is_returned():
    capped = []
    for seed in range(12):
        result = run(seed=seed, max_iterations=3, hausdorff_tolerance_m=1e-9)
        if "iteration cap" in result.stop_reason:
            capped.append(result)
    assert capped, "no seed reached the cap: the case does not test the rule"
    for result in capped:
        # Never worse than the last solve, and still meeting the threshold of the coverable cells.
        assert (
            min(result.viewpoint_counts)
            <= len(result.viewpoints_xy_m)
            <= result.viewpoint_counts[-1]
        )
        assert result.covered_fraction >= 0.95 * result.coverable_fraction - 1e-9
        if len(result.viewpoints_xy_m) < result.viewpoint_counts[-1]:
            assert "smallest solution seen" in result.stop_reason
