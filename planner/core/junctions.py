"""Junctions of a skeleton by template matching (paper Sec. II-C-1, Fig. 5).

The paper retrieves "the center of the room and the intersection of the corridors ... as junctions by a
template matching on the skeleton map". A junction is a skeleton pixel where three or more branches
meet. Here the templates are 3x3 binary patterns centred on a skeleton pixel:

* **The bank.** Every 3x3 neighbourhood whose set pixels form at least three separate runs going round
  the centre (three or more branches leave the centre pixel). Its single-pixel-arm members are the
  classic shapes and their rotations by 45 degrees: T (arms 90, 90 and 180 degrees apart; 8
  rotations), Y (arms 90, 135 and 135 degrees apart; 8 rotations), X (4 arms; 2 rotations). The other
  members are the same shapes with an arm two pixels wide (e.g. the pixel above and the one above
  right both set), which thinning leaves where a branch leaves diagonally. :func:`junction_templates`
  lists the bank.
* **A 2x2 block** of skeleton pixels is also a junction: thinning (:func:`planner.core.skeleton.thin`)
  only leaves such a block where four branches leave it diagonally, the star at the centre of a square
  room, which no 3x3 pattern centred on one of its pixels can see.

Matching is exact and vectorised: each pixel's 8-neighbour code (one byte) indexes a 256-entry table
that is True for the codes in the bank, which is the same as correlating with every template as a
hit-or-miss pattern.

Detections closer than ``merge_distance_px`` (single linkage) are one junction cluster, reported at the
member nearest the cluster's mean, so the junction is always on the skeleton.

What counts and what does not: branch points count (corridor crossings T/X, forks, a room's centre
star, where a door's branch meets a room's centre line). End points do not, and neither do skeleton
components without a branch point (a straight corridor, an L bend, a rectangular room whose corner
spurs were pruned, an isolated loop around a table); :mod:`planner.core.candidates` gives those a
candidate of their own.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from planner.core.skeleton import RING_OFFSETS, neighbour_code, neighbourhood_tables


@cache
def _junction_codes() -> np.ndarray:
    arms, _, _ = neighbourhood_tables()
    table = arms >= 3
    table.setflags(write=False)
    return table


def junction_templates() -> np.ndarray:
    """The template bank (module docstring).

    Returns:
        (T, 3, 3) uint8 patterns, 1 = skeleton pixel, 0 = background; the centre is always 1. Each
        template must match exactly (every cell is a hit or a miss).
    """
    codes = np.flatnonzero(_junction_codes())
    bank = np.zeros((codes.size, 3, 3), dtype=np.uint8)
    bank[:, 1, 1] = 1
    for bit, (dr, dc) in enumerate(RING_OFFSETS):
        bank[:, 1 + dr, 1 + dc] = (codes >> bit) & 1
    return bank


def junction_pixels(skeleton: np.ndarray) -> np.ndarray:
    """Skeleton pixels matching a junction template or lying in a 2x2 block of skeleton pixels.

    Args:
        skeleton: (rows, cols) bool, one pixel wide (e.g. from ``skeletonize_free_space``).
    Returns:
        (rows, cols) bool, a subset of ``skeleton``.
    """
    skeleton = _check_skeleton(skeleton)
    hits = skeleton & _junction_codes()[neighbour_code(skeleton)]
    block = skeleton[:-1, :-1] & skeleton[1:, :-1] & skeleton[:-1, 1:] & skeleton[1:, 1:]
    if block.any():
        in_block = np.zeros_like(skeleton)
        for dr in (0, 1):
            for dc in (0, 1):
                in_block[dr : dr + block.shape[0], dc : dc + block.shape[1]] |= block
        hits |= in_block
    return hits


def detect_junctions(skeleton: np.ndarray, merge_distance_px: float = 3.0) -> np.ndarray:
    """Junctions of a skeleton: template hits merged into clusters (module docstring).

    Args:
        skeleton: (rows, cols) bool, one pixel wide.
        merge_distance_px: detections at most this far apart (Euclidean, pixels; chained, single
            linkage) are one junction; 0 keeps every detection.
    Returns:
        (J, 2) int64 ``(row, col)`` of one skeleton pixel per junction, sorted by row then column.
    Raises:
        ValueError: ``skeleton`` not a 2-D bool array, or a negative or non-finite merge distance.
    """
    if not (np.isfinite(merge_distance_px) and merge_distance_px >= 0):
        raise ValueError(f"merge_distance_px must be finite and >= 0, got {merge_distance_px}")
    hits = np.argwhere(junction_pixels(skeleton)).astype(np.int64)
    if hits.shape[0] <= 1 or merge_distance_px == 0:
        return hits
    pairs = cKDTree(hits).query_pairs(merge_distance_px, output_type="ndarray")
    n = hits.shape[0]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    n_clusters, label = connected_components(graph, directed=False)
    size = np.bincount(label, minlength=n_clusters)
    mean = np.stack(
        [np.bincount(label, weights=hits[:, k], minlength=n_clusters) for k in (0, 1)], 1
    )
    mean /= size[:, None]
    # Per cluster, the member nearest the mean; ties go to the first member in (row, col) order.
    gap = np.sum((hits - mean[label]) ** 2, axis=1)
    order = np.lexsort((np.arange(n), gap, label))
    first = order[np.r_[True, label[order][1:] != label[order][:-1]]]
    out = hits[first]
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def _check_skeleton(skeleton: np.ndarray) -> np.ndarray:
    skeleton = np.asarray(skeleton)
    if skeleton.ndim != 2 or skeleton.dtype != np.bool_:
        raise ValueError(
            f"skeleton must be a 2-D bool array, got shape {skeleton.shape} dtype {skeleton.dtype}"
        )
    return skeleton
