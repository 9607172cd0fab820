"""The ground-truth occupancy grid: the world cut at the LIDAR's scan height (Sec. II-A, Fig. 3).

The paper's 2D map is what two 2D LIDARs see at one height. The simulator's ground truth is that same
cut taken from the world model itself: a cell is OCCUPIED when any solid box whose z-range contains the
scan height overlaps it, or when an imported plan's raster says solid there; every other cell is FREE
(there is no unknown in a ground truth: unknown cells of an imported map are solid, see
``planner.sim.ros_map``).

Rasterisation is conservative, because a wall that leaks in the ground truth lets the simulated LIDAR
and the robot pass through it:

- a box footprint marks every cell its area overlaps, even by a sliver (axis-aligned boxes by index
  ranges; rotated ones by an exact even-odd fill of cell centres plus every cell the outline crosses);
- an imported raster is resampled so that a target cell is solid when any source pixel overlapping it
  is solid (2D prefix sums make that one vectorised rectangle query per cell), so one-pixel walls
  survive any change of resolution;
- solid cells that touch only at a corner (a one-pixel wall drawn as a diagonal staircase) get a cell
  added between them, so neither a 4- nor an 8-connected path nor a stepping ray slips through.

The polygon helpers here (:func:`polygon_overlap_mask`, :func:`polygon_interior_mask`) are also what the
HouseExpo importer uses to keep its 0.1 m slit walls closed.
"""

from __future__ import annotations

import math

import numpy as np

from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.sim.world import Box, World

#: Tolerance, in cells, for a box edge that lies on a cell boundary: such an edge does not mark the
#: neighbouring cell (float round-off must not thicken every wall by a cell).
_EDGE_EPS_CELLS = 1e-6


def ground_truth_grid(world: World, resolution_m: float, scan_height_m: float) -> OccupancyGrid:
    """The world cut at ``scan_height_m``: FREE / OCCUPIED cells covering ``world.bounds_xy_m``.

    Args:
        world: the building.
        resolution_m: cell edge, metres (> 0).
        scan_height_m: height of the cut above the floor, metres (>= 0).
    Returns:
        An OccupancyGrid on ``GridSpec.covering(bounds, resolution_m)`` whose cells are only
        ``Cell.FREE`` or ``Cell.OCCUPIED``.
    """
    if not (math.isfinite(resolution_m) and resolution_m > 0):
        raise ValueError(f"resolution_m must be a positive number, got {resolution_m!r}")
    if not (math.isfinite(scan_height_m) and scan_height_m >= 0):
        raise ValueError(f"scan_height_m must be a non-negative number, got {scan_height_m!r}")
    x0, y0, x1, y1 = world.bounds_xy_m
    spec = GridSpec.covering((x0, y0), (x1, y1), resolution_m)
    solid = np.zeros(spec.shape, dtype=bool)
    if world.raster is not None:
        solid |= resample_solid_conservative(world.raster, spec)
    for box in world.boxes:
        if box.base_z_m <= scan_height_m <= box.top_z_m:
            mark_box_footprint(solid, spec, box)
    close_diagonal_gaps(solid)
    cells = np.where(solid, np.uint8(Cell.OCCUPIED), np.uint8(Cell.FREE)).astype(np.uint8)
    return OccupancyGrid(spec, cells)


def close_diagonal_gaps(solid: np.ndarray) -> None:
    """Make solid cells meet by an edge wherever they only meet at a corner (in place).

    A one-pixel wall drawn as a diagonal staircase leaves 2x2 windows with solid cells on one diagonal
    and free cells on the other; an 8-connected path or a stepping ray slips through there. Each such
    window gets one more solid cell, repeated until none is left (cells are only ever added, so this
    ends; one or two passes in practice).

    Args:
        solid: (rows, cols) bool, modified in place.
    """
    while True:
        a, b = solid[:-1, :-1], solid[:-1, 1:]
        c, d = solid[1:, :-1], solid[1:, 1:]
        main_diag = a & d & ~b & ~c
        anti_diag = b & c & ~a & ~d
        if not (main_diag.any() or anti_diag.any()):
            return
        # Fill the window's lower-right free cell for one pattern, lower-left for the other.
        rr, cc = np.nonzero(main_diag)
        solid[rr, cc + 1] = True
        rr, cc = np.nonzero(anti_diag)
        solid[rr, cc] = True


def footprint_corners_xy(box: Box) -> np.ndarray:
    """(4, 2) float64 corners (x, y) of a box's footprint in the world frame, metres, counter-clockwise."""
    half_l, half_w = box.size_xyz_m[0] / 2.0, box.size_xyz_m[1] / 2.0
    local = np.array([[-half_l, -half_w], [half_l, -half_w], [half_l, half_w], [-half_l, half_w]])
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(box.center_xy_m, dtype=np.float64)


