"""Where the robot's centre may go: the robot's map inflated by its radius (paper Sec. III-B).

The paper computes path distances between viewpoints with A* on the 2D map (III-B); a path is only
drivable if the robot's disc (``robot_radius_m``, the Pioneer 3-DX of Fig. 1) keeps clear of walls.
This module turns the robot's :class:`~planner.grid.OccupancyGrid` into a boolean *traversable* mask
for the robot's centre, which :mod:`planner.core.paths` searches.

Rule (exact): a cell is traversable iff it is FREE and the Euclidean distance from its centre to the
centre of every OCCUPIED and every UNKNOWN cell is strictly greater than ``robot_radius_m``. Cells
beyond the grid's edge count as UNKNOWN (the robot cannot confirm space it has no cells for).

Why unknown inflates like an obstacle: the robot only ever plans on its own map, and a wall the LIDAR
has not seen yet is, on that map, unknown. Inflating unknown cells guarantees that a planned path
never comes within the radius of such a wall; when the wall is later seen, it lies in cells that were
unknown, which the path already kept clear of. The cost is that frontier cells themselves (free,
next to unknown) are never traversable, so exploration targets are snapped to the nearest traversable
cell (:func:`snap_to_traversable`).

Half-cell caveat: distances are between cell centres (``scipy.ndimage.distance_transform_edt`` with
``sampling = resolution_m``). The robot's disc around a traversable cell centre therefore contains no
obstacle cell's centre, but it may clip an obstacle cell's square by up to ``resolution_m / sqrt(2)``
(a corner). That is the grid's own quantisation: the true wall lies somewhere inside its cell.

Fast exact mask: the rule compares the float clearance ``sqrt((a s)^2 + (b s)^2)`` (``s`` the
resolution, ``(a, b)`` the offset in cells to the nearest blocked cell) with the radius, so it depends
on the squared cell distance ``n = a^2 + b^2`` only, except where two offsets with the same ``n``
round to opposite sides of the radius. :func:`blocked_reach_cells2` finds the largest ``n`` that is
still too close (checking every offset of every ``n`` near the radius); the mask is then the free
cells that no blocked cell reaches within that disc, one ``cv2.dilate`` with a disc kernel (outside
the grid counts as blocked), which gives exactly the cells of the distance-transform rule, about ten
times faster. Where the rule does depend on the offset, or the disc is large, the distance transform
itself decides.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy import ndimage

from planner.grid import Cell, OccupancyGrid


def obstacle_distance_m(grid: OccupancyGrid) -> np.ndarray:
    """Distance from each cell centre to the nearest OCCUPIED or UNKNOWN cell centre.

    Cells outside the grid count as UNKNOWN, so the field is finite everywhere.

    Args:
        grid: the robot's map.
    Returns:
        (rows, cols) float64 metres; 0 on occupied and unknown cells.
    """
    blocked = grid.cells != Cell.FREE
    # A one-cell border of "unknown" around the grid: space the map has no cells for is not known free.
    padded = np.pad(blocked, 1, mode="constant", constant_values=True)
    dist = ndimage.distance_transform_edt(~padded, sampling=grid.spec.resolution_m)
    return np.asarray(dist[1:-1, 1:-1], dtype=np.float64)


def traversable_mask(grid: OccupancyGrid, robot_radius_m: float) -> np.ndarray:
    """Cells the robot's centre may occupy (see the module docstring for the exact rule).

    Args:
        grid: the robot's map (never the ground truth).
        robot_radius_m: the robot's radius, metres (``Params.robot_radius_m``), >= 0.
    Returns:
        (rows, cols) bool: FREE and farther than ``robot_radius_m`` (centre to centre) from every
        OCCUPIED and UNKNOWN cell and from the grid's edge.
    """
    if not (np.isfinite(robot_radius_m) and robot_radius_m >= 0):
        raise ValueError(f"robot_radius_m must be finite and >= 0, got {robot_radius_m}")
    free = grid.cells == Cell.FREE
    reach = blocked_reach_cells2(grid.spec.resolution_m, robot_radius_m)
    if reach is None or reach > MAX_DISC_CELLS2:
        clearance = obstacle_distance_m(grid)
        return free & (clearance > robot_radius_m)
    if reach < 0:
        return free
    near_blocked = cv2.dilate(
        (~free).view(np.uint8),
        disc_kernel(reach),
        borderType=cv2.BORDER_CONSTANT,
        borderValue=1,
    )
    return free & (near_blocked == 0)


#: Largest squared radius, cells^2, of the disc :func:`traversable_mask` dilates with; beyond it the
#: distance transform is cheaper than the dilation (whose cost grows with the disc's area).
MAX_DISC_CELLS2 = 15**2


def blocked_reach_cells2(resolution_m: float, robot_radius_m: float) -> int | None:
    """The largest squared cell distance at which a blocked cell still makes a free cell untraversable.

    A free cell whose nearest blocked cell is ``(a, b)`` cells away has ``obstacle_distance_m``
    ``sqrt((a s)^2 + (b s)^2)`` (scipy's expression, ``s = resolution_m``); it is traversable iff that
    exceeds ``robot_radius_m``. For squared distances ``n = a^2 + b^2`` away from ``(r / s)^2`` float
    rounding cannot decide, so only the ``n`` near it are evaluated, for every offset ``(a, b)``.

    Returns:
        ``N`` such that the cell is traversable iff ``n > N`` (``-1``: every free cell is), or None
        if for some ``n`` the offsets disagree (then the rule depends on which nearest cell the
        distance transform reports, and only the distance transform itself can apply it).
    """
    s = float(resolution_m)
    q = (float(robot_radius_m) / s) ** 2
    lo, hi = max(0, math.floor(q) - 2), math.ceil(q) + 2
    reach = lo - 1
    seen_clear = False
    for n in range(lo, hi + 1):
        clear = set()
        for a in range(math.isqrt(n) + 1):
            b = math.isqrt(n - a * a)
            if b * b == n - a * a:
                da, db = float(a) * s, float(b) * s
                clear.add(math.sqrt(da * da + db * db) > robot_radius_m)
        if len(clear) > 1:
            return None
        if clear == {False}:
            if seen_clear:
                return None  # not monotone in n (rounding cannot do that; refuse rather than guess)
            reach = n
        seen_clear |= clear == {True}
    return reach


def disc_kernel(radius_cells2: int) -> np.ndarray:
    """(2k + 1, 2k + 1) uint8 structuring element, 1 on the offsets ``a^2 + b^2 <= radius_cells2``
    (``k = isqrt(radius_cells2)``); a single 0 for a negative radius."""
    if radius_cells2 < 0:
        return np.zeros((1, 1), dtype=np.uint8)
    k = math.isqrt(radius_cells2)
    off = np.arange(-k, k + 1)
    return ((off[:, None] ** 2 + off[None, :] ** 2) <= radius_cells2).astype(np.uint8)


def snap_to_traversable(
    traversable: np.ndarray, rc: np.ndarray, max_distance_cells: float
) -> np.ndarray | None:
    """The traversable cell nearest to a (possibly fractional) cell position.

    Used for frontier centroids (which lie on or beyond the inflated frontier) and for junctions.
    Distance is Euclidean between ``rc`` and cell centres, in cells; ties go to the smaller
    ``(row, col)``. Pass any boolean mask (e.g. "traversable and reachable from the robot").

    Args:
        traversable: (rows, cols) bool mask of allowed cells.
        rc: (2,) float ``(row, col)``, fractional allowed (a centroid); may lie outside the grid.
        max_distance_cells: search radius in cells (inclusive), >= 0.
    Returns:
        (2,) int64 ``(row, col)`` of the nearest allowed cell, or None if none lies within the radius.
    """
    mask = np.asarray(traversable)
    if mask.ndim != 2 or mask.dtype != np.bool_:
        raise ValueError(
            f"traversable must be a 2-D bool array, got {mask.dtype} shape {mask.shape}"
        )
    point = np.asarray(rc, dtype=np.float64)
    if point.shape != (2,) or not np.all(np.isfinite(point)):
        raise ValueError(f"rc must be a finite (row, col) pair, got {rc!r}")
    if not (np.isfinite(max_distance_cells) and max_distance_cells >= 0):
        raise ValueError(f"max_distance_cells must be finite and >= 0, got {max_distance_cells}")
    rows, cols = mask.shape
    r0 = max(0, int(np.floor(point[0] - max_distance_cells)))
    r1 = min(rows, int(np.ceil(point[0] + max_distance_cells)) + 1)
    c0 = max(0, int(np.floor(point[1] - max_distance_cells)))
    c1 = min(cols, int(np.ceil(point[1] + max_distance_cells)) + 1)
    if r0 >= r1 or c0 >= c1:
        return None
    rr, cc = np.nonzero(mask[r0:r1, c0:c1])
    if rr.size == 0:
        return None
    rr = rr + r0
    cc = cc + c0
    d2 = (rr - point[0]) ** 2 + (cc - point[1]) ** 2
    # np.nonzero is row-major, so argmin's first minimum is the smallest (row, col) among ties.
    best = int(np.argmin(d2))
    if d2[best] > max_distance_cells**2 + 1e-9:
        return None
    return np.array([rr[best], cc[best]], dtype=np.int64)


def reachable_mask(traversable: np.ndarray, source_rc: np.ndarray) -> np.ndarray:
    """Traversable cells connected to ``source_rc`` (the robot's cell).

    The grid graph of :mod:`planner.core.paths` allows a diagonal step only when both orthogonal cells
    are traversable, so its connected components are exactly the 4-connected components of the mask.

    Args:
        traversable: (rows, cols) bool.
        source_rc: (2,) int ``(row, col)``; if it is not traversable nothing is reachable.
    Returns:
        (rows, cols) bool.
    """
    mask = np.asarray(traversable, dtype=bool)
    r, c = (int(v) for v in np.asarray(source_rc).reshape(2))
    if not (0 <= r < mask.shape[0] and 0 <= c < mask.shape[1]) or not mask[r, c]:
        return np.zeros(mask.shape, dtype=bool)
    labels, _ = ndimage.label(mask, structure=ndimage.generate_binary_structure(2, 1))
    return labels == labels[r, c]
