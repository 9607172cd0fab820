"""Viewpoint candidates from skeleton junctions in rounds (Sec. II-C-1), and the pipeline up to GHEC."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.candidates import observation_candidates
from planner.core.coverage import CoverageModel, SensorModel
from planner.core.ghec import solve_ghec
from planner.core.informative import informative_region
from planner.core.traversability import traversable_mask
from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.params import Params


def grid_of(free, resolution_m=0.1):
    cells = np.where(free, np.uint8(Cell.FREE), np.uint8(Cell.OCCUPIED))
    return OccupancyGrid(GridSpec(resolution_m, 0.0, 0.0, *free.shape), cells)


def boxes(shape, *rects):
    free = np.zeros(shape, dtype=bool)
    for r0, r1, c0, c1 in rects:
        free[r0:r1, c0:c1] = True
    return free


def disc_cover(spec, radius_m):
    """Coverage = every cell centre within radius_m (walls ignored): enough to drive the rounds."""
    rr, cc = np.mgrid[0 : spec.rows, 0 : spec.cols]
    centres = spec.cell_to_world(np.stack([rr, cc], axis=-1)).reshape(-1, 2)

    def cover(xy):
        d = np.linalg.norm(centres[None, :, :] - np.asarray(xy)[:, None, :], axis=2)
        return [np.flatnonzero(row <= radius_m) for row in d]

    return cover


PARAMS = Params()
# Two rooms (4 m x 4 m and 4 m x 6 m) joined by a 1.2 m x 2 m corridor, 0.1 m cells.
TWO_ROOMS = boxes((44, 124), (2, 42, 2, 42), (16, 28, 42, 62), (2, 42, 62, 122))
ROOM_A = (slice(2, 42), slice(2, 42))
ROOM_B = (slice(2, 42), slice(62, 122))


def in_box(rc, box):
    return (
        (box[0].start <= rc[:, 0])
        & (rc[:, 0] < box[0].stop)
        & (box[1].start <= rc[:, 1])
        & (rc[:, 1] < box[1].stop)
    )


def setup(free, radius_m=PARAMS.robot_radius_m):
    grid = grid_of(free)
    region = informative_region(grid, PARAMS.informative_distance_m)
    return grid, region, traversable_mask(grid, radius_m)


def test_every_room_gets_a_candidate_on_traversable_space():
    grid, region, trav = setup(TWO_ROOMS)
    res = observation_candidates(grid, region.mask, disc_cover(grid.spec, 3.0), 0.95, 5, trav)
    rc = res.candidates_rc
    assert in_box(rc, ROOM_A).any() and in_box(rc, ROOM_B).any()
    assert trav[rc[:, 0], rc[:, 1]].all()
    assert np.allclose(res.candidates_xy_m, grid.spec.cell_to_world(rc))
    assert len(res.kinds) == len(rc) == len(res.found_in_round)
    assert set(res.kinds) <= {"junction", "end", "centre"}
    assert len(np.unique(rc, axis=0)) == len(rc)  # no cell twice
    assert res.skeleton.dtype == bool and not (res.skeleton & ~grid.free).any()
    assert res.covered_fraction >= 0.95
    assert (
        res.stop_reason
        == f"covered {res.covered_fraction:.2f} >= 0.95 after {res.rounds} round"
        + ("s" if res.rounds > 1 else "")
    )


def test_corridor_crossing_is_a_junction_candidate():
    # a T of 1.2 m corridors; the crossing is the junction
    free = boxes((50, 80), (4, 16, 2, 78), (16, 48, 34, 46))
    grid, region, trav = setup(free)
    res = observation_candidates(grid, region.mask, disc_cover(grid.spec, 8.0), 0.95, 1, trav)
    junction_rc = res.candidates_rc[np.array(res.kinds) == "junction"]
    assert len(junction_rc) == 1
    assert np.hypot(*(junction_rc[0] - [9.5, 39.5])) <= 3.0
    assert res.rounds == 1 and res.covered_fraction == 1.0


def test_room_centres_are_the_skeleton_ends_of_the_rooms():
    # the square rooms' centre stars are pruned into the ends of the corridor's branch
    grid, region, trav = setup(TWO_ROOMS)
    res = observation_candidates(grid, region.mask, disc_cover(grid.spec, 8.0), 0.95, 1, trav)
    assert res.kinds == ("end", "end")
    room_a, room_b = sorted(res.candidates_rc.tolist(), key=lambda rc: rc[1])
    assert np.hypot(room_a[0] - 21.5, room_a[1] - 21.5) <= 2.0
    assert abs(room_b[0] - 21.5) <= 2.0 and 82 <= room_b[1] <= 102  # on room B's centre line


def test_a_room_with_neither_junction_nor_end_gets_its_centre():
    # a room round a table: the skeleton is one loop
    free = boxes((44, 44), (2, 42, 2, 42))
    free[14:30, 14:30] = False
    grid, region, trav = setup(free)
    res = observation_candidates(grid, region.mask, disc_cover(grid.spec, 8.0), 0.95, 1, trav)
    assert res.kinds == ("centre",)
    r, c = res.candidates_rc[0]
    assert res.skeleton[r, c] or trav[r, c]
    assert min(r - 2, 41 - r, c - 2, 41 - c) <= 12 and not (14 <= r < 30 and 14 <= c < 30)


def test_second_round_looks_at_what_the_first_left_uncovered():
    # a long room: round 1's candidates are the two ends of its centre line; with a 2.5 m disc the
    # middle of the long walls stays uncovered, and round 2 skeletonises the free space in front of it
    free = boxes((34, 84), (2, 32, 2, 82))
    grid, region, trav = setup(free)
    cover = disc_cover(grid.spec, 2.5)
    first = observation_candidates(grid, region.mask, cover, 0.95, 1, trav)
    assert first.kinds == ("end", "end") and first.found_in_round.tolist() == [1, 1]
    assert sorted(first.candidates_rc[:, 1].tolist()) == [16, 67]
    assert first.covered_fraction < 0.95
    assert first.stop_reason == f"round cap 1 reached; covered {first.covered_fraction:.2f} < 0.95"

    res = observation_candidates(grid, region.mask, cover, 0.95, 5, trav)
    assert res.rounds == 2 and res.found_in_round.tolist().count(2) >= 1
    later = res.candidates_rc[res.found_in_round == 2]
    assert ((30 <= later[:, 1]) & (later[:, 1] <= 54)).all()  # in front of the uncovered middle
    assert res.covered_fraction > first.covered_fraction
    assert res.covered_fraction >= 0.95
    assert res.stop_reason == f"covered {res.covered_fraction:.2f} >= 0.95 after 2 rounds"


def test_junction_far_from_traversable_space_is_dropped():
    grid, region, _ = setup(TWO_ROOMS)
    nowhere = np.zeros(grid.spec.shape, dtype=bool)
    res = observation_candidates(grid, region.mask, disc_cover(grid.spec, 3.0), 0.95, 5, nowhere)
    assert res.candidates_rc.shape == (0, 2) and res.rounds == 1
    assert res.stop_reason == "no new candidates in round 1; covered 0.00 < 0.95"
    # traversable space only in room B's far corner: room A's candidates are > 1 m from it
    corner = np.zeros(grid.spec.shape, dtype=bool)
    corner[36:40, 114:120] = True
    res = observation_candidates(grid, region.mask, disc_cover(grid.spec, 3.0), 0.95, 1, corner)
    assert corner[res.candidates_rc[:, 0], res.candidates_rc[:, 1]].all()
    assert not in_box(res.candidates_rc, ROOM_A).any()


def test_nothing_to_cover():
    grid, _, trav = setup(TWO_ROOMS)
    res = observation_candidates(
        grid, np.zeros(grid.spec.shape, bool), disc_cover(grid.spec, 3.0), 0.95, 5, trav
    )
    assert res.candidates_rc.shape == (0, 2) and res.rounds == 0 and res.covered_fraction == 1.0
    assert res.stop_reason == "nothing to cover: no target cells"


def test_validation():
    grid, region, trav = setup(TWO_ROOMS)
    cover = disc_cover(grid.spec, 3.0)
    with pytest.raises(ValueError, match="target_mask"):
        observation_candidates(grid, region.mask[:-1], cover, 0.95, 5, trav)
    with pytest.raises(ValueError, match="traversable"):
        observation_candidates(grid, region.mask, cover, 0.95, 5, trav.astype(np.uint8))
    with pytest.raises(ValueError, match="coverage_threshold"):
        observation_candidates(grid, region.mask, cover, 1.5, 5, trav)
    with pytest.raises(ValueError, match="max_rounds"):
        observation_candidates(grid, region.mask, cover, 0.95, 0, trav)
    with pytest.raises(ValueError, match="snap_distance_m"):
        observation_candidates(grid, region.mask, cover, 0.95, 5, trav, snap_distance_m=-1.0)


# --- with the real coverage model (II-C-2): candidates, then GHEC ----------------------------------------


def test_pipeline_with_the_real_coverage_model():
    free = TWO_ROOMS.copy()
    free[8:14, 80:90] = False  # a cupboard in room B casts a shadow
    grid, region, trav = setup(free)
    model = CoverageModel(grid, region, SensorModel.from_params(PARAMS))
    cand = observation_candidates(
        grid,
        region.mask,
        model.covered_many,
        PARAMS.coverage_threshold,
        PARAMS.junction_max_rounds,
        trav,
    )
    assert in_box(cand.candidates_rc, ROOM_A).any() and in_box(cand.candidates_rc, ROOM_B).any()
    seen = model.coverage_count(cand.candidates_xy_m) > 0
    assert np.count_nonzero(seen & region.mask) / region.cell_count == pytest.approx(
        cand.covered_fraction
    )

    samples = grid.spec.cell_to_world(np.argwhere(trav))
    result = solve_ghec(
        cand.candidates_xy_m, region.mask, model.covered_many, samples, PARAMS.coverage_threshold,
        np.random.default_rng(4), spec=grid.spec, max_iterations=PARAMS.ghec_max_iterations,
    )  # fmt: skip
    vp_rc = grid.spec.world_to_cell(result.viewpoints_xy_m)
    assert trav[vp_rc[:, 0], vp_rc[:, 1]].all()  # every viewpoint on reachable free space
    assert in_box(vp_rc, ROOM_A).any() and in_box(vp_rc, ROOM_B).any()
    seen = model.coverage_count(result.viewpoints_xy_m) > 0
    assert np.count_nonzero(seen & region.mask) / region.cell_count == pytest.approx(
        result.covered_fraction
    )
    assert result.covered_fraction >= PARAMS.coverage_threshold * result.coverable_fraction - 1e-12
    assert len(result.viewpoints_xy_m) <= len(cand.candidates_xy_m) + len(
        result.aux_candidates_xy_m
    )
