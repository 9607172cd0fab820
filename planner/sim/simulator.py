"""The simulated robot in its world: ground truth, sensors, motion and the clock, behind one wall.

:class:`Simulator` owns everything the planner must never read (the world, its ground-truth grid and
mesh). It hands the planner a :class:`RobotBody`: the robot as its software sees it, with sensors
(``scan``: the two LIDARs, 360 degrees; ``capture``: the RGB-D camera at ``camera_pan_positions`` pans)
and motion (``drive`` along a path, turning in place at each corner), on a simulated clock. The body
returns sensor data only; localisation is not simulated, so poses are the true ones.

Time model: turning in place at ``robot_turn_rate_deg_s``, driving at ``robot_linear_speed_mps``,
``camera_time_per_image_s`` per RGB-D image; computation takes no simulated time (so missions are
deterministic; the wall-clock compute time is reported separately). :attr:`Simulator.sensor_wall_s`
adds up the wall-clock time the simulated sensors themselves take (for benchmarks).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from planner.params import Params
from planner.sim.camera import DepthCapture, RgbdCamera, default_threads
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.lidar import Lidar, LidarScan, clearance_cells
from planner.sim.loaders import resolve_start
from planner.sim.robot import SimRobot
from planner.sim.scene import WorldScene, build_scene
from planner.sim.world import Pose2D, World


@dataclass(frozen=True)
class DriveResult:
    """How a drive ended: ``reached`` the path's end, or stopped early after ``distance_m``."""

    reached: bool
    distance_m: float


class RobotBody:
    """The planner's handle on the robot: sensors and motion, no ground truth."""

    def __init__(self, sim: Simulator) -> None:
        self._sim = sim

    @property
    def pose(self) -> Pose2D:
        return self._sim.robot.pose

    @property
    def t_s(self) -> float:
        return self._sim.robot.t_s

    @property
    def travelled_distance_m(self) -> float:
        return self._sim.robot.travelled_distance_m

    @property
    def trajectory(self) -> np.ndarray:
        """(T, 4) float64 rows ``t_s, x_m, y_m, theta_rad``."""
        return self._sim.robot.trajectory

    @property
    def time_breakdown_s(self) -> tuple[float, float, float]:
        """Seconds spent (driving, turning in place, taking images) so far; they add up to t_s
        (the robot's own odometry and clock, not ground truth)."""
        robot = self._sim.robot
        return robot.drive_time_s, robot.turn_time_s, robot.wait_time_s

    def scan(self) -> LidarScan:
        """One 360-degree LIDAR scan from the current pose."""
        return self._sim.scan()

    def capture(self) -> Iterator[DepthCapture]:
        """The observation of Sec. III-C: one RGB-D image per pan position; advances the clock.

        The images come in pan order as they are rendered: use each (add it to the cloud) while the
        next ones are still being cast.
        """
        return self._sim.capture()

    def drive(
        self, path_xy_m: np.ndarray, max_distance_m: float, on_scan: Callable[[LidarScan], bool]
    ) -> DriveResult:
        """Follow ``path_xy_m`` (P, 2) world-frame metres from the current position.

        The robot turns in place to each segment's heading, drives it, and takes a LIDAR scan every
        ``lidar_scan_spacing_m`` and at the end; ``on_scan(scan)`` returning False stops the drive
        there (the planner saw something that blocks the path). The drive also stops after
        ``max_distance_m``. The first path point should be the robot's position.
        """
        return self._sim.drive(path_xy_m, max_distance_m, on_scan)


def mission_camera_threads() -> int:
    """Threads for a mission's camera: the CPUs this process may use but one, at least one.

    In a mission the images are cast and added to the cloud in the background while the planner
    works (:mod:`planner.mapping.cloud_integrator`), with time to spare; the planner's thread and the
    integrator's keep about one CPU busy. More camera threads only compete with them. Measured on
    env_a's full-camera mission with 2 CPUs: 9.8-9.9 s with one camera thread, 10.5-11.1 s with two.
    """
    return max(1, default_threads() - 1)


