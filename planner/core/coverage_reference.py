"""The straightforward coverage of a viewpoint (Sec. II-C-2): the definition that the fast model must match.

For every informative cell, apply the visibility rule of :mod:`planner.core.coverage` literally, one
cell at a time: range and field of view with the same float64 expressions, incidence with the same
float32 expression, and line of sight by listing the cells of the segment's *closed supercover* (every
cell whose closed square the segment between the two centres touches, corners included) and requiring
each to be FREE. The fast model decides line of sight differently (angular bounds, then an integer
segment-square test against blockers), so agreement between the two is a real check.

The supercover is walked along the major axis: after mirroring so the target offset ``(X, Y)`` has
``0 <= Y <= X``, column ``c`` (``0 <= c <= X``) holds the part of the segment with ``x`` in
``[max(0, c - 1/2), min(X, c + 1/2)]``, whose ``y`` runs from ``Y*x_lo/X`` to ``Y*x_hi/X``; the rows whose
closed interval ``[m - 1/2, m + 1/2]`` meets that range are ``ceil(y_lo - 1/2) .. floor(y_hi + 1/2)``,
computed with integer floor division, so the listing is exact.

This is a per-cell Python loop (about a second per viewpoint on a 400 x 400 map): it is the truth for tests and the
yardstick in ``planner.bench.coverage``, never used by the planner.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from planner.core.coverage import (
    FOV_TOLERANCE_CELLS,
    RANGE_TOLERANCE_M,
    SensorModel,
    viewpoint_cell,
)
from planner.core.informative import InformativeRegion
from planner.grid import OccupancyGrid


def supercover_offsets(dx: int, dy: int) -> Iterator[tuple[int, int]]:
    """Cells (dx', dy') whose closed square meets the segment from (0, 0) to (dx, dy), cell centres.

    Yields integer cell offsets (x along columns, y along rows) from the start cell to the end cell,
    both included; a generator, so a blocked line of sight stops at its first blocker.
    """
    swap = abs(dy) > abs(dx)
    X, Y = (abs(dy), abs(dx)) if swap else (abs(dx), abs(dy))
    sx = -1 if (dy if swap else dx) < 0 else 1
    sy = -1 if (dx if swap else dy) < 0 else 1
    if X == 0:
        yield (0, 0)
        return
    for c in range(X + 1):
        # y at x = c - 1/2 and x = c + 1/2 (clipped to the segment), as fractions over 2X.
        lo_num = 0 if c == 0 else Y * (2 * c - 1)
        hi_num = 2 * X * Y if c == X else Y * (2 * c + 1)
        # m >= y_lo - 1/2 = (lo_num - X) / (2X); m <= y_hi + 1/2 = (hi_num + X) / (2X).
        m_lo = -((X - lo_num) // (2 * X))
        m_hi = (hi_num + X) // (2 * X)
        for m in range(m_lo, m_hi + 1):
            a, b = c * sx, m * sy
            yield (b, a) if swap else (a, b)


def reference_covered(
    grid: OccupancyGrid, region: InformativeRegion, sensor: SensorModel, viewpoint_xy_m: np.ndarray
) -> np.ndarray:
    """Informative cells the viewpoint (2,) (x, y) m sees, by tracing every candidate's supercover.

    Returns:
        (K,) int64 sorted flat indices ``row * cols + col``, exactly as
        :meth:`planner.core.coverage.CoverageModel.covered`.
    """
    cell = viewpoint_cell(grid, viewpoint_xy_m)
    if cell is None:
        return np.zeros(0, dtype=np.int64)
    vr, vc = cell
    res = grid.spec.resolution_m
    cols = grid.spec.cols
    free = grid.free
    free_rows = free.tolist()  # plain lists: per-cell lookups in a Python loop
    pans = sensor.pan_directions_xy()
    cos_half_fov = sensor.cos_half_fov
    cos_max_inc = np.float32(sensor.cos_max_incidence)
    out: list[int] = []
    for r, c in zip(*np.nonzero(region.mask & free), strict=True):
        dx, dy = int(c) - vc, int(r) - vr
        d2 = dx * dx + dy * dy
        if d2 == 0:
            continue
        d = math.sqrt(float(d2))
        if not (
            sensor.min_range_m - RANGE_TOLERANCE_M
            <= res * d
            <= sensor.max_range_m + RANGE_TOLERANCE_M
        ):
            continue
        if not any(
            dx * float(ux) + dy * float(uy) >= cos_half_fov * d - FOV_TOLERANCE_CELLS
            for ux, uy in pans
        ):
            continue
        # float32, as the rule says (the normals' own precision).
        nx, ny = (np.float32(v) for v in region.normals_xy[r, c])
        if not (nx * np.float32(-dx) + ny * np.float32(-dy) >= cos_max_inc * np.float32(d)):
            continue
        if all(free_rows[vr + oy][vc + ox] for ox, oy in supercover_offsets(dx, dy)):
            out.append(int(r) * cols + int(c))
    return np.array(sorted(out), dtype=np.int64)
