"""The simulated building: what exists, independent of any sensor.

A :class:`World` is data only: axis-aligned-or-rotated boxes (walls, furniture, small objects) and, for
imported 2D plans, the plan's raster. Loaders (``planner.sim.loaders``) build it from the three file
formats; ``planner.sim.ground_truth`` cuts it at the LIDAR's height into the ground-truth grid;
``planner.sim.scene`` turns it into a coloured trimesh for the camera and the viewer.

This module is on the simulation side: the planner never imports it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from planner.grid import OccupancyGrid

BoxKind = Literal["wall", "desk", "shelf", "cabinet", "table", "object", "block"]

#: Kinds whose top faces (and everything of kind "object") are the paper's informative surfaces:
#: where books, phones and cups lie (Sec. II-B). ``informative_surface_coverage_3d`` is measured on them.
INFORMATIVE_KINDS: frozenset[str] = frozenset({"desk", "shelf", "table", "object"})


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the world frame: position in metres, heading in radians (0 = +x, CCW)."""

    x_m: float
    y_m: float
    theta_rad: float = 0.0


@dataclass(frozen=True)
class Box:
    """A solid box standing in the world.

    Attributes:
        center_xy_m: centre of its footprint (x, y), world frame, metres.
        size_xyz_m: extent along its own axes (length along yaw, width, height), metres.
        base_z_m: height of its bottom face above the floor, metres.
        yaw_rad: rotation about +z of its length axis from +x.
        color_rgb: (3,) uint8-range ints.
        kind: what it is; walls of imported plans are kind "block".
        name: a label for messages and the viewer.
    """

    center_xy_m: tuple[float, float]
    size_xyz_m: tuple[float, float, float]
    base_z_m: float = 0.0
    yaw_rad: float = 0.0
    color_rgb: tuple[int, int, int] = (200, 200, 200)
    kind: BoxKind = "wall"
    name: str = ""

    @property
    def top_z_m(self) -> float:
        return self.base_z_m + self.size_xyz_m[2]


@dataclass(frozen=True)
class Doorway:
    """An opening cut through every wall it overlaps: centre (x, y) m, width m along the wall."""

    center_xy_m: tuple[float, float]
    width_m: float


@dataclass(frozen=True)
class World:
    """A building to explore.

    Attributes:
        name: short name (bundled world name or file stem).
        source: where it was loaded from (path), for messages.
        bounds_xy_m: (x_min, y_min, x_max, y_max) of everything in it, metres.
        boxes: every solid (walls with doorways already cut, furniture, objects).
        doorways: the openings, kept for drawing and documentation.
        start: the robot's start pose, or None to use the documented default.
        raster: for imported 2D plans (ROS map, HouseExpo), the plan itself: free cells free, occupied
            and unknown solid. None for YAML worlds. The ground truth takes it as is (resampled
            conservatively to the grid resolution).
        wall_height_m: height walls of imported plans are extruded to.
    """

    name: str
    source: str
    bounds_xy_m: tuple[float, float, float, float]
    boxes: tuple[Box, ...] = ()
    doorways: tuple[Doorway, ...] = ()
    start: Pose2D | None = None
    raster: OccupancyGrid | None = None
    wall_height_m: float = 2.5
    metadata: dict[str, str] = field(default_factory=dict, compare=False)

    @property
    def width_m(self) -> float:
        return self.bounds_xy_m[2] - self.bounds_xy_m[0]

    @property
    def height_m(self) -> float:
        return self.bounds_xy_m[3] - self.bounds_xy_m[1]
