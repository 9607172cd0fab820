"""The simulated robot's motion and its clock: driving, turning and capture time.

The paper's Pioneer drives along the planned paths, takes LIDAR scans on the way, and stops at each
observation viewpoint to take seven RGB-D images (Sec. III); the mission's cost is the time and
distance this takes (Sec. IV, Table I). :class:`SimRobot` is that motion as pure kinematics:

- ``drive(path)`` visits the path's points in order; before each segment the robot turns in place to
  the segment's heading (``|dtheta| / turn_rate`` seconds, the shorter way round), then drives it at
  the linear speed. It is a generator: it yields a :class:`MotionSample` every
  ``lidar_scan_spacing_m`` of driving and one at the path's end, so the caller takes a LIDAR scan at
  each. The robot's state is always that of the last sample yielded, so a caller that stops iterating
  (to re-plan) leaves the robot there.
- ``turn_to(theta)`` turns in place; ``wait(seconds)`` lets time pass (image capture).
- Every change of state is recorded as a trajectory row ``(t_s, x_m, y_m, theta_rad)``.

Collision checking is not done here: paths come from the planner's map inflated by the robot's radius
(Sec. III-B). :func:`clearance_violations` checks a trajectory against the ground truth, for tests.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from planner.grid import OccupancyGrid
from planner.params import Params
from planner.sim.world import Pose2D

#: Path points closer than this to the robot's position are reached already (no zero-length segment).
_SAME_POINT_M = 1e-9


@dataclass(frozen=True)
class MotionSample:
    """Where the robot is at a sample while driving.

    Attributes:
        t_s: simulated time, seconds since the clock started.
        pose: the robot's pose then (world frame).
        travelled_distance_m: total distance driven so far, metres.
        path_end: True for the sample at the end of the path.
    """

    t_s: float
    pose: Pose2D
    travelled_distance_m: float
    path_end: bool = False


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


class SimRobot:
    """A differential-drive robot that turns in place and drives straight segments, with a clock.

    Args:
        pose: start pose (world frame).
        linear_speed_mps: driving speed, > 0.
        turn_rate_rad_s: turning rate in place, > 0.
        lidar_scan_spacing_m: driving distance between two samples of :meth:`drive`, > 0.
        t_s: the clock's start time, seconds.
    """

    def __init__(
        self,
        pose: Pose2D,
        linear_speed_mps: float,
        turn_rate_rad_s: float,
        lidar_scan_spacing_m: float,
        t_s: float = 0.0,
    ) -> None:
        for name, value in (
            ("linear_speed_mps", linear_speed_mps),
            ("turn_rate_rad_s", turn_rate_rad_s),
            ("lidar_scan_spacing_m", lidar_scan_spacing_m),
        ):
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive and finite, got {value}")
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.theta_rad, t_s)):
            raise ValueError(f"pose and t_s must be finite, got {pose}, t_s={t_s}")
        self.linear_speed_mps = float(linear_speed_mps)
        self.turn_rate_rad_s = float(turn_rate_rad_s)
        self.lidar_scan_spacing_m = float(lidar_scan_spacing_m)
        self._x = float(pose.x_m)
        self._y = float(pose.y_m)
        self._theta = wrap_angle(float(pose.theta_rad))
        self._t = float(t_s)
        self.travelled_distance_m = 0.0
        self.turned_rad = 0.0
        self.turns = 0
        self.drive_time_s = 0.0
        self.turn_time_s = 0.0
        self.wait_time_s = 0.0
        self._rows: list[tuple[float, float, float, float]] = [
            (self._t, self._x, self._y, self._theta)
        ]

    @classmethod
    def from_params(cls, params: Params, pose: Pose2D, t_s: float = 0.0) -> SimRobot:
        """A robot with ``robot_linear_speed_mps``, ``robot_turn_rate_deg_s``, ``lidar_scan_spacing_m``."""
        return cls(
            pose,
            params.robot_linear_speed_mps,
            math.radians(params.robot_turn_rate_deg_s),
            params.lidar_scan_spacing_m,
            t_s,
        )

    @property
    def pose(self) -> Pose2D:
        return Pose2D(self._x, self._y, self._theta)

    @property
    def t_s(self) -> float:
        """Simulated time, seconds."""
        return self._t

    @property
    def trajectory(self) -> np.ndarray:
        """(T, 4) float64 rows ``(t_s, x_m, y_m, theta_rad)``, one per change of state, in time order."""
        return np.array(self._rows, dtype=np.float64)

    @property
    def trail_xy_m(self) -> np.ndarray:
        """(T, 2) float64 the trajectory's positions (x, y), world frame, metres."""
        return self.trajectory[:, 1:3]

    def turn_to(self, theta_rad: float) -> float:
        """Turn in place to ``theta_rad`` the shorter way round; returns the time it took, seconds."""
        if not math.isfinite(theta_rad):
            raise ValueError(f"theta_rad must be finite, got {theta_rad}")
        delta = wrap_angle(theta_rad - self._theta)
        if delta == 0.0:
            return 0.0
        dt = abs(delta) / self.turn_rate_rad_s
        self._theta = wrap_angle(self._theta + delta)
        self._t += dt
        self.turn_time_s += dt
        self.turned_rad += abs(delta)
        self.turns += 1
        self._record()
        return dt

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` (>= 0) pass without moving, e.g. while taking images."""
        if not (seconds >= 0 and math.isfinite(seconds)):
            raise ValueError(f"seconds must be >= 0 and finite, got {seconds}")
        if seconds == 0:
            return
        self._t += seconds
        self.wait_time_s += seconds
        self._record()

    def drive(self, path_xy_m: np.ndarray) -> Iterator[MotionSample]:
        """Drive through the points of ``path_xy_m`` in order, yielding samples on the way.

        Args:
            path_xy_m: (P, 2) float waypoints (x, y), world frame, metres. The robot drives from where
                it is to the first point (usually its own position, which is then skipped), then on.
        Yields:
            A sample every ``lidar_scan_spacing_m`` of driving along this path and one at its end
            (unless the last regular sample is already there); none if the path does not move it.
        """
        path = np.asarray(path_xy_m, dtype=np.float64)
        if path.ndim != 2 or path.shape[1] != 2:
            raise ValueError(f"path_xy_m must be (P, 2), got shape {path.shape}")
        if not np.isfinite(path).all():
            raise ValueError("path_xy_m must be finite")
        spacing = self.lidar_scan_spacing_m
        # Index of the last waypoint that moves the robot: a sample reaching it ends the path.
        points = np.concatenate([[[self._x, self._y]], path])
        steps = np.hypot(*np.diff(points, axis=0).T)
        moving = np.flatnonzero(steps > _SAME_POINT_M)
        last = int(moving[-1]) if moving.size else -1
        to_next_sample = spacing
        moved_since_sample = False
        for i, (qx, qy) in enumerate(path.tolist()):
            dx, dy = qx - self._x, qy - self._y
            length = math.hypot(dx, dy)
            if length <= _SAME_POINT_M:
                continue
            self.turn_to(math.atan2(dy, dx))
            ux, uy = dx / length, dy / length
            start_x, start_y, done = self._x, self._y, 0.0
            # Samples due on this segment (one landing within float noise of its end lands on it).
            while done + to_next_sample <= length + _SAME_POINT_M:
                step = min(to_next_sample, length - done)
                done += step
                at_end = length - done <= _SAME_POINT_M
                if at_end:
                    self._move_to(qx, qy, step)
                else:
                    self._move_to(start_x + ux * done, start_y + uy * done, step)
                to_next_sample = spacing
                moved_since_sample = False
                yield MotionSample(
                    self._t, self.pose, self.travelled_distance_m, path_end=at_end and i == last
                )
            rest = length - done
            if rest > _SAME_POINT_M:
                self._move_to(qx, qy, rest)
                to_next_sample -= rest
                moved_since_sample = True
            else:
                self._x, self._y = qx, qy
        if moved_since_sample:
            yield MotionSample(self._t, self.pose, self.travelled_distance_m, path_end=True)

    def _move_to(self, x: float, y: float, distance_m: float) -> None:
        dt = distance_m / self.linear_speed_mps
        self._x, self._y = x, y
        self._t += dt
        self.drive_time_s += dt
        self.travelled_distance_m += distance_m
        self._record()

    def _record(self) -> None:
        self._rows.append((self._t, self._x, self._y, self._theta))


def clearance_violations(
    ground_truth: OccupancyGrid,
    trajectory_xy_m: np.ndarray,
    radius_m: float,
    max_step_m: float | None = None,
) -> int:
    """How many trajectory points come closer to an occupied ground-truth cell than the robot's radius.

    A point violates when the distance from its cell's centre to the nearest OCCUPIED cell's centre
    (Euclidean distance transform) is below ``radius_m - resolution / 2`` (half a cell of slack for
    the rasterisation).

    Args:
        ground_truth: the world cut at scan height.
        trajectory_xy_m: (T, 2) float positions (x, y), world frame, metres, all inside the grid.
        radius_m: the robot's radius, metres, > 0.
        max_step_m: if given, the polyline is first resampled so that consecutive points are at most
            this far apart (so the straight pieces between samples are checked too).
    Returns:
        The number of violating points (of the resampled polyline when ``max_step_m`` is given).
    """
    if not (radius_m > 0 and math.isfinite(radius_m)):
        raise ValueError(f"radius_m must be positive, got {radius_m}")
    xy = np.asarray(trajectory_xy_m, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"trajectory_xy_m must be (T, 2), got shape {xy.shape}")
    if max_step_m is not None:
        if not (max_step_m > 0):
            raise ValueError(f"max_step_m must be positive, got {max_step_m}")
        xy = _resample(xy, max_step_m)
    spec = ground_truth.spec
    rc = spec.world_to_cell(xy)
    inside = spec.contains(rc)
    if not inside.all():
        bad = xy[~inside][0]
        raise ValueError(
            f"trajectory point ({bad[0]:.3f}, {bad[1]:.3f}) lies outside the grid {spec.extent_xy_m()}"
        )
    occupied = ground_truth.occupied
    if not occupied.any() or xy.shape[0] == 0:
        return 0
    clearance = ndimage.distance_transform_edt(~occupied, sampling=spec.resolution_m)
    return int(np.count_nonzero(clearance[rc[:, 0], rc[:, 1]] < radius_m - spec.resolution_m / 2))


def _resample(xy: np.ndarray, max_step_m: float) -> np.ndarray:
    """(T', 2) the polyline ``xy`` (T, 2) with points inserted so no step exceeds ``max_step_m``."""
    if xy.shape[0] < 2:
        return xy
    seg = np.diff(xy, axis=0)
    pieces = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / max_step_m).astype(np.int64))
    seg_of = np.repeat(np.arange(seg.shape[0]), pieces)
    frac = (np.arange(seg_of.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)) / np.repeat(
        pieces, pieces
    )
    return np.concatenate([xy[seg_of] + frac[:, None] * seg[seg_of], xy[-1:]])