def mark_box_footprint(solid: np.ndarray, spec: GridSpec, box: Box) -> None:
    """Set ``solid`` (rows, cols) bool to True on every cell the box's footprint overlaps (in place)."""
    quarter_turns = box.yaw_rad / (math.pi / 2.0)
    if abs(quarter_turns - round(quarter_turns)) < 1e-9:
        # Axis-aligned (yaw a multiple of 90 deg): exact index ranges, no polygon work.
        length, width = box.size_xyz_m[0], box.size_xyz_m[1]
        if round(quarter_turns) % 2:
            length, width = width, length
        cx, cy = box.center_xy_m
        r0, r1, c0, c1 = _overlap_index_range(
            spec, cx - length / 2.0, cy - width / 2.0, cx + length / 2.0, cy + width / 2.0
        )
        if r0 < r1 and c0 < c1:
            solid[r0:r1, c0:c1] = True
        return
    corners = footprint_corners_xy(box)
    r0, r1, c0, c1 = _overlap_index_range(spec, *corners.min(axis=0), *corners.max(axis=0))
    if r0 >= r1 or c0 >= c1:
        return
    window = _window_spec(spec, r0, r1, c0, c1)
    solid[r0:r1, c0:c1] |= polygon_overlap_mask(window, corners)


def polygon_overlap_mask(spec: GridSpec, polygon_xy_m: np.ndarray) -> np.ndarray:
    """Cells whose area overlaps a simple polygon's interior (conservative cover).

    Args:
        spec: the grid.
        polygon_xy_m: (N, 2) vertices (x, y) in the world frame, metres, N >= 3, either orientation.
    Returns:
        (rows, cols) bool: True where the cell's open square meets the polygon's interior.
    """
    centres_in, crossed = _centres_inside_and_crossed(spec, polygon_xy_m)
    return centres_in | crossed


def polygon_interior_mask(spec: GridSpec, polygon_xy_m: np.ndarray) -> np.ndarray:
    """Cells lying entirely inside a simple polygon (no part of the outline passes through them).

    Args:
        spec: the grid.
        polygon_xy_m: (N, 2) vertices (x, y) in the world frame, metres, N >= 3.
    Returns:
        (rows, cols) bool. A slit of any positive width traced into the outline leaves every cell it
        touches False, so a 4- or 8-connected path of True cells never crosses it.
    """
    centres_in, crossed = _centres_inside_and_crossed(spec, polygon_xy_m)
    return centres_in & ~crossed


def resample_solid_conservative(raster: OccupancyGrid, spec: GridSpec) -> np.ndarray:
    """Solid (non-FREE) cells of ``raster`` resampled onto ``spec``, conservatively.

    A target cell is solid when any source pixel overlapping it (by positive area) is solid, or when part
    of it lies outside the raster (nothing is known to be free there).

    Args:
        raster: source grid; OCCUPIED and UNKNOWN both count as solid.
        spec: target grid.
    Returns:
        (spec.rows, spec.cols) bool.
    """
    src = raster.spec
    solid = raster.cells != Cell.FREE
    if src == spec:
        return solid.copy()
    prefix = np.zeros((src.rows + 1, src.cols + 1), dtype=np.int64)
    prefix[1:, 1:] = np.cumsum(np.cumsum(solid, axis=0, dtype=np.int64), axis=1)
    r_lo, r_hi, r_out = _source_ranges(
        src.origin_y_m, src.resolution_m, src.rows, spec.origin_y_m, spec.resolution_m, spec.rows
    )
    c_lo, c_hi, c_out = _source_ranges(
        src.origin_x_m, src.resolution_m, src.cols, spec.origin_x_m, spec.resolution_m, spec.cols
    )
    counts = (
        prefix[r_hi[:, None], c_hi[None, :]]
        - prefix[r_lo[:, None], c_hi[None, :]]
        - prefix[r_hi[:, None], c_lo[None, :]]
        + prefix[r_lo[:, None], c_lo[None, :]]
    )
    return (counts > 0) | r_out[:, None] | c_out[None, :]


