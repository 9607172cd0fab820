"""Exact grid traversal of many rays at once: the one ray caster of the LIDAR and of the mapper.

The paper's robot builds its 2D occupancy grid (Sec. II-A, after Elfes) from two 2D LIDARs. Both the
simulated scanner (``planner.sim.lidar``, which finds where each beam stops in the ground truth) and
the robot's mapper (``planner.mapping.occupancy``, which clears the cells a beam crossed and marks the
cell it ended in) must agree on which cells a beam crosses, so the traversal lives here, once.

Algorithm (an Amanatides-Woo traversal, restated so that numpy can do all beams together):

1. Every ray is clipped to the grid's rectangle (Liang-Barsky), so nothing outside is ever produced.
2. A ray crosses a run of columns. At each vertical grid line it crosses, the row it is in there is
   ``floor(y)`` at that crossing; that one value ends the run of rows in the column before and starts
   the run in the column after. So each column holds a contiguous run of rows, and consecutive
   columns share a row: the cell sequence is 4-connected. A 4-connected path can never slip between
   two cells that touch only at a corner, so no beam passes through a one-cell-thick diagonal wall.
   A ray through a grid corner visits one of the two side cells (the one the x step or the y step
   reaches first, as floor() decides), never jumps diagonally.
3. Float rounding is monotone, so those rows are monotone along a ray; clamping them between the
   ray's start and end rows is all it takes to keep step 2 exact under rounding.
4. Two ``np.repeat`` expansions (rays to columns, columns to cells) and a cumulative sum of index
   steps give the flat cell indices in traversal order, ray after ray. The cost is linear in the
   number of cells; there is no sort and no Python loop over rays or cells.

Frames: rays are given in the world frame (x east, y north, metres). Internally this module works in
continuous cell coordinates ``u = (x - origin_x_m) / resolution_m`` (column axis) and
``v = (y - origin_y_m) / resolution_m`` (row axis), so cell ``(row, col)`` is the unit square
``[col, col+1) x [row, row+1)``; see ``planner.grid`` for the cell conventions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.grid import GridSpec


@dataclass(frozen=True)
class Traversal:
    """The cells a bundle of B rays crosses, flattened in traversal order (ray 0's cells first).

    Attributes:
        cells: (C,) int64 flat index ``row * spec.cols + col`` of each crossed cell.
        offsets: (B+1,) int64; ray ``b`` crossed ``cells[offsets[b]:offsets[b+1]]`` (empty when the
            ray misses the grid), ordered from the ray's start to its end.
        end_inside: (B,) bool, True where the ray's end point lies inside the grid, i.e. the ray was
            not cut short by the grid's edge.
        grid_cols: the grid's number of columns (to split flat indices).
    """

    cells: np.ndarray
    offsets: np.ndarray
    end_inside: np.ndarray
    grid_cols: int

    @property
    def counts(self) -> np.ndarray:
        """(B,) int64 number of cells each ray crossed."""
        return np.diff(self.offsets)

    @property
    def rows(self) -> np.ndarray:
        """(C,) int64 row of each crossed cell."""
        return self.cells // self.grid_cols

    @property
    def cols(self) -> np.ndarray:
        """(C,) int64 column of each crossed cell."""
        return self.cells % self.grid_cols


def to_cell_units(spec: GridSpec, xy_m: np.ndarray) -> np.ndarray:
    """Continuous cell coordinates (u = column axis, v = row axis) of world points.

    Args:
        xy_m: (..., 2) float (x, y) world frame, metres.
    Returns:
        (..., 2) float64 (u, v); the cell containing a point is ``(floor(v), floor(u))``.
    """
    xy = np.asarray(xy_m, dtype=np.float64)
    return np.stack(
        [
            (xy[..., 0] - spec.origin_x_m) / spec.resolution_m,
            (xy[..., 1] - spec.origin_y_m) / spec.resolution_m,
        ],
        axis=-1,
    )


def traverse_grid(
    spec: GridSpec,
    origin_xy_m: np.ndarray,
    directions_xy: np.ndarray,
    lengths_m: np.ndarray,
    starts_m: np.ndarray | None = None,
) -> Traversal:
    """Every cell each ray crosses, from ``starts_m`` to ``lengths_m`` along its direction.

    Args:
        spec: the grid.
        origin_xy_m: (2,) float start of every ray, world frame, metres (may lie outside the grid).
        directions_xy: (B, 2) float unit direction of each ray, world frame.
        lengths_m: (B,) float non-negative length of each ray, metres.
        starts_m: (B,) float distance along each ray where the traversal starts (default 0), metres;
            a ray with ``starts_m >= lengths_m`` crosses nothing (unless both are 0).
    Returns:
        The crossed cells (only cells inside the grid). A ray of length 0 whose origin is inside the
        grid crosses exactly the cell it starts in.
    """
    origin = np.asarray(origin_xy_m, dtype=np.float64)
    dirs = np.asarray(directions_xy, dtype=np.float64)
    lengths = np.asarray(lengths_m, dtype=np.float64)
    if origin.shape != (2,) or not np.all(np.isfinite(origin)):
        raise ValueError(f"origin_xy_m must be a finite (2,) point, got {origin!r}")
    if dirs.ndim != 2 or dirs.shape[1] != 2:
        raise ValueError(f"directions_xy must be (B, 2), got shape {dirs.shape}")
    if lengths.shape != (dirs.shape[0],):
        raise ValueError(f"lengths_m must be ({dirs.shape[0]},), got shape {lengths.shape}")
    if lengths.size and (not np.all(np.isfinite(lengths)) or lengths.min() < 0):
        raise ValueError(f"lengths_m must be finite and >= 0, got min {lengths.min()}")
    if dirs.size and not np.all(np.isfinite(dirs)):
        raise ValueError("directions_xy must be finite")

    rows_n, cols_n = spec.rows, spec.cols
    u0, v0 = to_cell_units(spec, origin)
    du, dv = dirs[:, 0], dirs[:, 1]
    length = lengths / spec.resolution_m
    n_rays = dirs.shape[0]

    # 1. Liang-Barsky clip of each segment [start, length] to the box [0, cols] x [0, rows].
    if starts_m is None:
        t_enter = np.zeros(n_rays)
    else:
        t_enter = np.asarray(starts_m, dtype=np.float64) / spec.resolution_m
        if t_enter.shape != (n_rays,) or not np.all(t_enter >= 0):
            raise ValueError(f"starts_m must be ({n_rays},) and >= 0, got shape {t_enter.shape}")
        t_enter = t_enter.copy()
    t_exit = length.copy()
    valid = np.ones(n_rays, dtype=bool)
    for p0, d, hi in ((u0, du, cols_n), (v0, dv, rows_n)):
        moving = d != 0
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            ta = (0.0 - p0) / d
            tb = (hi - p0) / d
        lo_t = np.where(moving, np.minimum(ta, tb), -np.inf)
        hi_t = np.where(moving, np.maximum(ta, tb), np.inf)
        np.maximum(t_enter, lo_t, out=t_enter)
        np.minimum(t_exit, hi_t, out=t_exit)
        # A ray parallel to this axis must start strictly inside its slab (the far edge is outside).
        if not (0.0 <= p0 < hi):
            valid &= moving
    origin_inside = (0.0 <= u0 < cols_n) and (0.0 <= v0 < rows_n)
    valid &= (t_enter < t_exit) | (
        (t_enter == 0.0) & (t_exit == 0.0) & (length == 0.0) & origin_inside
    )
    end_inside = valid & (t_exit >= length)

    ray_ids = np.flatnonzero(valid)
    offsets = np.zeros(n_rays + 1, dtype=np.int64)
    if ray_ids.size == 0:
        return Traversal(np.zeros(0, dtype=np.int64), offsets, end_inside, cols_n)

    du, dv = du[ray_ids], dv[ray_ids]
    ts, te = t_enter[ray_ids], t_exit[ray_ids]
    us, vs = u0 + ts * du, v0 + ts * dv
    ue, ve = u0 + te * du, v0 + te * dv
    su = np.sign(du).astype(np.int64)
    sv = np.sign(dv).astype(np.int64)

    # Start cell: the one the ray is in just after its start; end cell: just before its end. This
    # matters only when a start or end lies exactly on a grid line.
    col_s = _clamp(_cell_after(us, su), cols_n - 1)
    col_e = _clamp(_cell_before(ue, su), cols_n - 1)
    row_s = _clamp(_cell_after(vs, sv), rows_n - 1)
    row_e = _clamp(_cell_before(ve, sv), rows_n - 1)
    # Degenerate (zero-length or rounding-reversed) spans collapse onto the start cell.
    col_e = np.where((col_e - col_s) * su < 0, col_s, col_e)
    row_e = np.where((row_e - row_s) * sv < 0, row_s, row_e)

    # 2. Rays -> the columns they cross. Column indices step by su; a cumulative sum of steps (with
    # a jump to the start column at each ray's first column) avoids a gather per column.
    n_cols = np.abs(col_e - col_s) + 1
    col_first = np.zeros(ray_ids.size + 1, dtype=np.int64)
    np.cumsum(n_cols, out=col_first[1:])
    starts, ends = col_first[:-1], col_first[1:] - 1
    su_col = np.repeat(su, n_cols)
    col = su_col.copy()
    col[starts] = col_s - np.concatenate(([0], col_e[:-1]))
    np.cumsum(col, out=col)

    # Row at the vertical grid line through which the ray enters each column: u = col moving +u,
    # u = col + 1 moving -u, i.e. v = a + col * slope with a per-ray offset a. (The value computed for
    # a ray's first column is replaced by its start row; vertical rays have a single column.)
    with np.errstate(divide="ignore", over="ignore"):
        slope = np.divide(dv, du, out=np.zeros_like(dv), where=su != 0)
    # Rays so steep that the slope overflows cross a single column; their line rows are never used.
    slope[~np.isfinite(slope)] = 0.0
    offset = v0 + (np.where(su < 0, 1.0, 0.0) - u0) * slope
    v_line = col * np.repeat(slope, n_cols) + np.repeat(offset, n_cols)
    np.maximum(v_line, -1.0, out=v_line)
    np.minimum(v_line, rows_n + 1.0, out=v_line)
    row_in = np.floor(v_line).astype(np.int64)
    np.maximum(row_in, np.repeat(np.minimum(row_s, row_e), n_cols), out=row_in)
    np.minimum(row_in, np.repeat(np.maximum(row_s, row_e), n_cols), out=row_in)
    row_in[starts] = row_s
    row_out = np.empty_like(row_in)
    row_out[:-1] = row_in[1:]
    row_out[ends] = row_e

    # 3. Columns -> the cells of their run of rows. Along a ray the flat index steps by sv * cols
    # inside a run, by su from one column's last cell to the next column's first (same row), and
    # jumps to the ray's start cell at its first cell.
    run = np.abs(row_out - row_in) + 1
    cell_first = np.zeros(col.size + 1, dtype=np.int64)
    np.cumsum(run, out=cell_first[1:])
    ray_cells = cell_first[ends + 1] - cell_first[starts]
    step = np.repeat(sv * cols_n, ray_cells)
    step[cell_first[:-1]] = su_col
    flat_s = row_s * cols_n + col_s
    flat_e = row_e * cols_n + col_e
    step[cell_first[starts]] = flat_s - np.concatenate(([0], flat_e[:-1]))
    cells = np.cumsum(step, out=step)

    counts = np.zeros(n_rays, dtype=np.int64)
    counts[ray_ids] = ray_cells
    np.cumsum(counts, out=offsets[1:])
    return Traversal(cells, offsets, end_inside, cols_n)


def entry_distance_m(
    spec: GridSpec,
    origin_xy_m: np.ndarray,
    directions_xy: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
) -> np.ndarray:
    """Distance along each ray at which it enters a cell it crosses (0 when it starts inside it).

    Slab method: the ray enters the cell's square when it has entered both its column and its row.

    Args:
        origin_xy_m: (2,) float common ray origin, world frame, metres.
        directions_xy: (n, 2) float unit direction of each ray, world frame.
        rows, cols: (n,) int the cell each ray crosses.
    Returns:
        (n,) float64 metres.
    """
    u0, v0 = to_cell_units(spec, origin_xy_m)
    dirs = np.asarray(directions_xy, dtype=np.float64)
    t = np.zeros(dirs.shape[0])
    for p0, d, idx in ((u0, dirs[:, 0], np.asarray(cols)), (v0, dirs[:, 1], np.asarray(rows))):
        near_line = idx + (d < 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_axis = np.where(d != 0, (near_line - p0) / d, -np.inf)
        np.maximum(t, t_axis, out=t)
    return t * spec.resolution_m


def _clamp(i: np.ndarray, hi: int) -> np.ndarray:
    """``i`` clamped to [0, hi] in place (np.clip without its wrapper's overhead)."""
    np.maximum(i, 0, out=i)
    np.minimum(i, hi, out=i)
    return i


def _cell_after(p: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Index of the cell containing the point just after ``p`` when moving in direction ``s``."""
    return np.where(s < 0, np.ceil(p) - 1, np.floor(p)).astype(np.int64)


def _cell_before(p: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Index of the cell containing the point just before ``p`` when moving in direction ``s``."""
    return np.where(s > 0, np.ceil(p) - 1, np.floor(p)).astype(np.int64)
