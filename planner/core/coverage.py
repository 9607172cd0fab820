"""Coverage of an observation viewpoint: which informative cells it sees (Sasongko and Miura, Sec. II-C-2).

The paper's camera (a Kinect) sees depth between 0.5 m and 8 m, is panned to seven positions because its
horizontal field of view is only 57 deg, and refuses surfaces seen at an incidence angle above 80 deg
(Fig. 6). The GHEC solver (Sec. II-C-3) needs the coverage of hundreds of candidate viewpoints per
replan and the coverage map (how many viewpoints see each cell, Figs. 7-8) built from them.

Visibility rule (the definition; :mod:`planner.core.coverage_reference` implements it literally).
Geometry is on the grid: the viewpoint is snapped to the centre of the cell containing it (at most
``resolution_m / sqrt(2)`` away, 3.5 mm at 0.05 m), and every target cell is represented by its centre.
With the offset ``(dx, dy) = (dcol, drow)`` from viewpoint cell to target cell (row grows with +y, so
this is the world-frame direction) and ``d = sqrt(dx**2 + dy**2)`` cells, cell ``c`` is covered by
viewpoint ``v`` iff all of:

1. ``c`` is in ``region.mask`` (free, informative, unobserved) and ``c != v``;
2. range: ``min_range_m <= resolution_m * d <= max_range_m`` (to within ``RANGE_TOLERANCE_M``);
3. field of view: for at least one pan ``k`` with world-frame direction ``u_k`` (pans evenly spaced
   over 360 deg from ``pan_offset_rad``, :meth:`SensorModel.pan_directions_xy`),
   ``dx*u_kx + dy*u_ky >= cos(hfov/2) * d`` (to within ``FOV_TOLERANCE_CELLS``; with 7 x 57 deg the
   whole circle passes);
4. incidence: with the region normal ``n`` at ``c``, ``n_x*(-dx) + n_y*(-dy) >= cos(max_incidence) * d``
   evaluated in float32 (the normals' precision), i.e. the angle between ``n`` and the direction from
   ``c`` to ``v`` is at most ``max_incidence``;
5. line of sight: the closed segment between the two cell centres meets the closed square of no
   non-FREE cell (UNKNOWN and OCCUPIED block; a segment grazing a blocker's corner is blocked, so rays
   never slip between two diagonally touching wall cells). Cells outside the grid are never needed:
   a segment between two centres inside the grid only meets cells inside it.

A viewpoint outside the grid or in a non-free cell covers nothing. Conditions 2-4 are evaluated with
the same floating-point expressions as the reference, and condition 5 with exact integer arithmetic,
so this module returns **exactly** the reference's cell sets (tested on random maps with hypothesis
and on seeded maps; the benchmark reports the Jaccard index, which is 1.0).

Fast algorithm (per viewpoint, on the window of radius ``max_range`` around it):

* Per model, one table over the window's offsets: range and field-of-view masks, distances, the
  bearing bin of every target offset, and, for every possible blocker offset, the angular interval its
  square subtends (as bins), its nearest and farthest distance.
* Targets = window cells that are informative, in range and field of view, and pass the incidence test.
  Blockers = non-free cells 8-adjacent to a free cell (a segment leaving free space must first touch
  such a cell, so the others never decide anything).
* An angular z-buffer over ``ANGLE_BINS`` bearing bins gives, per bin, a lower bound ``lo`` on the
  distance of the first blocker any ray in the bin can meet (min nearest-distance of blockers whose
  interval overlaps the bin) and an upper bound ``hi`` (min farthest-distance of blockers whose interval
  covers the whole bin). A target at distance ``r`` with ``r < lo + 0.5`` is visible (a blocker meeting
  the segment is at least half a cell before the target centre), one with ``r > hi`` is hidden.
* The few targets in between (shadow edges, oblique walls) are decided exactly: each is tested against
  the blockers of its bin with an integer segment-square intersection test.

This is the idea of a polar warp into (angle x radius) space (e.g. ``cv2.warpPolar`` and a running
"still visible" scan along the radius), but with bounds instead of samples: a sampled warp can only
approximate the rule (rays leak through one-cell walls or lose cells at shadow edges), whereas the
bounds decide ~99.5 % of the targets exactly and leave ~50-100 per viewpoint for the exact test.
Measured on ``env_a`` (``vantage bench --only coverage``): about 1 ms per viewpoint on 400 x 400
cells, some 700 times faster than the reference, Jaccard index 1.0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.informative import InformativeRegion
from planner.grid import Cell, OccupancyGrid
from planner.params import Params

#: Bearing bins of the angular z-buffer (a power of two). More bins tighten the bounds (fewer exact
#: tests) but lengthen the per-blocker interval expansion; 1024-4096 measured alike on the 400 x 400
#: benchmark map, 512 was 50 % slower; on the 3128 queries of the env_a mission (partial maps,
#: unobserved regions) 1024 took 6 % less than 2048 and 4096 5 % more. 1024 bins are 0.35 deg, one
#: cell at 8 m.
ANGLE_BINS = 1024

#: Range and field-of-view limits that fall exactly on a cell centre (0.1 m * 19 cells vs 1.9 m, a
#: 45 deg wedge edge through a diagonal) count as inside rather than being lost to rounding.
RANGE_TOLERANCE_M = 1e-9
FOV_TOLERANCE_CELLS = 1e-9

#: Slack, radians, by which blocker intervals are widened (overlap) or narrowed (full cover) so that
#: floating-point bearings on bin edges can only make a test less decisive, never wrong.
_ANGLE_SLACK_RAD = 1e-9
#: Slack, cells, on distance comparisons against the z-buffer bounds, for the same reason.
_DIST_SLACK_CELLS = 1e-6


@dataclass(frozen=True)
class SensorModel:
    """The RGB-D camera's coverage limits (Sec. II-C-2).

    Attributes:
        min_range_m: nearest depth it measures, metres (Params.depth_min_range_m).
        max_range_m: farthest depth, metres (Params.depth_max_range_m).
        pan_positions: images per viewpoint, at evenly spaced pans over 360 deg (Params.camera_pan_positions).
        hfov_rad: horizontal field of view of one image, radians (Params.camera_hfov_deg).
        max_incidence_rad: largest angle between a cell's surface normal and the direction to the
            camera, radians (Params.max_incidence_deg).
        pan_offset_rad: world-frame bearing of the first pan (0 = +x, counter-clockwise).
    """

    min_range_m: float
    max_range_m: float
    pan_positions: int
    hfov_rad: float
    max_incidence_rad: float
    pan_offset_rad: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_range_m) and self.min_range_m >= 0):
            raise ValueError(f"min_range_m must be finite and >= 0, got {self.min_range_m}")
        if not (math.isfinite(self.max_range_m) and self.max_range_m > self.min_range_m):
            raise ValueError(
                f"max_range_m must be finite and above min_range_m ({self.min_range_m}), got {self.max_range_m}"
            )
        if int(self.pan_positions) != self.pan_positions or self.pan_positions < 1:
            raise ValueError(f"pan_positions must be a positive integer, got {self.pan_positions}")
        if not (0 < self.hfov_rad <= 2 * math.pi):
            raise ValueError(f"hfov_rad must be in (0, 2*pi], got {self.hfov_rad}")
        if not (0 < self.max_incidence_rad <= math.pi / 2):
            raise ValueError(
                f"max_incidence_rad must be in (0, pi/2], got {self.max_incidence_rad}"
            )
        if not math.isfinite(self.pan_offset_rad):
            raise ValueError(f"pan_offset_rad must be finite, got {self.pan_offset_rad}")

    @classmethod
    def from_params(cls, params: Params) -> SensorModel:
        """The sensor of ``params`` (depth range, pans, field of view, incidence limit)."""
        return cls(
            min_range_m=params.depth_min_range_m,
            max_range_m=params.depth_max_range_m,
            pan_positions=params.camera_pan_positions,
            hfov_rad=params.camera_hfov_rad,
            max_incidence_rad=params.max_incidence_rad,
        )

    def pan_directions_xy(self) -> np.ndarray:
        """(pan_positions, 2) float64 unit vectors (x, y), world frame, of the pan centre lines."""
        angles = (
            self.pan_offset_rad + 2 * np.pi * np.arange(self.pan_positions) / self.pan_positions
        )
        return np.stack([np.cos(angles), np.sin(angles)], axis=-1)

    @property
    def cos_half_fov(self) -> float:
        return math.cos(self.hfov_rad / 2)

    @property
    def cos_max_incidence(self) -> float:
        return math.cos(self.max_incidence_rad)


def viewpoint_cell(grid: OccupancyGrid, viewpoint_xy_m: np.ndarray) -> tuple[int, int] | None:
    """The ``(row, col)`` a viewpoint (2,) (x, y) m stands in, or None if outside the grid or not FREE."""
    xy = np.asarray(viewpoint_xy_m, dtype=np.float64)
    if xy.shape != (2,) or not (math.isfinite(xy[0]) and math.isfinite(xy[1])):
        raise ValueError(
            f"viewpoint_xy_m must be a finite (2,) point (x, y), got {viewpoint_xy_m!r}"
        )
    # GridSpec.world_to_cell's float64 expressions on Python floats (the same IEEE doubles).
    spec = grid.spec
    col = math.floor((float(xy[0]) - spec.origin_x_m) / spec.resolution_m)
    row = math.floor((float(xy[1]) - spec.origin_y_m) / spec.resolution_m)
    if not (0 <= row < spec.rows and 0 <= col < spec.cols):
        return None
    if grid.cells[row, col] != Cell.FREE:
        return None
    return row, col


class CoverageModel:
    """The coverage of viewpoints on one map and informative region (Sec. II-C-2), fast and exact.

    Build once per map and region (the tables cost some 60 ms for the paper's sensor at 0.05 m), then
    query many viewpoints. The model copies what it needs into padded layers (about 16 MB for a
    400 x 400 grid), so later changes to the grid's or region's arrays do not affect it; after
    construction it only remembers the answers it gave, per viewpoint cell.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        region: InformativeRegion,
        sensor: SensorModel,
        *,
        angle_bins: int = ANGLE_BINS,
        tables_from: CoverageModel | None = None,
    ) -> None:
        """Tables for ``grid`` (the robot's map), ``region`` (on the same grid) and ``sensor``.

        ``angle_bins`` (a power of two >= 4) only tunes speed: the results are exact for any value.
        ``tables_from``: a model of an earlier map; its per-offset tables (which depend only on the
        sensor, the resolution and ``angle_bins``, and are most of the build's cost) are shared
        when those match, and built afresh otherwise. Only speed depends on it.
        """
        if angle_bins < 4 or angle_bins & (angle_bins - 1) or angle_bins > 2**15:
            raise ValueError(f"angle_bins must be a power of two in [4, 32768], got {angle_bins}")
        shape = grid.spec.shape
        if region.mask.shape != shape or region.normals_xy.shape != (*shape, 2):
            raise ValueError(
                f"region arrays {region.mask.shape}/{region.normals_xy.shape} do not match the grid {shape}"
            )
        self.grid = grid
        self.region = region
        self.sensor = sensor
        # Answers by viewpoint cell (the rule depends on the viewpoint only through its cell).
        self._seen: dict[tuple[int, int], np.ndarray] = {}
        res = grid.spec.resolution_m
        rows, cols = shape
        # Window half-size: every target and every blocker that can meet a segment to it lies within
        # max_range of the viewpoint, hence within this many cells along each axis.
        self._half = half = math.floor(sensor.max_range_m / res) + 1
        side = 2 * half + 1
        self._side = side

        # ---- padded per-cell layers (padding = blocking, non-informative) --------------------------
        free = grid.free
        padded_free = np.zeros((rows + 2 * half, cols + 2 * half), dtype=bool)
        padded_free[half:-half, half:-half] = free
        self._info = np.zeros_like(padded_free)
        self._info[half:-half, half:-half] = region.mask & free
        # Non-free cells 8-adjacent to a free cell: the only cells a segment from free space can meet
        # first (it leaves free space through an edge or a corner of such a cell).
        near_free = np.zeros_like(padded_free)
        near_free[1:-1, 1:-1] = (
            padded_free[:-2, :-2] | padded_free[:-2, 1:-1] | padded_free[:-2, 2:]
            | padded_free[1:-1, :-2] | padded_free[1:-1, 2:]
            | padded_free[2:, :-2] | padded_free[2:, 1:-1] | padded_free[2:, 2:]
        )  # fmt: skip
        self._blockers = near_free & ~padded_free
        normals = np.zeros((*padded_free.shape, 2), dtype=np.float32)
        normals[half:-half, half:-half] = region.normals_xy
        self._nx = np.ascontiguousarray(normals[..., 0])
        self._ny = np.ascontiguousarray(normals[..., 1])
        # Grid rows and columns (first, last) that hold informative cells, None without any: a
        # window only needs its part inside them (on a partial map or for a region with most cells
        # observed, often half the window or less).
        info_rows = np.flatnonzero(self._info.any(axis=1)) - half
        info_cols = np.flatnonzero(self._info.any(axis=0)) - half
        self._info_box = (
            (int(info_rows[0]), int(info_rows[-1]), int(info_cols[0]), int(info_cols[-1]))
            if info_rows.size
            else None
        )

        # Window flat index -> grid flat index, relative to the grid cell of the window's corner.
        off = np.arange(-half, half + 1, dtype=np.int64)
        self._to_grid = ((off[:, None] + half) * cols + (off[None, :] + half)).ravel()
        tables_key = (sensor, res, int(angle_bins))
        if tables_from is not None and tables_from._tables_key == tables_key:
            for name in _OFFSET_TABLES:
                setattr(self, name, getattr(tables_from, name))
        else:
            self._build_offset_tables(sensor, res, int(angle_bins))
        self._tables_key = tables_key

    def _build_offset_tables(self, sensor: SensorModel, res: float, angle_bins: int) -> None:
        """The per-offset tables over the window (``_OFFSET_TABLES``); read-only once built."""
        half = self._half
        # ---- per-offset tables over the window (side x side, offset (dx, dy) at [dy + h, dx + h]) ----
        off = np.arange(-half, half + 1, dtype=np.int64)
        dy, dx = np.meshgrid(off, off, indexing="ij")  # dy = drow, dx = dcol
        d2 = dx * dx + dy * dy
        dist = np.sqrt(d2.astype(np.float64))
        dist_m = res * dist
        in_range = (
            (dist_m >= sensor.min_range_m - RANGE_TOLERANCE_M)
            & (dist_m <= sensor.max_range_m + RANGE_TOLERANCE_M)
            & (d2 > 0)
        )
        in_fov = np.zeros_like(in_range)
        for ux, uy in sensor.pan_directions_xy():
            in_fov |= dx * ux + dy * uy >= sensor.cos_half_fov * dist - FOV_TOLERANCE_CELLS
        self._target_ok = in_range & in_fov
        # Incidence test n . (-d) >= cos(max_incidence) * |d|, evaluated densely over the window in
        # float32 (the normals' own precision; half the memory traffic of float64).
        self._ndx = (-dx).astype(np.float32)
        self._ndy = (-dy).astype(np.float32)
        self._inc_rhs = np.float32(sensor.cos_max_incidence) * dist.astype(np.float32)
        self._dist = dist.ravel()
        self._dx = dx.ravel()
        self._dy = dy.ravel()

        nbins = int(angle_bins)
        self._nbins = nbins
        bin_width = 2 * np.pi / nbins
        bearing = np.mod(np.arctan2(dy, dx), 2 * np.pi)
        self._target_bin = np.minimum((bearing / bin_width).astype(np.int64), nbins - 1).ravel()

        # Blocker squares [dx +- 0.5] x [dy +- 0.5]: angular interval from the corners, measured
        # relative to the centre's bearing (a square not containing the origin subtends < pi).
        cx = dx[..., None] + np.array([-0.5, 0.5, 0.5, -0.5])
        cy = dy[..., None] + np.array([-0.5, -0.5, 0.5, 0.5])
        centre = np.arctan2(dy, dx)
        rel = np.mod(np.arctan2(cy, cx) - centre[..., None] + np.pi, 2 * np.pi) - np.pi
        lo_angle = centre + rel.min(axis=-1)
        hi_angle = centre + rel.max(axis=-1)
        # Nearest point of the square to the origin (clamp), farthest corner.
        nearest_x = np.clip(0.0, dx - 0.5, dx + 0.5)
        nearest_y = np.clip(0.0, dy - 0.5, dy + 0.5)
        self._bmin = np.hypot(nearest_x, nearest_y).ravel()
        self._bmax = np.sqrt(np.max(cx * cx + cy * cy, axis=-1)).ravel()
        # Overlapped bins (interval widened by the slack) and fully covered bins (narrowed), stored
        # as first bin and count so a viewpoint expands them for its blockers only.
        first = np.floor((lo_angle - _ANGLE_SLACK_RAD) / bin_width).astype(np.int64)
        last = np.floor((hi_angle + _ANGLE_SLACK_RAD) / bin_width).astype(np.int64)
        self._ov_first = np.mod(first, nbins).ravel()
        self._ov_count = (last - first + 1).ravel()
        full_first = np.ceil((lo_angle + _ANGLE_SLACK_RAD) / bin_width).astype(np.int64)
        full_last = np.floor((hi_angle - _ANGLE_SLACK_RAD) / bin_width).astype(np.int64) - 1
        self._full_first = np.mod(full_first, nbins).ravel()
        self._full_count = np.maximum(full_last - full_first + 1, 0).ravel()
        # A blocker matters only if it can come before some target: nearest point within max range.
        self._blocker_ok = (
            (np.maximum(np.abs(dx), np.abs(dy)) >= 1)
            & (self._bmin.reshape(dx.shape) <= sensor.max_range_m / res)
        )  # fmt: skip
        for name in _OFFSET_TABLES:
            table = getattr(self, name)
            if isinstance(table, np.ndarray):
                table.flags.writeable = False

    # ------------------------------------------------------------------------------------------------
    def covered(self, viewpoint_xy_m: np.ndarray) -> np.ndarray:
        """The informative cells one viewpoint sees (rule in the module docstring).

        Args:
            viewpoint_xy_m: (2,) float (x, y), world frame, metres.
        Returns:
            (K,) int64 sorted flat indices ``row * cols + col`` into the grid, read-only (the model
            keeps each cell's answer: GHEC and the junction candidates ask for many viewpoints
            again); empty if the viewpoint is outside the grid or not on a FREE cell.
        """
        cell = viewpoint_cell(self.grid, viewpoint_xy_m)
        if cell is None:
            return np.zeros(0, dtype=np.int64)
        seen = self._seen.get(cell)
        if seen is None:
            seen = self._covered_from(*cell)
            seen.flags.writeable = False
            self._seen[cell] = seen
        return seen

    def _covered_from(self, vr: int, vc: int) -> np.ndarray:
        """:meth:`covered` of the viewpoint on grid cell (vr, vc), a FREE cell."""
        side, half = self._side, self._half
        if self._info_box is None:
            return np.zeros(0, dtype=np.int64)
        # Window rows/cols i = grid row - (vr - half) (padded row vr + i), the viewpoint at
        # (half, half). Targets can only lie where the window meets the informative box.
        r0, r1, c0, c1 = self._info_box
        i0, i1 = max(r0 - vr + half, 0), min(r1 - vr + half, side - 1) + 1
        j0, j1 = max(c0 - vc + half, 0), min(c1 - vc + half, side - 1) + 1
        if i0 >= i1 or j0 >= j1:
            return np.zeros(0, dtype=np.int64)

        # Targets: informative, in range and field of view, facing the viewpoint. Dense over that
        # part of the window: cheaper than gathering normals for the ~50k informative cells of a
        # cluttered disc. The incidence test n . (-d) >= cos(max_incidence) |d| is in float32 (the
        # normals' own precision; half the memory traffic of float64).
        win, pad = (
            (slice(i0, i1), slice(j0, j1)),
            (slice(vr + i0, vr + i1), slice(vc + j0, vc + j1)),
        )
        facing = self._nx[pad] * self._ndx[win]
        facing += self._ny[pad] * self._ndy[win]
        hits = facing >= self._inc_rhs[win]
        hits &= self._info[pad]
        hits &= self._target_ok[win]
        t = _window_offsets(np.flatnonzero(hits), i0, j0, j1 - j0, side)
        if t.size == 0:
            return np.zeros(0, dtype=np.int64)
        # A blocker that meets the segment to a target lies in the segment's bounding box, so in
        # the box spanned by the viewpoint and the targets' part of the window.
        i0, i1, j0, j1 = min(i0, half), max(i1, half + 1), min(j0, half), max(j1, half + 1)
        win, pad = (
            (slice(i0, i1), slice(j0, j1)),
            (slice(vr + i0, vr + i1), slice(vc + j0, vc + j1)),
        )
        b = _window_offsets(
            np.flatnonzero(self._blockers[pad] & self._blocker_ok[win]), i0, j0, j1 - j0, side
        )
        t = t[self._visible(t, b)]
        # Window order is row-major, hence so is the grid order: the result is sorted.
        return self._to_grid[t] + ((vr - half) * self.grid.spec.cols + (vc - half))

    def covered_many(self, viewpoints_xy_m: np.ndarray) -> list[np.ndarray]:
        """:meth:`covered` of each of ``viewpoints_xy_m`` (N, 2) (x, y) m; a list of N index arrays."""
        pts = np.asarray(viewpoints_xy_m, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"viewpoints_xy_m must have shape (N, 2), got {pts.shape}")
        return [self.covered(p) for p in pts]

    def coverage_count(self, viewpoints_xy_m: np.ndarray) -> np.ndarray:
        """The coverage map (Figs. 7-8): (rows, cols) uint16, how many of the (N, 2) viewpoints see each cell.

        Counts saturate at 65535.
        """
        sets = self.covered_many(viewpoints_xy_m)
        rows, cols = self.grid.spec.shape
        if not sets:
            return np.zeros((rows, cols), dtype=np.uint16)
        counts = np.bincount(np.concatenate(sets), minlength=rows * cols)
        return np.minimum(counts, np.iinfo(np.uint16).max).astype(np.uint16).reshape(rows, cols)

    # ------------------------------------------------------------------------------------------------
    def _visible(self, t: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(T,) bool line of sight of window targets ``t`` given window blocker offsets ``b``."""
        if b.size == 0:
            return np.ones(t.size, dtype=bool)
        nbins = self._nbins
        # Angular z-buffer: lower bound from every overlapped bin, upper bound from fully covered bins.
        ov_count = self._ov_count[b]
        ov_bins = _expand(self._ov_first[b], ov_count, nbins)
        ov_bmin = np.repeat(self._bmin[b], ov_count)
        lo = np.full(nbins, np.inf)
        np.minimum.at(lo, ov_bins, ov_bmin)
        full_count = self._full_count[b]
        hi = np.full(nbins, np.inf)
        np.minimum.at(
            hi,
            _expand(self._full_first[b], full_count, nbins),
            np.repeat(self._bmax[b], full_count),
        )

        tb = self._target_bin[t]
        r = self._dist[t]
        visible = r < lo[tb] + (0.5 - _DIST_SLACK_CELLS)
        unsure = np.flatnonzero(~visible & (r <= hi[tb] + _DIST_SLACK_CELLS))
        if unsure.size == 0:
            return visible

        # Exact decision for the unsure targets against the blockers of their bins. Only blockers no
        # farther than the bin's guaranteed hit can matter; group those (bin, blocker) pairs by bin.
        ub = tb[unsure]
        wanted = np.zeros(nbins, dtype=bool)
        wanted[ub] = True
        keep = np.flatnonzero(wanted[ov_bins] & (ov_bmin <= hi[ov_bins] + _DIST_SLACK_CELLS))
        pair_bin = ov_bins[keep]
        order = np.argsort(pair_bin, kind="stable")
        pair_blocker = np.repeat(b, ov_count)[keep[order]]
        bin_start = np.searchsorted(pair_bin[order], np.arange(nbins + 1))

        starts = bin_start[ub]
        counts = bin_start[ub + 1] - starts
        idx = _expand(starts, counts, None)
        owner = np.repeat(np.arange(unsure.size), counts)
        tgt = t[unsure][owner]
        blk = pair_blocker[idx]
        hit = _segment_meets_square(self._dx[tgt], self._dy[tgt], self._dx[blk], self._dy[blk])
        blocked = np.zeros(unsure.size, dtype=bool)
        blocked[owner[hit]] = True
        visible[unsure] = ~blocked
        return visible


#: The attributes :meth:`CoverageModel._build_offset_tables` sets (shared through ``tables_from``).
_OFFSET_TABLES = (
    "_target_ok",
    "_ndx",
    "_ndy",
    "_inc_rhs",
    "_dist",
    "_dx",
    "_dy",
    "_nbins",
    "_target_bin",
    "_bmin",
    "_bmax",
    "_ov_first",
    "_ov_count",
    "_full_first",
    "_full_count",
    "_blocker_ok",
)


def _window_offsets(k: np.ndarray, i0: int, j0: int, width: int, side: int) -> np.ndarray:
    """Window flat offsets ``i * side + j`` of the (K,) int64 flat indices ``k`` into the part of
    the window from row ``i0`` and column ``j0`` that is ``width`` columns wide (order kept)."""
    if width == side:
        k += i0 * side
        return k
    i, j = np.divmod(k, width)
    i += i0
    i *= side
    i += j
    i += j0
    return i


def _expand(first: np.ndarray, count: np.ndarray, modulo: int | None) -> np.ndarray:
    """Ragged ranges ``first[i] + arange(count[i])`` concatenated: (sum(count),) int64.

    Values are taken modulo ``modulo`` (a power of two) if given.
    """
    range_start = np.cumsum(count) - count
    values = np.repeat(first - range_start, count)
    values += np.arange(values.size)
    if modulo is not None:
        values &= modulo - 1
    return values


def _segment_meets_square(
    tx: np.ndarray, ty: np.ndarray, bx: np.ndarray, by: np.ndarray
) -> np.ndarray:
    """Whether the closed segment from (0, 0) to (tx, ty) meets the closed square [bx +- 1/2] x [by +- 1/2].

    All (P,) int64, cell units; exact (integer arithmetic on doubled coordinates). Mirroring makes the
    target's coordinates non-negative; then, with ``X, Y >= 0``, the segment ``t * (X, Y)``, t in [0, 1],
    meets the square iff the t-intervals of the x slab, the y slab and [0, 1] overlap, i.e. every lower
    end is <= every upper end (cross-multiplied by the positive denominators 2X, 2Y; the cases X = 0 or
    Y = 0 reduce correctly to "the square straddles the axis").
    """
    sx = np.where(tx < 0, -1, 1)
    sy = np.where(ty < 0, -1, 1)
    X, Y = tx * sx, ty * sy
    bx2, by2 = 2 * bx * sx, 2 * by * sy
    return (
        (bx2 - 1 <= 2 * X)
        & (bx2 + 1 >= 0)
        & (by2 - 1 <= 2 * Y)
        & (by2 + 1 >= 0)
        & ((bx2 - 1) * Y <= (by2 + 1) * X)
        & ((by2 - 1) * X <= (bx2 + 1) * Y)
    )
