"""The simulated 360 degree LIDAR on the ground-truth grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import grid_from_ascii
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.mapping.occupancy import LogOddsMap
from planner.mapping.raycast import entry_distance_m, traverse_grid
from planner.params import Params
from planner.sim.lidar import Lidar, beam_count, clearance_cells, scan
from planner.sim.world import Pose2D

ROOM = """
##########
#........#
#........#
#........#
#........#
##########
"""


def _diagonal_wall(n: int) -> OccupancyGrid:
    """An n x n free grid cut by a one-cell-thick diagonal wall: cells (i, i) occupied."""
    cells = np.zeros((n, n), dtype=np.uint8)
    cells[np.arange(n), np.arange(n)] = Cell.OCCUPIED
    return OccupancyGrid(GridSpec(0.05, 0.0, 0.0, n, n), cells)


def test_beams_cover_the_full_turn_from_the_heading():
    gt = grid_from_ascii(ROOM, resolution_m=0.5)
    s = scan(gt, Pose2D(2.5, 1.5, 0.3), 10.0, math.radians(0.5))
    assert s.angles_rad.shape == (720,) and s.ranges_m.dtype == np.float64 and s.hit.dtype == bool
    assert s.angles_rad[0] == pytest.approx(0.3)
    steps = np.mod(np.diff(s.angles_rad), 2 * math.pi)
    assert steps == pytest.approx(np.full(719, 2 * math.pi / 720))
    assert np.all((s.angles_rad >= -math.pi) & (s.angles_rad < math.pi))
    assert beam_count(math.radians(7.0)) == 51  # 360/7 = 51.4 -> 51 beams, 7.06 deg apart


def test_known_ranges_in_a_room():
    # Room interior x in [0.5, 4.5], y in [0.5, 2.5] m (cells of 0.5 m).
    gt = grid_from_ascii(ROOM, resolution_m=0.5)
    s = scan(gt, Pose2D(2.5, 1.5, 0.0), 20.0, math.radians(90))
    assert s.hit.all()
    assert s.ranges_m == pytest.approx([2.0, 1.0, 2.0, 1.0])
    assert s.endpoints_xy_m() == pytest.approx(
        np.array([[4.5, 1.5], [2.5, 2.5], [0.5, 1.5], [2.5, 0.5]])
    )
    assert s.origin_xy_m.tolist() == [2.5, 1.5]
    with pytest.raises(ValueError):
        s.ranges_m[0] = 1.0  # read-only


def test_oblique_beam_range_is_distance_to_the_wall_face():
    gt = grid_from_ascii(ROOM, resolution_m=0.5)
    theta = math.radians(20.0)
    s = scan(gt, Pose2D(1.0, 1.25, theta), 20.0, math.radians(90))
    # beam 0 runs until x = 4.5 (east wall face) unless it meets the north wall face y = 2.5 first
    expected = min((4.5 - 1.0) / math.cos(theta), (2.5 - 1.25) / math.sin(theta))
    assert s.ranges_m[0] == pytest.approx(expected)


def test_out_of_range_and_leaving_the_grid_return_nothing():
    gt = grid_from_ascii(ROOM, resolution_m=0.5)
    short = scan(gt, Pose2D(2.5, 1.5, 0.0), 1.5, math.radians(90))
    assert short.hit.tolist() == [False, True, False, True]
    assert short.ranges_m.tolist() == [1.5, 1.0, 1.5, 1.0]
    open_grid = OccupancyGrid(GridSpec(0.5, 0.0, 0.0, 4, 4), np.zeros((4, 4), dtype=np.uint8))
    s = scan(open_grid, Pose2D(1.0, 1.0, 0.0), 50.0, math.radians(1.0))
    assert not s.hit.any() and np.all(s.ranges_m == 50.0)


def test_start_inside_an_obstacle_hits_at_zero():
    gt = grid_from_ascii(ROOM, resolution_m=0.5)
    s = scan(gt, Pose2D(0.2, 0.2, 0.0), 5.0, math.radians(45))
    assert s.hit.all() and np.all(s.ranges_m == 0.0)


def test_bad_inputs_raise():
    gt = grid_from_ascii(ROOM, resolution_m=0.5)
    with pytest.raises(ValueError, match="outside"):
        scan(gt, Pose2D(-1.0, 1.0), 5.0, 0.1)
    with pytest.raises(ValueError, match="max_range_m"):
        scan(gt, Pose2D(1.0, 1.0), 0.0, 0.1)
    with pytest.raises(ValueError, match="angular_resolution_rad"):
        scan(gt, Pose2D(1.0, 1.0), 5.0, -0.1)


def test_lidar_from_params():
    lidar = Lidar.from_params(Params())
    assert lidar.max_range_m == 10.0 and lidar.beam_count == 720
    gt = grid_from_ascii(ROOM, resolution_m=0.5)
    assert lidar.scan(gt, Pose2D(2.5, 1.5)).ranges_m.shape == (720,)


@pytest.mark.parametrize(
    "pose",
    [
        Pose2D(
            0.525, 1.475, 0.0
        ),  # a cell centre: the 45-degree beams pass exactly through corners
        Pose2D(0.5, 1.5, 0.0),  # a cell corner
        Pose2D(0.3, 1.9, 0.123),
        Pose2D(1.01, 1.2, -2.0),
    ],
)
def test_no_beam_passes_a_one_cell_diagonal_wall(pose):
    gt = _diagonal_wall(60)
    s = scan(gt, pose, 10.0, math.radians(0.5))
    # Every beam ends on the robot's side (row > col) or in the wall; the mapper's traversal of the
    # scan (the cells the robot will believe free) never reaches the far side either.
    trav = traverse_grid(gt.spec, s.origin_xy_m, s.directions_xy(), s.ranges_m)
    assert np.all(trav.rows >= trav.cols)
    # Beams whose line meets the diagonal u = v inside the grid (cell units) must stop there.
    u0, v0 = s.origin_xy_m / 0.05
    du, dv = np.cos(s.angles_rad), np.sin(s.angles_rad)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (v0 - u0) / (du - dv)
    meet = u0 + t * du
    towards_wall = (t > 0) & (meet > 0.5) & (meet < 59.5)
    assert towards_wall.sum() > 200
    assert s.hit[towards_wall].all()
    robot_map = LogOddsMap(gt.spec, 0.85, 0.4, 5.0)
    robot_map.integrate(s)
    rr, cc = np.nonzero(robot_map.touched)
    assert np.all(rr >= cc)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    x=st.floats(0.0, 2.0, exclude_max=True),
    y=st.floats(0.0, 1.5, exclude_max=True),
    theta=st.floats(-math.pi, math.pi),
    max_range_m=st.floats(0.3, 6.0),
)
def test_piecewise_scan_equals_one_full_traversal(seed, x, y, theta, max_range_m):
    # The scan casts in growing pieces, with the clearance skipping each beam's open stretch first;
    # either way the answer must equal the first occupied cell of one traversal over the whole range.
    rng = np.random.default_rng(seed)
    cells = (rng.random((30, 40)) < rng.choice([0.0, 0.002, 0.02])).astype(np.uint8)
    gt = OccupancyGrid(GridSpec(0.05, 0.0, 0.0, 30, 40), cells)
    s = scan(gt, Pose2D(x, y, theta), max_range_m, math.radians(3.0))
    skipped = scan(gt, Pose2D(x, y, theta), max_range_m, math.radians(3.0), clearance_cells(gt))
    assert np.array_equal(s.ranges_m, skipped.ranges_m) and np.array_equal(s.hit, skipped.hit)
    dirs = s.directions_xy()
    trav = traverse_grid(gt.spec, s.origin_xy_m, dirs, np.full(dirs.shape[0], max_range_m))
    for b in range(dirs.shape[0]):
        ray = trav.cells[trav.offsets[b] : trav.offsets[b + 1]]
        occ = np.flatnonzero(gt.cells.reshape(-1)[ray] == Cell.OCCUPIED)
        if occ.size:
            r, c = divmod(int(ray[occ[0]]), gt.spec.cols)
            expected = entry_distance_m(
                gt.spec, s.origin_xy_m, dirs[b : b + 1], np.array([r]), np.array([c])
            )[0]
            assert s.hit[b] and s.ranges_m[b] == expected
        else:
            assert not s.hit[b] and s.ranges_m[b] == max_range_m


def test_clearance_bounds_the_distance_to_every_occupied_cell_and_the_edge():
    rng = np.random.default_rng(3)
    cells = (rng.random((25, 35)) < 0.03).astype(np.uint8)
    gt = OccupancyGrid(GridSpec(0.05, 0.0, 0.0, 25, 35), cells)
    clear = clearance_cells(gt)
    assert clear.shape == (27, 37) and not clear.flags.writeable
    assert np.all(clear[0] == 0) and np.all(clear[-1] == 0) and np.all(clear[:, 0] == 0)
    # From any point of a cell, a disc of that radius (cells) meets no occupied square and stays
    # inside the grid: check the cell's corners against every occupied square.
    occ_r, occ_c = np.nonzero(cells == Cell.OCCUPIED)
    for r in range(25):
        for c in range(35):
            bound = clear[r + 1, c + 1]
            assert bound <= min(r, c, 24 - r, 34 - c)
            for pr, pc in ((r, c), (r + 1, c), (r, c + 1), (r + 1, c + 1)):
                gap_r = np.maximum(np.maximum(occ_r - pr, pr - occ_r - 1), 0)
                gap_c = np.maximum(np.maximum(occ_c - pc, pc - occ_c - 1), 0)
                assert np.all(np.hypot(gap_r, gap_c) >= bound)


def test_skipping_open_stretches_changes_no_scan_on_a_bundled_world():
    from planner.sim.ground_truth import ground_truth_grid
    from planner.sim.loaders import load_world

    params = Params()
    gt = ground_truth_grid(load_world("env_b"), params.grid_resolution_m, params.lidar_height_m)
    clear = clearance_cells(gt)
    free = np.argwhere(gt.cells == Cell.FREE)
    rng = np.random.default_rng(7)
    for i in rng.choice(len(free), 40, replace=False):
        x, y = gt.spec.cell_to_world(free[i]) + rng.uniform(-0.025, 0.025, 2)
        pose = Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        a = scan(gt, pose, 10.0, math.radians(0.5))
        b = scan(gt, pose, 10.0, math.radians(0.5), clear)
        assert np.array_equal(a.ranges_m, b.ranges_m) and np.array_equal(a.hit, b.hit)
