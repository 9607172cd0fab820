"""One entry point for every world the simulator can run, and the robot's start pose on it.

:func:`load_world` takes a bundled world's name (``worlds/<name>.yaml``) or a path and dispatches on
the file: ``.yaml``/``.yml`` with an ``image:`` key (or with nothing but map_server keys) is a ROS
map_server map, any other YAML is a world file, ``.json`` is a HouseExpo plan. Whatever is wrong with the file comes back as one
:class:`WorldFileError` naming the file, the field and the problem.

Start pose (the robot must begin on free space with room around it, as in the paper's experiments):
the world file's ``start``, or ``--start X,Y[,THETA]`` (:func:`parse_start`, THETA in degrees), both
checked by :func:`check_start`; otherwise :func:`default_start`: among free cells whose clearance (to
the nearest solid cell's edge) is at least the robot radius plus :data:`START_MARGIN_M`, keep the
largest connected component (the space the robot can actually reach; specks of free space inside
furniture or outside a surveyed building are smaller) and take its cell nearest the centre of the
world's bounds, heading +x.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from planner.errors import StartPoseError, WorldFileError
from planner.grid import OccupancyGrid
from planner.sim.houseexpo import load_houseexpo
from planner.sim.ros_map import load_ros_map, read_yaml_mapping
from planner.sim.world import Pose2D, World
from planner.sim.world_file import load_world_file

#: Folder of the bundled worlds (data, beside the package in the repository).
WORLDS_DIR = Path(__file__).resolve().parents[2] / "worlds"

#: Extra clearance beyond the robot's radius wanted around a default start, metres.
START_MARGIN_M = 0.15


def bundled_worlds() -> list[str]:
    """Names of the bundled worlds (``worlds/*.yaml``), sorted."""
    if not WORLDS_DIR.is_dir():
        return []
    return sorted(p.stem for p in WORLDS_DIR.glob("*.yaml"))


def load_world(name_or_path: str) -> World:
    """A World from a bundled name or a file in any supported format.

    Raises:
        WorldFileError: no such world or file, unsupported format, or anything wrong inside it.
    """
    text = str(name_or_path)
    if text in bundled_worlds() and not Path(text).exists():
        return load_world_file(WORLDS_DIR / f"{text}.yaml")
    path = Path(text)
    if not path.exists():
        hint = ""
        if path.suffix == "" and "/" not in text:
            names = ", ".join(bundled_worlds()) or "none"
            hint = f"; bundled worlds: {names}"
        raise WorldFileError(text, "", f"no such world or file{hint}")
    if path.is_dir():
        raise WorldFileError(text, "", "is a folder; give a world file")
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        data = read_yaml_mapping(path)
        if _looks_like_ros_map(data):
            return load_ros_map(path, data)
        return load_world_file(path, data)
    if suffix == ".json":
        return load_houseexpo(path)
    if suffix in (".pgm", ".png", ".bmp"):
        raise WorldFileError(text, "", "is a map image; give the ROS map YAML that names it")
    raise WorldFileError(
        text,
        "",
        f"unsupported format {suffix or '(no suffix)'}: expected a world .yaml, a ROS map .yaml or a HouseExpo .json",
    )


#: Keys only a ROS map YAML has: one without ``image:`` is still a (broken) ROS map, and should be
#: told that its image is missing rather than that ``resolution`` is not a world-file key.
_ROS_ONLY_KEYS = frozenset(
    {"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"}
)


def _looks_like_ros_map(data: dict) -> bool:
    return "image" in data or (
        bool(_ROS_ONLY_KEYS & set(data)) and not (set(data) - _ROS_ONLY_KEYS)
    )


def parse_start(text: str) -> Pose2D:
    """``"X,Y"`` or ``"X,Y,THETA"`` (metres, metres, degrees) as a Pose2D (heading in radians).

    Raises:
        StartPoseError: not two or three comma-separated finite numbers.
    """
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) not in (2, 3):
        raise StartPoseError(f"start {text!r}: expected X,Y or X,Y,THETA (metres, degrees)")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise StartPoseError(f"start {text!r}: X, Y and THETA must be numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise StartPoseError(f"start {text!r}: X, Y and THETA must be finite numbers")
    theta_rad = math.radians(values[2]) if len(values) == 3 else 0.0
    return Pose2D(values[0], values[1], theta_rad)


def clearance_m(ground_truth: OccupancyGrid) -> np.ndarray:
    """(rows, cols) float64 metres from each free cell's centre to the nearest solid cell's edge.

    Cells outside the grid count as solid; non-free cells get 0.
    """
    free = np.pad(ground_truth.free, 1, constant_values=False).astype(np.uint8)
    dist_px = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    clearance = (dist_px.astype(np.float64) - 0.5) * ground_truth.spec.resolution_m
    return np.where(ground_truth.free, np.maximum(clearance, 0.0), 0.0)


def check_start(pose: Pose2D, ground_truth: OccupancyGrid, robot_radius_m: float) -> Pose2D:
    """``pose`` if the robot fits there, else StartPoseError with the coordinates and the reason."""
    where = f"start ({pose.x_m:.3f}, {pose.y_m:.3f})"
    rc = ground_truth.spec.world_to_cell(np.array([pose.x_m, pose.y_m]))
    if not bool(ground_truth.spec.contains(rc)):
        x0, y0, x1, y1 = ground_truth.spec.extent_xy_m()
        raise StartPoseError(
            f"{where} lies outside the map [{x0:.2f}, {x1:.2f}] x [{y0:.2f}, {y1:.2f}] m"
        )
    r, c = int(rc[0]), int(rc[1])
    if not ground_truth.free[r, c]:
        raise StartPoseError(
            f"{where} is on an occupied cell (a wall, furniture, or unknown space of the map)"
        )
    room = float(clearance_m(ground_truth)[r, c])
    if room < robot_radius_m:
        raise StartPoseError(
            f"{where} has only {room:.2f} m clearance to the nearest obstacle; the robot needs its radius {robot_radius_m:.2f} m"
        )
    return pose


def default_start(world: World, ground_truth: OccupancyGrid, robot_radius_m: float) -> Pose2D:
    """The documented default start: the reachable free cell with clearance nearest the world's centre.

    Args:
        world: the world (its bounds' centre is the target).
        ground_truth: its ground-truth grid.
        robot_radius_m: the robot's radius, metres.
    Raises:
        StartPoseError: no free cell has clearance of at least ``robot_radius_m``.
    """
    if not robot_radius_m > 0:
        raise ValueError(f"robot_radius_m must be positive, got {robot_radius_m}")
    clearance = clearance_m(ground_truth)
    for margin_m in (START_MARGIN_M, 0.0):
        ok = clearance >= robot_radius_m + margin_m
        if ok.any():
            break
    else:
        raise StartPoseError(
            f"world {world.name!r} has no free cell with {robot_radius_m:.2f} m clearance for the robot to start on"
        )
    labels, count = ndimage.label(ok, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    sizes[0] = 0
    rows, cols = np.nonzero(labels == int(np.argmax(sizes)))
    xy = ground_truth.spec.cell_to_world(np.stack([rows, cols], axis=1))
    x0, y0, x1, y1 = world.bounds_xy_m
    d2 = (xy[:, 0] - (x0 + x1) / 2.0) ** 2 + (xy[:, 1] - (y0 + y1) / 2.0) ** 2
    best = int(np.argmin(d2))
    return Pose2D(float(xy[best, 0]), float(xy[best, 1]), 0.0)


def resolve_start(
    world: World, ground_truth: OccupancyGrid, robot_radius_m: float, override: Pose2D | None = None
) -> Pose2D:
    """The start pose to use: ``override`` (``--start``), else the world's own, else the default; checked."""
    if override is not None:
        return check_start(override, ground_truth, robot_radius_m)
    if world.start is not None:
        return check_start(world.start, ground_truth, robot_radius_m)
    return default_start(world, ground_truth, robot_radius_m)
