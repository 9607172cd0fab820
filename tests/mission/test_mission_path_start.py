"""Where a drive starts: from the robot's own position, not via its cell's centre behind it."""

from __future__ import annotations

import numpy as np

from planner.grid import GridSpec
from planner.mission.mission_planner import path_from_robot

SPEC = GridSpec(1.0, 0.0, 0.0, 5, 5)  # 1 m cells: cell (r, c) spans x in [c, c+1], y in [r, r+1]


def test_the_robots_cell_centre_is_skipped_when_the_way_on_is_clear():
    traversable = np.ones(SPEC.shape, dtype=bool)
    robot = np.array([1.7, 1.2])  # in cell (1, 1), ahead of its centre (1.5, 1.5) towards +x
    path = np.array([[1.5, 1.5], [3.5, 1.5], [3.5, 3.5]])
    out = path_from_robot(SPEC, robot, path, traversable)
    np.testing.assert_array_equal(out, [[1.7, 1.2], [3.5, 1.5], [3.5, 3.5]])


def test_the_centre_is_kept_when_the_straight_way_would_cross_a_blocked_cell():
    traversable = np.ones(SPEC.shape, dtype=bool)
    traversable[0, 2] = False  # the segment (1.7, 0.9) -> (3.5, 1.5) passes cell (0, 2) first
    robot = np.array([1.7, 0.9])  # in cell (0, 1)
    path = np.array([[1.5, 0.5], [1.5, 1.5], [3.5, 1.5]])
    # From (1.7, 0.9) to (1.5, 1.5) only cells (0, 1) and (1, 1) are crossed: clear, centre skipped.
    out = path_from_robot(SPEC, robot, path, traversable)
    np.testing.assert_array_equal(out, [[1.7, 0.9], [1.5, 1.5], [3.5, 1.5]])
    blocked = np.array([[1.5, 0.5], [3.5, 0.9]])  # the way on runs through (0, 2)
    out = path_from_robot(SPEC, robot, blocked, traversable)
    np.testing.assert_array_equal(out, [[1.7, 0.9], [1.5, 0.5], [3.5, 0.9]])


def test_a_one_point_path_and_a_robot_on_the_next_point_keep_every_point():
    traversable = np.ones(SPEC.shape, dtype=bool)
    robot = np.array([2.2, 2.4])
    one = np.array([[2.5, 2.5]])
    np.testing.assert_array_equal(path_from_robot(SPEC, robot, one, traversable), [robot, one[0]])
    on_next = np.array([[2.5, 2.5], [2.2, 2.4]])  # zero-length way on: nothing to check, keep all
    out = path_from_robot(SPEC, robot, on_next, traversable)
    np.testing.assert_array_equal(out, [robot, *on_next])
