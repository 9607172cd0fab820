"""The robot's log-odds occupancy map, built from LIDAR scans only."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import grid_from_ascii
from scipy import ndimage

from planner.grid import Cell, GridSpec
from planner.mapping.occupancy import LogOddsMap
from planner.params import Params
from planner.sim.lidar import LidarScan, scan
from planner.sim.world import Pose2D

# A room with a pillar and an alcove; '?' outside is never seen.
ROOM = """
??????????????????????
?####################?
?#..................#?
?#..................#?
?#.....###..........#?
?#.....###..........#?
?#..................#?
?#..............#####?
?#..............#????
?#..............#????
?################????
?????????????????????
"""

HIT, MISS, CLAMP = 0.85, 0.4, 5.0


def _scan(origin, angles, ranges, hit, max_range=10.0):
    return LidarScan(
        np.asarray(origin, dtype=float),
        np.asarray(angles, dtype=float),
        np.asarray(ranges, dtype=float),
        np.asarray(hit, dtype=bool),
        max_range,
    )


def test_single_beam_updates_exactly_the_crossed_cells_and_the_end_cell():
    spec = GridSpec(1.0, 0.0, 0.0, 3, 6)
    m = LogOddsMap(spec, HIT, MISS, CLAMP)
    # one beam from (0.5, 1.5) along +x hits the face x = 4 of cell (1, 4)
    m.integrate(_scan([0.5, 1.5], [0.0], [3.5], [True]))
    expected = np.zeros((3, 6))
    expected[1, 0:4] = -MISS
    expected[1, 4] = HIT
    assert m.logodds == pytest.approx(expected)
    assert m.touched.sum() == 5
    # a beam without return clears up to its full range
    m2 = LogOddsMap(spec, HIT, MISS, CLAMP)
    m2.integrate(_scan([0.5, 1.5], [0.0], [2.2], [False], max_range=2.2))
    assert np.flatnonzero(m2.logodds[1] < 0).tolist() == [0, 1, 2]
    assert m2.logodds[1, 2] == pytest.approx(-MISS) and not m2.touched[1, 3]


def test_each_cell_counts_once_per_scan_and_a_hit_wins_over_a_miss():
    spec = GridSpec(1.0, 0.0, 0.0, 3, 6)
    m = LogOddsMap(spec, HIT, MISS, CLAMP)
    # three beams along +x from the same point all cross cells (1, 0..3); two end in (1, 4),
    # one grazes on and stops in (1, 5); (1, 4) is both an end and crossed: it counts as a hit.
    m.integrate(_scan([0.5, 1.5], [0.0, 0.0, 0.0], [3.5, 3.5, 4.5], [True, True, True]))
    assert m.logodds[1, :4] == pytest.approx([-MISS] * 4)
    assert m.logodds[1, 4] == pytest.approx(HIT)
    assert m.logodds[1, 5] == pytest.approx(HIT)


def test_log_odds_are_clamped_and_probability_follows():
    spec = GridSpec(1.0, 0.0, 0.0, 3, 6)
    m = LogOddsMap(spec, HIT, MISS, CLAMP)
    s = _scan([0.5, 1.5], [0.0], [3.5], [True])
    for _ in range(50):
        m.integrate(s)
    assert m.logodds[1, 0] == -CLAMP and m.logodds[1, 4] == CLAMP
    assert m.probability()[1, 4] == pytest.approx(1 / (1 + math.exp(-CLAMP)))
    assert m.scans_integrated == 50


def test_classify_thresholds_and_untouched_cells_are_unknown():
    spec = GridSpec(1.0, 0.0, 0.0, 3, 6)
    m = LogOddsMap(spec, HIT, MISS, CLAMP)
    s = _scan([0.5, 1.5], [0.0], [3.5], [True])
    m.integrate(s)
    g = m.classify(0.65, 0.35)
    # one miss: p = 1/(1+e^0.4) = 0.40, not yet free; one hit: p = 0.70 > 0.65, occupied
    assert g.cells[1].tolist() == [Cell.UNKNOWN] * 4 + [Cell.OCCUPIED, Cell.UNKNOWN]
    m.integrate(s)
    g = m.classify(0.65, 0.35)
    assert g.cells[1].tolist() == [Cell.FREE] * 4 + [Cell.OCCUPIED, Cell.UNKNOWN]
    assert np.all(g.cells[[0, 2]] == Cell.UNKNOWN)
    # the classified grid is a copy: later scans do not change it
    m.integrate(_scan([0.5, 1.5], [0.0], [5.0], [False]))
    assert g.cells[1, 5] == Cell.UNKNOWN


def test_bad_arguments_raise():
    spec = GridSpec(1.0, 0.0, 0.0, 3, 6)
    with pytest.raises(ValueError, match="miss"):
        LogOddsMap(spec, HIT, 0.0, CLAMP)
    m = LogOddsMap(spec, HIT, MISS, CLAMP)
    with pytest.raises(ValueError, match="free_probability"):
        m.classify(0.6, 0.7)
    with pytest.raises(ValueError, match="occupied_probability"):
        m.classify(1.0, 0.3)
    with pytest.raises(ValueError, match="scan arrays"):
        m.integrate(_scan([0.5, 1.5], [0.0, 1.0], [3.5], [True]))


def _scan_room(resolution_m=0.25, map_spec=None):
    gt = grid_from_ascii(ROOM, resolution_m=resolution_m)
    params = Params()
    m = LogOddsMap.from_params(map_spec or gt.spec, params)
    free_rc = np.argwhere(gt.free)
    # poses on a coarse lattice of free cells (cell centres, so 45-degree beams pass through corners)
    for r, c in free_rc[::7]:
        x, y = gt.spec.cell_to_world(np.array([r, c]))
        m.integrate(
            scan(
                gt, Pose2D(float(x), float(y), 0.1 * r), params.lidar_max_range_m, math.radians(0.5)
            )
        )
    return gt, m.classify(params.map_occupied_probability, params.map_free_probability), m


def test_scans_from_enough_poses_make_the_map_agree_with_the_ground_truth():
    gt, robot, _ = _scan_room()
    # every free cell of the room is seen free, nothing free where the truth is occupied
    assert np.all(robot.cells[gt.free] == Cell.FREE)
    assert not np.any(robot.free & gt.occupied)
    assert not np.any(robot.occupied & gt.free)
    # every wall cell facing the room (4-adjacent to free space) is occupied
    facing = gt.occupied & ndimage.binary_dilation(
        gt.free, structure=ndimage.generate_binary_structure(2, 1)
    )
    assert np.all(robot.cells[facing] == Cell.OCCUPIED)
    # behind the walls nothing was ever touched
    outside = ~ndimage.binary_dilation(gt.free, iterations=1, structure=np.ones((3, 3), bool))
    assert np.all(robot.cells[outside] == Cell.UNKNOWN)


def test_a_map_of_different_geometry_still_never_sees_through_walls():
    gt = grid_from_ascii(ROOM, resolution_m=0.25)
    coarse = GridSpec(0.4, -0.13, -0.07, 9, 15)
    _, robot, m = _scan_room(map_spec=coarse)
    # coarse cells lying entirely outside the room's walls were never touched
    centres = coarse.cell_to_world(np.argwhere(np.ones(coarse.shape, bool))).reshape(
        coarse.rows, coarse.cols, 2
    )
    room_free = gt.free
    near_room = ndimage.binary_dilation(room_free, iterations=4)  # 1 m around the free space
    rc = gt.spec.world_to_cell(centres)
    inside_gt = gt.spec.contains(rc)
    far = np.ones(coarse.shape, bool)
    far[inside_gt] = ~near_room[rc[inside_gt][:, 0], rc[inside_gt][:, 1]]
    assert far.any() and not m.touched[far].any()
    assert robot.free.sum() > 0


def test_the_mapping_package_does_not_import_the_simulation():
    code = (
        "import sys, planner.mapping.occupancy, planner.mapping.raycast;"
        "bad = [m for m in sys.modules if m.startswith('planner.sim')];"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
