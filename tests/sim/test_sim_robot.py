"""The simulated robot's kinematics and clock."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import grid_from_ascii
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.params import Params
from planner.sim.robot import SimRobot, clearance_violations, wrap_angle
from planner.sim.world import Pose2D


def _robot(**kw):
    args = {"linear_speed_mps": 0.5, "turn_rate_rad_s": math.pi / 2, "lidar_scan_spacing_m": 0.5}
    args.update(kw)
    return SimRobot(Pose2D(0.0, 0.0, 0.0), **args)


def test_known_path_gives_known_time_distance_and_samples():
    robot = _robot()
    samples = list(robot.drive(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]])))
    # 2 m east (no turn), a quarter turn left (1 s), 1 m north; a sample every 0.5 m
    assert [s.t_s for s in samples] == pytest.approx([1, 2, 3, 4, 6, 7])
    assert [s.travelled_distance_m for s in samples] == pytest.approx(
        [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
    )
    xy = np.array([(s.pose.x_m, s.pose.y_m) for s in samples])
    np.testing.assert_allclose(
        xy, [(0.5, 0), (1, 0), (1.5, 0), (2, 0), (2, 0.5), (2, 1)], atol=1e-12
    )
    assert [s.path_end for s in samples] == [False] * 5 + [True]
    assert samples[-1].pose.theta_rad == pytest.approx(math.pi / 2)
    assert robot.t_s == pytest.approx(7.0) and robot.travelled_distance_m == pytest.approx(3.0)
    assert robot.drive_time_s == pytest.approx(6.0) and robot.turn_time_s == pytest.approx(1.0)
    assert robot.turns == 1 and robot.turned_rad == pytest.approx(math.pi / 2)


def test_sample_spacing_carries_over_segments_and_the_end_gets_a_sample():
    robot = _robot()
    path = np.array([[0.3, 0.0], [0.3, 0.3]])
    samples = list(robot.drive(path))
    assert [s.travelled_distance_m for s in samples] == pytest.approx([0.5, 0.6])
    assert (samples[0].pose.x_m, samples[0].pose.y_m) == pytest.approx((0.3, 0.2))
    assert samples[1].path_end and (samples[1].pose.x_m, samples[1].pose.y_m) == pytest.approx(
        (0.3, 0.3)
    )
    # a path that does not move the robot yields nothing and costs nothing
    assert list(robot.drive(np.array([[0.3, 0.3]]))) == []
    assert robot.t_s == pytest.approx(0.6 / 0.5 + 1.0)


def test_turns_take_the_shorter_way_and_are_counted():
    robot = _robot()
    assert robot.turn_to(3 * math.pi / 2) == pytest.approx(1.0)  # -90 degrees, not +270
    assert robot.pose.theta_rad == pytest.approx(-math.pi / 2)
    assert robot.turn_to(-math.pi / 2) == 0.0
    robot.turn_to(math.pi / 2)
    assert robot.turns == 2 and robot.turn_time_s == pytest.approx(3.0)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi) and wrap_angle(7.0) == pytest.approx(
        7.0 - 2 * math.pi
    )


def test_wait_and_trajectory_rows():
    robot = _robot()
    robot.wait(14.0)
    list(robot.drive(np.array([[0.0, 1.0]])))
    traj = robot.trajectory
    assert traj.shape[1] == 4 and traj.dtype == np.float64
    assert np.all(np.diff(traj[:, 0]) >= 0)
    # start, wait, turn, two samples
    assert traj[:, 0].tolist() == pytest.approx([0.0, 14.0, 15.0, 16.0, 17.0])
    assert traj[-1, 1:].tolist() == pytest.approx([0.0, 1.0, math.pi / 2])
    assert robot.wait_time_s == 14.0
    assert robot.trail_xy_m.shape == (5, 2)
    with pytest.raises(ValueError, match="seconds"):
        robot.wait(-1.0)


def test_stopping_early_leaves_the_robot_at_the_last_sample():
    robot = _robot()
    drive = robot.drive(np.array([[3.0, 0.0]]))
    first, second = next(drive), next(drive)
    drive.close()
    assert robot.pose == second.pose and robot.t_s == second.t_s == pytest.approx(2.0)
    assert robot.travelled_distance_m == pytest.approx(1.0) and first.t_s < second.t_s


def test_from_params_and_bad_arguments():
    params = Params()
    robot = SimRobot.from_params(params, Pose2D(1.0, 2.0, 0.5))
    assert robot.linear_speed_mps == params.robot_linear_speed_mps
    assert robot.turn_rate_rad_s == pytest.approx(math.radians(params.robot_turn_rate_deg_s))
    assert robot.lidar_scan_spacing_m == params.lidar_scan_spacing_m
    with pytest.raises(ValueError, match="linear_speed_mps"):
        _robot(linear_speed_mps=0.0)
    with pytest.raises(ValueError, match="path_xy_m"):
        list(robot.drive(np.zeros((3, 3))))


@settings(max_examples=60, deadline=None)
@given(
    points=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=8),
    spacing=st.floats(0.05, 2.0),
    speed=st.floats(0.1, 2.0),
    rate=st.floats(0.2, 6.0),
    theta0=st.floats(-math.pi, math.pi),
)
def test_clock_and_samples_follow_the_path(points, spacing, speed, rate, theta0):
    robot = SimRobot(Pose2D(0.0, 0.0, theta0), speed, rate, spacing)
    path = np.array(points)
    samples = list(robot.drive(path))
    full = np.concatenate([[[0.0, 0.0]], path])
    seg = np.diff(full, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    moving = lengths > 1e-9
    total = float(lengths[moving].sum())
    headings = np.arctan2(seg[moving, 1], seg[moving, 0])
    turns = np.abs(
        [wrap_angle(b - a) for a, b in zip(np.r_[theta0, headings][:-1], headings, strict=True)]
    )
    assert robot.travelled_distance_m == pytest.approx(total, abs=1e-9)
    assert robot.t_s == pytest.approx(total / speed + turns.sum() / rate, abs=1e-6)
    if total > 1e-9:
        assert samples[-1].path_end and sum(s.path_end for s in samples) == 1
        assert (samples[-1].pose.x_m, samples[-1].pose.y_m) == pytest.approx(
            tuple(path[-1]), abs=1e-9
        )
        dist = np.array([s.travelled_distance_m for s in samples])
        # every sample but the last is at a multiple of the spacing; the last is at the path's end
        assert np.allclose(dist[:-1], spacing * np.arange(1, dist.size), atol=1e-6)
        assert (
            dist[-1] == pytest.approx(total, abs=1e-9)
            and dist[-1] - spacing * (dist.size - 1) <= spacing + 1e-6
        )
        assert (
            math.floor(total / spacing + 1e-9)
            <= len(samples)
            <= math.floor(total / spacing + 1e-9) + 1
        )
    else:
        assert samples == []


ROOM = """
###########
#.........#
#.........#
#....#....#
#.........#
#.........#
###########
"""


def test_clearance_violations_counts_points_too_close_to_walls():
    gt = grid_from_ascii(ROOM, resolution_m=0.1)  # a pillar centred at (0.55, 0.35)
    a, b = (
        [0.25, 0.35],
        [0.85, 0.35],
    )  # 0.2 m from the outer walls' and 0.3 m from the pillar's centres
    assert clearance_violations(gt, np.array([a, b]), 0.25) == 0
    near = np.array([a, [0.15, 0.35], [0.45, 0.15], [0.45, 0.45]])
    assert clearance_violations(gt, near, 0.25) == 3
    assert clearance_violations(gt, near, 0.1) == 0
    # the straight piece from a to b runs through the pillar: caught once resampled
    assert clearance_violations(gt, np.array([a, b]), 0.25, max_step_m=0.05) >= 3
    with pytest.raises(ValueError, match="outside"):
        clearance_violations(gt, np.array([[-1.0, 0.0]]), 0.3)
