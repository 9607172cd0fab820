"""The robot's two 2D laser scanners, simulated on the ground-truth grid.

The paper's Pioneer carries two 2D LIDARs that together see all around it (Sec. I, Fig. 1); their
scans build the 2D occupancy map used for exploration (Sec. II-A). Here the pair is modelled as one
360 degree scanner at the robot's centre, in the plane the ground truth was cut at
(``Params.lidar_height_m``): the two real scanners' fields of view are stitched into one, and the
small offset of their mounts is ignored (it does not change which cells they see in a 5 cm grid).

Each beam is cast through the ground-truth grid with the exact cell traversal of
``planner.mapping.raycast`` (vectorised over beams) and stops in the first OCCUPIED cell; its range is
the distance at which it enters that cell (the cell's face is the wall's surface in a rasterised
world). A beam that reaches ``max_range_m`` or leaves the grid first returns nothing: ``hit`` False
and range ``max_range_m``, as a real scanner reports "no return". Noise is not simulated.

Beams: ``B = round(2 pi / angular_resolution_rad)`` beams evenly spaced over the full turn (so the
actual spacing is ``2 pi / B``), the first along the robot's heading, counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.grid import Cell, OccupancyGrid
from planner.mapping.raycast import entry_distance_m, traverse_grid
from planner.params import Params
from planner.sim.world import Pose2D


@dataclass(frozen=True)
class LidarScan:
    """One 360 degree scan, everything the mapper may know about it. Arrays are read-only.

    Attributes:
        origin_xy_m: (2,) float64 scanner position (x, y), world frame, metres.
        angles_rad: (B,) float64 world-frame direction of each beam, in [-pi, pi), 0 = +x, CCW.
        ranges_m: (B,) float64 distance to the surface hit, or ``max_range_m`` where ``hit`` is False.
        hit: (B,) bool whether the beam returned from a surface within range.
        max_range_m: the scanner's maximum range, metres.
    """

    origin_xy_m: np.ndarray
    angles_rad: np.ndarray
    ranges_m: np.ndarray
    hit: np.ndarray
    max_range_m: float

    def directions_xy(self) -> np.ndarray:
        """(B, 2) float64 unit beam directions, world frame."""
        return np.stack([np.cos(self.angles_rad), np.sin(self.angles_rad)], axis=1)

    def endpoints_xy_m(self) -> np.ndarray:
        """(B, 2) float64 where each beam ended (surface or maximum range), world frame, metres."""
        return self.origin_xy_m + self.ranges_m[:, None] * self.directions_xy()


def beam_count(angular_resolution_rad: float) -> int:
    """Number of beams for a requested angular resolution over 360 degrees (at least 1)."""
    if not (angular_resolution_rad > 0 and math.isfinite(angular_resolution_rad)):
        raise ValueError(f"angular_resolution_rad must be positive, got {angular_resolution_rad}")
    return max(1, round(2.0 * math.pi / angular_resolution_rad))


def scan(
    ground_truth: OccupancyGrid,
    pose: Pose2D,
    max_range_m: float,
    angular_resolution_rad: float,
) -> LidarScan:
    """Cast one 360 degree scan from ``pose`` through the ground truth.

    Args:
        ground_truth: the world cut at scan height; only OCCUPIED cells stop a beam.
        pose: the robot's true pose (world frame); it must lie inside the grid.
        max_range_m: positive maximum range, metres.
        angular_resolution_rad: requested angle between beams (see the module docstring).
    Returns:
        The scan; see :class:`LidarScan`.
    """
    if not (max_range_m > 0 and math.isfinite(max_range_m)):
        raise ValueError(f"max_range_m must be positive and finite, got {max_range_m}")
    n_beams = beam_count(angular_resolution_rad)
    spec = ground_truth.spec
    origin = np.array([pose.x_m, pose.y_m], dtype=np.float64)
    if not spec.contains(spec.world_to_cell(origin)):
        raise ValueError(
            f"pose ({pose.x_m}, {pose.y_m}) lies outside the ground-truth grid {spec.extent_xy_m()}"
        )

    step = 2.0 * math.pi / n_beams
    angles = np.mod(pose.theta_rad + step * np.arange(n_beams) + math.pi, 2.0 * math.pi) - math.pi
    # Directions are derived from the stored angles exactly as LidarScan.directions_xy does, so the
    # mapper retraces bit-identical rays.
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    ranges = np.full(n_beams, float(max_range_m))
    hit = np.zeros(n_beams, dtype=bool)
    # Most beams indoors stop within a few metres, so cast in growing pieces and carry on only with
    # the beams that are still flying. Each piece restarts 1.5 cells before the previous one ended so
    # the pieces' cells overlap: no gap can open between two pieces at a cell corner.
    pending = np.arange(n_beams)
    cells_flat = ground_truth.cells.reshape(-1)
    piece_start_m = 0.0
    overlap_m = 1.5 * spec.resolution_m
    for piece_end_m in _piece_ends_m(float(max_range_m), spec.resolution_m):
        d = dirs[pending]
        starts = np.full(pending.size, max(0.0, piece_start_m - overlap_m))
        trav = traverse_grid(spec, origin, d, np.full(pending.size, piece_end_m), starts)
        occupied = cells_flat[trav.cells] == Cell.OCCUPIED
        hit_cells = np.flatnonzero(occupied)
        beam_of_hit = np.searchsorted(trav.offsets, hit_cells, side="right") - 1
        first = np.ones(hit_cells.size, dtype=bool)
        first[1:] = beam_of_hit[1:] != beam_of_hit[:-1]
        hit_cells, local = hit_cells[first], beam_of_hit[first]
        beams = pending[local]
        rows, cols = np.divmod(trav.cells[hit_cells], spec.cols)
        ranges[beams] = entry_distance_m(spec, origin, d[local], rows, cols)
        hit[beams] = True
        # Still flying: no hit in this piece and not yet out of the grid.
        still = trav.end_inside.copy()
        still[local] = False
        pending = pending[still]
        piece_start_m = piece_end_m
        if pending.size == 0:
            break
    for array in (origin, angles, ranges, hit):
        array.flags.writeable = False
    return LidarScan(origin, angles, ranges, hit, float(max_range_m))


def _piece_ends_m(max_range_m: float, resolution_m: float) -> list[float]:
    """Ends of the pieces a scan is cast in: 2 m (at least 40 cells), doubling up to the range."""
    ends = []
    end = max(2.0, 40 * resolution_m)
    while end < max_range_m:
        ends.append(end)
        end *= 2.0
    ends.append(max_range_m)
    return ends


@dataclass(frozen=True)
class Lidar:
    """The scanner's configuration; :meth:`scan` casts a scan with it."""

    max_range_m: float
    angular_resolution_rad: float

    def __post_init__(self) -> None:
        if not (self.max_range_m > 0 and math.isfinite(self.max_range_m)):
            raise ValueError(f"max_range_m must be positive and finite, got {self.max_range_m}")
        beam_count(self.angular_resolution_rad)

    @classmethod
    def from_params(cls, params: Params) -> Lidar:
        """The scanner of ``params`` (``lidar_max_range_m``, ``lidar_angular_resolution_deg``)."""
        return cls(params.lidar_max_range_m, math.radians(params.lidar_angular_resolution_deg))

    @property
    def beam_count(self) -> int:
        return beam_count(self.angular_resolution_rad)

    def scan(self, ground_truth: OccupancyGrid, pose: Pose2D) -> LidarScan:
        """One scan from ``pose``; see :func:`scan`."""
        return scan(ground_truth, pose, self.max_range_m, self.angular_resolution_rad)