def _source_ranges(
    src_origin_m: float,
    src_res_m: float,
    src_n: int,
    dst_origin_m: float,
    dst_res_m: float,
    dst_n: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per target index along one axis: [lo, hi) source indices it overlaps, and whether it sticks out."""
    edges = dst_origin_m + np.arange(dst_n + 1, dtype=np.float64) * dst_res_m
    u = (edges - src_origin_m) / src_res_m
    lo_raw = np.floor(u[:-1] + _EDGE_EPS_CELLS).astype(np.int64)
    hi_raw = np.ceil(u[1:] - _EDGE_EPS_CELLS).astype(np.int64)
    outside = (lo_raw < 0) | (hi_raw > src_n)
    lo = np.clip(lo_raw, 0, src_n)
    hi = np.clip(hi_raw, 0, src_n)
    return lo, np.maximum(hi, lo), outside


def _overlap_index_range(
    spec: GridSpec, x_min: float, y_min: float, x_max: float, y_max: float
) -> tuple[int, int, int, int]:
    """[r0, r1) x [c0, c1) of the cells a rectangle overlaps by positive area, clipped to the grid."""
    u0 = (x_min - spec.origin_x_m) / spec.resolution_m
    u1 = (x_max - spec.origin_x_m) / spec.resolution_m
    v0 = (y_min - spec.origin_y_m) / spec.resolution_m
    v1 = (y_max - spec.origin_y_m) / spec.resolution_m
    c0 = max(0, math.floor(u0 + _EDGE_EPS_CELLS))
    c1 = min(spec.cols, math.ceil(u1 - _EDGE_EPS_CELLS))
    r0 = max(0, math.floor(v0 + _EDGE_EPS_CELLS))
    r1 = min(spec.rows, math.ceil(v1 - _EDGE_EPS_CELLS))
    return r0, r1, c0, c1


def _window_spec(spec: GridSpec, r0: int, r1: int, c0: int, c1: int) -> GridSpec:
    return GridSpec(
        spec.resolution_m,
        spec.origin_x_m + c0 * spec.resolution_m,
        spec.origin_y_m + r0 * spec.resolution_m,
        r1 - r0,
        c1 - c0,
    )


def _centres_inside_and_crossed(
    spec: GridSpec, polygon_xy_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(cell centre inside the polygon by even-odd, outline passes through the cell's open square)."""
    poly = np.asarray(polygon_xy_m, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
        raise ValueError(f"polygon_xy_m must be (N>=3, 2), got shape {poly.shape}")
    if not np.all(np.isfinite(poly)):
        raise ValueError("polygon_xy_m has non-finite coordinates")
    # Cell coordinates: cell (r, c) is the unit square [c, c+1) x [r, r+1).
    u = (poly[:, 0] - spec.origin_x_m) / spec.resolution_m
    v = (poly[:, 1] - spec.origin_y_m) / spec.resolution_m
    u_next, v_next = np.roll(u, -1), np.roll(v, -1)
    return _scanline_fill(spec, u, v, u_next, v_next), _crossed_cells(spec, u, v, u_next, v_next)


def _scanline_fill(
    spec: GridSpec, u0: np.ndarray, v0: np.ndarray, u1: np.ndarray, v1: np.ndarray
) -> np.ndarray:
    """(rows, cols) bool: cell centres inside the polygon by the even-odd rule (one pass per row)."""
    rows, cols = spec.rows, spec.cols
    yc = np.arange(rows, dtype=np.float64) + 0.5
    # Edge e crosses the centre line of row r when exactly one endpoint lies above it (half-open rule,
    # so a vertex on the line is counted once).
    above0 = v0[None, :] > yc[:, None]
    above1 = v1[None, :] > yc[:, None]
    crosses = above0 != above1
    rr, ee = np.nonzero(crosses)
    if rr.size == 0:
        return np.zeros((rows, cols), dtype=bool)
    t = (yc[rr] - v0[ee]) / (v1[ee] - v0[ee])
    x = u0[ee] + t * (u1[ee] - u0[ee])
    # Each crossing flips inside/outside for every centre (c + 0.5) to its right.
    first_col = np.clip(np.ceil(x - 0.5), 0, cols).astype(np.int64)
    flips = np.zeros((rows, cols + 1), dtype=np.int64)
    np.add.at(flips, (rr, first_col), 1)
    return (np.cumsum(flips[:, :cols], axis=1) % 2).astype(bool)


def _crossed_cells(
    spec: GridSpec, u0: np.ndarray, v0: np.ndarray, u1: np.ndarray, v1: np.ndarray
) -> np.ndarray:
    """(rows, cols) bool: cells whose open square an outline segment passes through.

    Each segment is split at every grid line it crosses; the midpoint of each piece lies inside exactly
    one open cell (or on a grid line, when the piece runs along one, which touches no open square).
    """
    rows, cols = spec.rows, spec.cols
    out = np.zeros((rows, cols), dtype=bool)
    for a_u, a_v, b_u, b_v in zip(u0, v0, u1, v1, strict=True):
        du, dv = b_u - a_u, b_v - a_v
        ts = [np.array([0.0, 1.0])]
        if du != 0.0:
            ks = np.arange(
                math.ceil(min(a_u, b_u)), math.floor(max(a_u, b_u)) + 1, dtype=np.float64
            )
            ts.append((ks - a_u) / du)
        if dv != 0.0:
            ks = np.arange(
                math.ceil(min(a_v, b_v)), math.floor(max(a_v, b_v)) + 1, dtype=np.float64
            )
            ts.append((ks - a_v) / dv)
        t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
        if t.size < 2:
            continue
        tm = 0.5 * (t[:-1] + t[1:])
        tm = tm[(t[1:] - t[:-1]) > 1e-12]
        mu, mv = a_u + tm * du, a_v + tm * dv
        on_line = (np.abs(mu - np.round(mu)) < 1e-9) | (np.abs(mv - np.round(mv)) < 1e-9)
        c = np.floor(mu[~on_line]).astype(np.int64)
        r = np.floor(mv[~on_line]).astype(np.int64)
        keep = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        out[r[keep], c[keep]] = True
    return out