class Simulator:
    """World, ground truth, sensors and robot for one mission.

    Args:
        world: the building.
        params: sensor, robot and grid parameters.
        start: start pose override (``--start``); else the world's, else the default rule.
        reuse: a previous simulator; its scene and camera (the Embree BVH) are reused when the world
            and camera parameters are the same, which makes a Reset in the browser instant.
    """

    def __init__(
        self,
        world: World,
        params: Params,
        start: Pose2D | None = None,
        reuse: Simulator | None = None,
    ) -> None:
        self.world = world
        self.params = params
        same_world = reuse is not None and reuse.world is world
        if (
            same_world
            and reuse.params.grid_resolution_m == params.grid_resolution_m
            and (reuse.params.lidar_height_m == params.lidar_height_m)
        ):
            self.ground_truth = reuse.ground_truth
        else:
            self.ground_truth = ground_truth_grid(
                world, params.grid_resolution_m, params.lidar_height_m
            )
        self.scene: WorldScene = reuse.scene if same_world else build_scene(world)
        camera_key = _camera_key(params)
        if same_world and _camera_key(reuse.params) == camera_key:
            self.camera = reuse.camera
        else:
            self.camera = RgbdCamera.from_params(
                self.scene.mesh, params, threads=mission_camera_threads()
            )
        self.lidar = Lidar.from_params(params)
        # Where the ground truth leaves beams open (the scans skip those stretches: same scans).
        self._clearance = clearance_cells(self.ground_truth)
        pose = resolve_start(world, self.ground_truth, params.robot_radius_m, start)
        self.robot = SimRobot.from_params(params, pose)
        self.body = RobotBody(self)
        #: Wall-clock seconds spent simulating each sensor so far ("lidar", "camera"): the cost of
        #: the simulation itself, which the planner's compute times do not include.
        self.sensor_wall_s: dict[str, float] = {"lidar": 0.0, "camera": 0.0}

    @property
    def trajectory(self) -> np.ndarray:
        return self.robot.trajectory

    def scan(self) -> LidarScan:
        t0 = time.perf_counter()
        scan = self.lidar.scan(self.ground_truth, self.robot.pose, self._clearance)
        self.sensor_wall_s["lidar"] += time.perf_counter() - t0
        return scan

    def capture(self) -> Iterator[DepthCapture]:
        t0 = time.perf_counter()
        images = self.camera.observe_stream(self.robot.pose, self.params.camera_pan_positions)
        self.sensor_wall_s["camera"] += time.perf_counter() - t0
        self.robot.wait(self.params.camera_time_per_image_s * self.params.camera_pan_positions)
        return self._timed(images)

    def _timed(self, images: Iterator[DepthCapture]) -> Iterator[DepthCapture]:
        """``images``, adding the time spent waiting for each to ``sensor_wall_s["camera"]``."""
        while True:
            t0 = time.perf_counter()
            image = next(images, None)
            self.sensor_wall_s["camera"] += time.perf_counter() - t0
            if image is None:
                return
            yield image

    def drive(
        self, path_xy_m: np.ndarray, max_distance_m: float, on_scan: Callable[[LidarScan], bool]
    ) -> DriveResult:
        start_m = self.robot.travelled_distance_m
        for sample in self.robot.drive(path_xy_m):
            keep_going = on_scan(self.scan())
            driven = sample.travelled_distance_m - start_m
            if sample.path_end:
                return DriveResult(True, driven)
            if not keep_going or driven >= max_distance_m - 1e-9:
                return DriveResult(False, driven)
        return DriveResult(True, self.robot.travelled_distance_m - start_m)


def _camera_key(params: Params) -> tuple:
    return (
        params.camera_width_px,
        params.camera_height_px,
        params.camera_hfov_deg,
        params.camera_vfov_deg,
        params.depth_min_range_m,
        params.depth_max_range_m,
        params.camera_mount_height_m,
        params.camera_tilt_deg,
    )
