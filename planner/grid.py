"""Occupancy grids and the one place that converts between metric points and cells.

Conventions (the whole project): world frame x east, y north, z up, metres. A grid cell is indexed
``(row, col)`` with row growing with +y and col with +x, so ``cells[0, 0]`` is the south-west corner
cell and its lower-left corner sits at ``(origin_x_m, origin_y_m)``. (ROS map PGMs store the top row
first; their loader flips them.) Cell centres are at ``origin + (index + 0.5) * resolution``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class Cell(IntEnum):
    """Classes of an occupancy grid cell, stored as uint8."""

    FREE = 0
    OCCUPIED = 1
    UNKNOWN = 2


@dataclass(frozen=True)
class GridSpec:
    """Geometry of a grid: ``rows x cols`` cells of ``resolution_m`` with its lower-left corner at the origin."""

    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    rows: int
    cols: int

    def __post_init__(self) -> None:
        if not (self.resolution_m > 0):
            raise ValueError(f"resolution_m must be positive, got {self.resolution_m}")
        if self.rows <= 0 or self.cols <= 0:
            raise ValueError(f"grid must have at least one cell, got {self.rows}x{self.cols}")

    @classmethod
    def covering(
        cls, min_xy_m: tuple[float, float], max_xy_m: tuple[float, float], resolution_m: float
    ) -> GridSpec:
        """The smallest grid of ``resolution_m`` cells whose extent contains the box [min, max]."""
        cols = max(1, int(np.ceil((max_xy_m[0] - min_xy_m[0]) / resolution_m - 1e-9)))
        rows = max(1, int(np.ceil((max_xy_m[1] - min_xy_m[1]) / resolution_m - 1e-9)))
        return cls(float(resolution_m), float(min_xy_m[0]), float(min_xy_m[1]), rows, cols)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def width_m(self) -> float:
        return self.cols * self.resolution_m

    @property
    def height_m(self) -> float:
        return self.rows * self.resolution_m

    @property
    def cell_area_m2(self) -> float:
        return self.resolution_m * self.resolution_m

    def world_to_cell(self, xy_m: np.ndarray) -> np.ndarray:
        """Cells containing metric points.

        Args:
            xy_m: (..., 2) points (x, y) in the world frame, metres.
        Returns:
            (..., 2) int64 ``(row, col)``; may lie outside the grid (check with :meth:`contains`).
        """
        xy = np.asarray(xy_m, dtype=np.float64)
        col = np.floor((xy[..., 0] - self.origin_x_m) / self.resolution_m).astype(np.int64)
        row = np.floor((xy[..., 1] - self.origin_y_m) / self.resolution_m).astype(np.int64)
        return np.stack([row, col], axis=-1)

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """Centres of cells.

        Args:
            rc: (..., 2) ``(row, col)`` indices (ints or fractional).
        Returns:
            (..., 2) float64 (x, y) in the world frame, metres.
        """
        rc = np.asarray(rc, dtype=np.float64)
        x = self.origin_x_m + (rc[..., 1] + 0.5) * self.resolution_m
        y = self.origin_y_m + (rc[..., 0] + 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def contains(self, rc: np.ndarray) -> np.ndarray:
        """(...,) bool: whether each ``(row, col)`` of ``rc`` (..., 2) lies inside the grid."""
        rc = np.asarray(rc)
        return (
            (rc[..., 0] >= 0)
            & (rc[..., 0] < self.rows)
            & (rc[..., 1] >= 0)
            & (rc[..., 1] < self.cols)
        )

    def extent_xy_m(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the grid's outer edges, metres."""
        return (
            self.origin_x_m,
            self.origin_y_m,
            self.origin_x_m + self.width_m,
            self.origin_y_m + self.height_m,
        )


@dataclass(frozen=True)
class OccupancyGrid:
    """A classified grid: ``cells`` (rows, cols) uint8 of :class:`Cell` values on ``spec``.

    Used for the ground truth (sim side) and for the robot's own map (planner side); the planner only
    ever receives the robot's.
    """

    spec: GridSpec
    cells: np.ndarray

    def __post_init__(self) -> None:
        if self.cells.shape != self.spec.shape:
            raise ValueError(
                f"cells shape {self.cells.shape} does not match spec {self.spec.shape}"
            )
        if self.cells.dtype != np.uint8:
            raise ValueError(f"cells must be uint8, got {self.cells.dtype}")

    @property
    def free(self) -> np.ndarray:
        """(rows, cols) bool."""
        return self.cells == Cell.FREE

    @property
    def occupied(self) -> np.ndarray:
        """(rows, cols) bool."""
        return self.cells == Cell.OCCUPIED

    @property
    def unknown(self) -> np.ndarray:
        """(rows, cols) bool."""
        return self.cells == Cell.UNKNOWN

    def free_area_m2(self) -> float:
        return float(np.count_nonzero(self.free)) * self.spec.cell_area_m2
