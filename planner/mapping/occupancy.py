"""The robot's own 2D map: a log-odds occupancy grid built from LIDAR scans only.

The paper maps with an occupancy grid (Sec. II-A, Elfes [15]) and classifies each cell as free,
occupied or unknown by its probability. This is that map. It is fed :class:`LidarScan` data and
nothing else (never the ground truth), from the robot's true pose: localisation is not simulated.

Update rule (the usual inverse sensor model of a range finder, in log-odds ``l = log(p / (1 - p))``):
for every beam, the cells it crossed before its end lose ``miss``; the cell a returning beam ended in
gains ``hit``. Within one scan each cell is updated at most once, and a cell that some beam ended in
counts as a hit only (so nearby beams grazing a wall do not erase it). A beam without a return clears
the cells up to its maximum range, because in the simulation no return means nothing was there.
Log-odds are clamped to ``[-clamp, clamp]`` so the map can still change its mind.

The beams are retraced with the LIDAR's own exact traversal (``planner.mapping.raycast``), so with the
ground truth's grid geometry the mapper crosses exactly the cells the scanner crossed; the end cell
is the first cell on the ray entered at the measured range, found by the same slab test the scanner
used to measure it, so a beam never marks a cell behind the surface it hit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.mapping.raycast import entry_distance_m, traverse_grid
from planner.params import Params

if TYPE_CHECKING:
    from planner.sim.lidar import LidarScan

#: How far past the measured range a returning beam is traced, in cells, so the cell it entered at
#: that range is surely part of the traversal; within that overshoot at most two more cells follow.
_OVERSHOOT_CELLS = 1e-3
#: Slack when comparing a cell's entry distance with the measured range (float round trip m <-> cells).
_RANGE_TOLERANCE_CELLS = 1e-9


class LogOddsMap:
    """A log-odds occupancy grid on ``spec``, updated scan by scan.

    Args:
        spec: the map's geometry (usually the ground truth's, but any grid works).
        hit: log-odds added to a beam's end cell, > 0.
        miss: log-odds subtracted from each cell a beam crossed, > 0.
        clamp: log-odds are kept in ``[-clamp, clamp]``, > 0.
    """

    def __init__(self, spec: GridSpec, hit: float, miss: float, clamp: float) -> None:
        for name, value in (("hit", hit), ("miss", miss), ("clamp", clamp)):
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive and finite, got {value}")
        self.spec = spec
        self.hit = float(hit)
        self.miss = float(miss)
        self.clamp = float(clamp)
        self._logodds = np.zeros(spec.shape, dtype=np.float64)
        self._touched = np.zeros(spec.shape, dtype=bool)
        self.scans_integrated = 0

    @classmethod
    def from_params(cls, spec: GridSpec, params: Params) -> LogOddsMap:
        """A map with ``lidar_logodds_hit``, ``lidar_logodds_miss`` and ``map_logodds_clamp``."""
        return cls(
            spec, params.lidar_logodds_hit, params.lidar_logodds_miss, params.map_logodds_clamp
        )

    @property
    def logodds(self) -> np.ndarray:
        """(rows, cols) float64 read-only view of the log-odds (0 = never observed or undecided)."""
        view = self._logodds.view()
        view.flags.writeable = False
        return view

    @property
    def touched(self) -> np.ndarray:
        """(rows, cols) bool read-only view: cells some beam has updated."""
        view = self._touched.view()
        view.flags.writeable = False
        return view

    def probability(self) -> np.ndarray:
        """(rows, cols) float64 occupancy probability ``1 / (1 + exp(-l))``."""
        return 1.0 / (1.0 + np.exp(-self._logodds))

    def integrate(self, scan: LidarScan) -> None:
        """Add one scan (taken at ``scan.origin_xy_m``) to the map."""
        angles = np.asarray(scan.angles_rad, dtype=np.float64)
        ranges = np.asarray(scan.ranges_m, dtype=np.float64)
        hit = np.asarray(scan.hit, dtype=bool)
        if not (angles.shape == ranges.shape == hit.shape) or angles.ndim != 1:
            raise ValueError(
                f"scan arrays must be (B,) alike, got angles {angles.shape}, ranges {ranges.shape}, hit {hit.shape}"
            )
        if ranges.size == 0:
            self.scans_integrated += 1
            return
        spec = self.spec
        origin = np.asarray(scan.origin_xy_m, dtype=np.float64)
        dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        lengths = ranges + np.where(hit, _OVERSHOOT_CELLS * spec.resolution_m, 0.0)
        trav = traverse_grid(spec, origin, dirs, lengths)
        counts = trav.counts
        first, after = trav.offsets[:-1], trav.offsets[1:]

        # The end cell of a returning beam is the first of its last three cells whose entry distance
        # reaches the measured range; cells from there on are not "crossed". If two distinct cells are
        # entered at that same distance the beam went exactly through a cell corner and the range
        # cannot say which of them stopped it: such a beam updates neither (its earlier cells are
        # still cleared), so a corner never lets a hit or a miss leak to the far side of a wall.
        keep = np.ones(trav.cells.size, dtype=bool)
        hit_beams = np.flatnonzero(hit & trav.end_inside & (counts > 0))
        end_cells = np.zeros(0, dtype=np.int64)
        if hit_beams.size:
            depth = min(3, int(counts[hit_beams].max()))
            # (H, depth) positions of the last-but-two ... last cell, clipped to the beam's own cells
            # (a clipped duplicate repeats the same position and is ignored below).
            cand = after[hit_beams, None] - depth + np.arange(depth)[None, :]
            cand = np.maximum(cand, first[hit_beams, None])
            cand_rows, cand_cols = np.divmod(trav.cells[cand.ravel()], spec.cols)
            t_m = entry_distance_m(
                spec, origin, np.repeat(dirs[hit_beams], depth, axis=0), cand_rows, cand_cols
            ).reshape(cand.shape)
            tol_m = _RANGE_TOLERANCE_CELLS * spec.resolution_m
            target = ranges[hit_beams, None]
            reached = t_m >= target - tol_m
            distinct = np.ones(cand.shape, dtype=bool)
            distinct[:, 1:] = cand[:, 1:] != cand[:, :-1]
            at_range = distinct & (np.abs(t_m - target) <= tol_m)
            # Entry distances grow along the traversal, so the first True is the end cell.
            pick = np.where(reached.any(axis=1), reached.argmax(axis=1), depth - 1)
            end_pos = cand[np.arange(hit_beams.size), pick]
            for j in range(depth):
                drop = cand[:, j] >= end_pos
                keep[cand[drop, j]] = False
            end_cells = trav.cells[end_pos[at_range.sum(axis=1) < 2]]

        # Fancy-index updates apply once per distinct cell however often it repeats, which is the
        # "once per scan" rule. Hits are written last from the values before the misses, so a cell
        # that is both some beam's end and another beam's crossing counts as a hit only.
        # The crossed cells repeat a lot (every beam crosses the cells round the robot): they are
        # marked on a grid first and updated once each.
        logodds = self._logodds.reshape(-1)
        touched = self._touched.reshape(-1)
        marked = np.zeros(logodds.size, dtype=bool)
        marked[trav.cells[keep]] = True
        crossed = np.flatnonzero(marked)
        before_hit = logodds[end_cells]
        logodds[crossed] = np.maximum(logodds[crossed] - self.miss, -self.clamp)
        logodds[end_cells] = np.minimum(before_hit + self.hit, self.clamp)
        touched |= marked
        touched[end_cells] = True
        self.scans_integrated += 1

    def classify(self, occupied_probability: float, free_probability: float) -> OccupancyGrid:
        """The three-class map of Sec. II-A.

        A cell is OCCUPIED if its probability exceeds ``occupied_probability``, FREE if it is below
        ``free_probability``, UNKNOWN otherwise and wherever no beam has ever reached.

        Args:
            occupied_probability: in (0, 1).
            free_probability: in (0, 1), not above ``occupied_probability``.
        Returns:
            The classified grid on ``spec`` (a new array; later scans do not change it).
        """
        if not (0.0 < occupied_probability < 1.0):
            raise ValueError(f"occupied_probability must be in (0, 1), got {occupied_probability}")
        if not (0.0 < free_probability < 1.0):
            raise ValueError(f"free_probability must be in (0, 1), got {free_probability}")
        if free_probability > occupied_probability:
            raise ValueError(
                f"free_probability {free_probability} must not exceed occupied_probability {occupied_probability}"
            )
        # Thresholds compared in log-odds: p > q  <=>  l > logit(q), without exp over the grid.
        occ_l = math.log(occupied_probability / (1.0 - occupied_probability))
        free_l = math.log(free_probability / (1.0 - free_probability))
        cells = np.full(self.spec.shape, Cell.UNKNOWN, dtype=np.uint8)
        cells[(self._logodds > occ_l) & self._touched] = Cell.OCCUPIED
        cells[(self._logodds < free_l) & self._touched] = Cell.FREE
        return OccupancyGrid(self.spec, cells)
