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

Speed: most of a beam's cells lie in open space. With the ground truth's :func:`clearance_cells`
(computed once per ground truth; the simulator does), each beam is first marched along its open
stretch, by the distance each cell is known to be from every occupied cell and from the grid's edge
(sphere tracing on the grid), and its traversal starts just before the stretch ends. The traversal
from there lists the same cells as one from the robot, so the scan is the same (tested against a
single traversal on random maps and on a bundled world); it costs about a third less.

Beams: ``B = round(2 pi / angular_resolution_rad)`` beams evenly spaced over the full turn (so the
actual spacing is ``2 pi / B``), the first along the robot's heading, counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from planner.grid import Cell, GridSpec, OccupancyGrid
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


def clearance_cells(ground_truth: OccupancyGrid) -> np.ndarray:
    """How far a beam may go from each cell before it can meet an OCCUPIED cell or the grid's edge.

    For a point anywhere in cell A and a point in an occupied cell B (closed squares), the distance
    is at least the distance between their centres minus sqrt(2) (each point lies within sqrt(2)/2
    of its centre), and the grid's edge is at least as far as the whole cells between A and it. So
    no segment from a point of A shorter than this bound touches an occupied cell or leaves the grid.

    Returns:
        (rows + 2, cols + 2) float64, cells (multiply by ``resolution_m`` for metres), >= 0: cell
        (r, c) of the grid at [r + 1, c + 1], in a ring of zeros (off the grid); 0 also on and next
        to occupied cells and on the grid's outer cells.
    """
    rows, cols = ground_truth.spec.shape
    occupied = ground_truth.cells == Cell.OCCUPIED
    r = np.arange(rows, dtype=np.float64)[:, None]
    c = np.arange(cols, dtype=np.float64)[None, :]
    bound = np.minimum(np.minimum(r, rows - 1 - r), np.minimum(c, cols - 1 - c))
    if occupied.any():
        # 1.5 instead of sqrt(2): a margin for the rounding of the points a beam is marched to.
        centres = ndimage.distance_transform_edt(~occupied) - 1.5
        bound = np.maximum(np.minimum(centres, bound), 0.0)
    padded = np.zeros((rows + 2, cols + 2))
    padded[1:-1, 1:-1] = bound
    padded.flags.writeable = False
    return padded


def scan(
    ground_truth: OccupancyGrid,
    pose: Pose2D,
    max_range_m: float,
    angular_resolution_rad: float,
    clearance: np.ndarray | None = None,
) -> LidarScan:
    """Cast one 360 degree scan from ``pose`` through the ground truth.

    Args:
        ground_truth: the world cut at scan height; only OCCUPIED cells stop a beam.
        pose: the robot's true pose (world frame); it must lie inside the grid.
        max_range_m: positive maximum range, metres.
        angular_resolution_rad: requested angle between beams (see the module docstring).
        clearance: :func:`clearance_cells` of ``ground_truth``, to skip the open stretch of each
            beam (the same scan, faster; compute it once per ground truth).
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
    if clearance is not None and clearance.shape != (spec.rows + 2, spec.cols + 2):
        raise ValueError(
            f"clearance must be {(spec.rows + 2, spec.cols + 2)} (clearance_cells), got {clearance.shape}"
        )
    # Beams are cast in rounds, each over a stretch of growing length, carrying on only with the
    # beams still flying. A round restarts 1.5 cells before the previous one ended so the rounds'
    # cells overlap: no gap can open between two of them at a cell corner. With ``clearance`` a
    # round first skips the open stretch ahead of each beam (see _open_stretch_m).
    res = spec.resolution_m
    max_m = float(max_range_m)
    pending = np.arange(n_beams)
    checked_m = np.zeros(n_beams)
    cells_flat = ground_truth.cells.reshape(-1)
    overlap_m = 1.5 * res
    stretch_m = max(1.0, 20 * res) if clearance is not None else max(2.0, 40 * res)
    first_round = True
    while pending.size:
        starts = np.maximum(checked_m[pending] - overlap_m, 0.0)
        if clearance is not None:
            if first_round:
                # A beam open up to past its range has nothing to hit.
                starts = _skip_open_m(spec, clearance, origin, dirs[pending], starts)
                open_all_way = starts >= max_m
                pending, starts = pending[~open_all_way], starts[~open_all_way]
            else:
                # The few beams past the first stretch (some 5 %: past a corner, or far): one
                # round to the maximum range costs less than more rounds.
                stretch_m = max_m
        first_round = False
        ends = np.minimum(starts + stretch_m, max_m)
        d = dirs[pending]
        trav = traverse_grid(spec, origin, d, ends, starts)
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
        # Still flying: no hit yet, not out of the grid, not at the maximum range.
        still = trav.end_inside & (ends < max_m)
        still[local] = False
        checked_m[pending] = ends
        pending = pending[still]
        stretch_m *= 2.0
    for array in (origin, angles, ranges, hit):
        array.flags.writeable = False
    return LidarScan(origin, angles, ranges, hit, float(max_range_m))


#: Most steps of the march along the open stretch of a beam (the steps shrink near a wall).
_MARCH_STEPS = 16


def _skip_open_m(
    spec: GridSpec,
    clearance: np.ndarray,
    origin_xy_m: np.ndarray,
    directions_xy: np.ndarray,
    starts_m: np.ndarray,
) -> np.ndarray:
    """Where each beam's traversal may start instead of ``starts_m``, with the same first hit.

    From its start each beam is marched on by the clearance of the cell it is in (a disc no
    occupied cell touches, inside the grid) until the steps fall under a cell, so the stretch
    [start, t) touches no occupied cell. The traversal may then start at t - 1 cell: the cells it
    lists from there are the full traversal's (the row and column crossings are computed from the
    origin, not the start), except possibly, through rounding, a cell next to the new start, which
    lies on the open stretch. A start moves only if that leaves half a cell of the stretch before it.

    Args:
        spec: the grid; clearance: (rows + 2, cols + 2) :func:`clearance_cells`, cells.
        origin_xy_m: (2,) scan origin; directions_xy: (B, 2) unit beam directions, world frame.
        starts_m: (B,) where each beam's traversal would start, metres; each start point lies in
            the grid.
    Returns:
        (B,) float64 metres, each ``>= starts_m``.
    """
    cols = spec.cols
    # Every point the march visits lies in the closed grid (up to rounding), so its cell index in
    # the clearance's zero ring is always valid.
    flat = clearance.reshape(-1)
    res = spec.resolution_m
    u0 = (origin_xy_m[0] - spec.origin_x_m) / res + 1.0
    v0 = (origin_xy_m[1] - spec.origin_y_m) / res + 1.0
    start = starts_m / res
    t = start.copy()
    uv0 = np.array([[u0], [v0]])
    dirs = np.ascontiguousarray(directions_xy.T)  # (2, B)
    for _ in range(_MARCH_STEPS):
        uv = np.floor(dirs * t + uv0).astype(np.int64)
        step = flat[uv[1] * (cols + 2) + uv[0]]
        # A step under a cell is not worth it (the beam is near a wall): the beam stops there for
        # good, since its cell, hence its step, stays the same.
        step[step < 1.0] = 0.0
        if not step.any():
            break
        t += step
    moved = t - 1.0
    return np.where(moved >= start + 0.5, moved, start) * res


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

    def scan(
        self, ground_truth: OccupancyGrid, pose: Pose2D, clearance: np.ndarray | None = None
    ) -> LidarScan:
        """One scan from ``pose``; see :func:`scan`."""
        return scan(ground_truth, pose, self.max_range_m, self.angular_resolution_rad, clearance)
