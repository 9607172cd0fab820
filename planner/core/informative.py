"""The informative region of the robot's map and its surface normals (Sasongko and Miura, Sec. II-B).

The paper follows Okada and Miura: useful small objects (books, phones) lie on desks and shelves, which
stand along the room boundary, so the *informative region* is the free space within a fixed distance of
the room boundary (Fig. 4). Here:

* **Room boundary** = the OCCUPIED cells of the robot's map. UNKNOWN cells are *not* boundary: the edge
  of the known map is a frontier, not a wall, and a band along it would send the camera to look at
  nothing. Once the LIDAR has seen the wall behind a frontier, that wall becomes boundary and its band
  appears.
* **Informative cells** = FREE cells whose centre lies within ``informative_distance_m`` (Params default
  1.0 m) of the centre of the nearest boundary cell, minus the cells the caller marks as already
  observed (Sec. III-B: only unobserved informative regions take part in later planning).
* **Distance and normal** come from one exact Euclidean distance transform
  (``scipy.ndimage.distance_transform_edt`` with ``return_indices=True``). The normal of a cell is the
  unit vector from the centre of its nearest boundary cell to its own centre. Wherever the distance
  field is differentiable this *is* its gradient, computed exactly instead of by finite differences of
  a smoothed field, so a cell next to a straight south wall gets exactly ``(0, +1)``; on the medial
  axis, where the gradient is undefined, it picks one of the equally near boundary cells (scipy's
  tie-break). Smoothing would blur normals across the corners of thin walls and furniture, which is
  exactly where the incidence test (Sec. II-C-2) needs them sharp.

Where only the cells are needed (the coverage measure of every mission step),
:func:`informative_mask` gives exactly ``informative_region(...).mask`` without the normals: the band
test compares ``sqrt(n)`` with the band width for the exact squared cell distance ``n`` to the
nearest occupied cell, whichever cell that is, so it is one ``cv2.dilate`` of the occupied cells by
the disc of the largest ``n`` that passes (several times faster than the distance transform with its
nearest-cell indices). :func:`without_observed` removes observed cells from a region, the same as
passing ``observed`` to :func:`informative_region`, so one region serves several observed masks.

The region is the target set of the viewpoint coverage model (``planner.core.coverage``) and of the
GHEC set cover (Sec. II-C-3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from planner.grid import OccupancyGrid

#: Distances are compared with a tolerance of this fraction of a cell so that a band edge that falls
#: exactly on a cell centre (e.g. 1.0 m = 20 cells of 0.05 m) is not lost to rounding.
_DISTANCE_TOLERANCE_CELLS = 1e-6


@dataclass(frozen=True)
class InformativeRegion:
    """The informative region on the grid of the map it was computed from.

    Attributes:
        mask: (rows, cols) bool, True on FREE cells within ``informative_distance_m`` of the room
            boundary (OCCUPIED cells) that are not yet observed.
        normals_xy: (rows, cols, 2) float32 unit vectors (x, y) in the world frame, pointing from the
            nearest boundary cell into free space; zero outside ``mask``.
        boundary_distance_m: (rows, cols) float32 distance, metres, from each cell centre to the centre
            of the nearest boundary cell (0 on boundary cells, +inf everywhere if the map has no
            occupied cell). Defined on every cell, not only the mask.
    """

    mask: np.ndarray
    normals_xy: np.ndarray
    boundary_distance_m: np.ndarray

    @property
    def cell_count(self) -> int:
        """Number of informative cells."""
        return int(np.count_nonzero(self.mask))


def informative_region(
    grid: OccupancyGrid, informative_distance_m: float, observed: np.ndarray | None = None
) -> InformativeRegion:
    """The informative region of ``grid`` (Sec. II-B): free cells near the room boundary, with normals.

    Args:
        grid: the robot's map; OCCUPIED cells are the room boundary, UNKNOWN cells are not.
        informative_distance_m: band width, metres (Params.informative_distance_m); a free cell is
            informative if its centre is at most this far from the centre of an occupied cell.
        observed: optional (rows, cols) bool, True on cells already observed by the camera; they are
            removed from the mask (and their normals zeroed).
    Returns:
        The :class:`InformativeRegion` on ``grid.spec``.
    Raises:
        ValueError: non-positive or non-finite distance, or ``observed`` of the wrong shape or dtype.
    """
    observed = _check_arguments(grid, informative_distance_m, observed)
    shape = grid.spec.shape
    res = grid.spec.resolution_m
    boundary = grid.occupied
    normals = np.zeros((*shape, 2), dtype=np.float32)
    if not boundary.any():
        # No wall seen yet: nothing is near a boundary (scipy would return garbage distances here).
        distance_m = np.full(shape, np.inf, dtype=np.float32)
        return InformativeRegion(np.zeros(shape, dtype=bool), normals, distance_m)

    # Distance in cells (sampling 1) so the nearest-cell vector below is in exact integer cell units.
    distance_cells, nearest = ndimage.distance_transform_edt(~boundary, return_indices=True)
    mask = grid.free & (distance_cells <= informative_distance_m / res + _DISTANCE_TOLERANCE_CELLS)
    if observed is not None:
        mask &= ~observed

    rows, cols = np.nonzero(mask)
    # Row grows with +y and col with +x (planner.grid), so (dcol, drow) is the (x, y) direction.
    d_xy = np.stack([cols - nearest[1][rows, cols], rows - nearest[0][rows, cols]], axis=-1).astype(
        np.float64
    )
    # Informative cells are free, hence never their own nearest boundary cell: the norm is >= 1 cell.
    normals[rows, cols] = (d_xy / np.linalg.norm(d_xy, axis=1, keepdims=True)).astype(np.float32)
    return InformativeRegion(mask, normals, (distance_cells * res).astype(np.float32))


#: Largest band, cells, that :func:`informative_mask` dilates with; a wider disc costs more than the
#: distance transform (the dilation's cost grows with the disc's area).
_MAX_DISC_CELLS = 40


def informative_mask(
    grid: OccupancyGrid, informative_distance_m: float, observed: np.ndarray | None = None
) -> np.ndarray:
    """Exactly ``informative_region(grid, informative_distance_m, observed).mask``, faster.

    Args and Raises: as :func:`informative_region`.
    Returns:
        (rows, cols) bool, True on FREE cells within the band of an OCCUPIED cell, not observed.
    """
    observed = _check_arguments(grid, informative_distance_m, observed)
    # informative_region keeps a cell iff sqrt(n) <= limit (float64; n is exact, so sqrt(n) is the
    # correctly rounded distance whichever nearest cell the transform picks): find the largest such n.
    limit = informative_distance_m / grid.spec.resolution_m + _DISTANCE_TOLERANCE_CELLS
    if limit > _MAX_DISC_CELLS:
        return informative_region(grid, informative_distance_m, observed).mask
    reach = math.floor(limit) ** 2
    while math.sqrt(reach + 1) <= limit:
        reach += 1
    while reach >= 0 and math.sqrt(reach) > limit:
        reach -= 1
    k = math.isqrt(reach)
    off = np.arange(-k, k + 1)
    disc = ((off[:, None] ** 2 + off[None, :] ** 2) <= reach).astype(np.uint8)
    near = cv2.dilate(
        grid.occupied.view(np.uint8), disc, borderType=cv2.BORDER_CONSTANT, borderValue=0
    )
    mask = grid.free & (near != 0)
    if observed is not None:
        mask &= ~observed
    return mask


def without_observed(region: InformativeRegion, observed: np.ndarray) -> InformativeRegion:
    """``region`` minus the ``observed`` cells: exactly what :func:`informative_region` returns when
    given ``observed`` on the same grid (mask cleared and normals zeroed there, distances kept).

    Args:
        region: a region computed without (or with fewer) observed cells.
        observed: (rows, cols) bool, True on cells already observed.
    """
    observed = np.asarray(observed)
    if observed.shape != region.mask.shape or observed.dtype != np.bool_:
        raise ValueError(
            f"observed must be a bool array of shape {region.mask.shape}, got {observed.dtype} {observed.shape}"
        )
    mask = region.mask & ~observed
    normals = np.where(mask[..., None], region.normals_xy, np.float32(0.0))
    return InformativeRegion(mask, normals, region.boundary_distance_m)


def _check_arguments(
    grid: OccupancyGrid, informative_distance_m: float, observed: np.ndarray | None
) -> np.ndarray | None:
    if not (np.isfinite(informative_distance_m) and informative_distance_m > 0):
        raise ValueError(
            f"informative_distance_m must be positive and finite, got {informative_distance_m}"
        )
    if observed is None:
        return None
    shape = grid.spec.shape
    observed = np.asarray(observed)
    if observed.shape != shape:
        raise ValueError(f"observed has shape {observed.shape}, expected the grid's {shape}")
    if observed.dtype != np.bool_:
        raise ValueError(f"observed must be a bool array, got dtype {observed.dtype}")
    return observed
