"""Skeleton of the free space: distance transform, Laplacian ridges, thinning (paper Sec. II-C-1, Fig. 5).

The paper builds its skeleton map "by applying a distance transform and a laplacian filter on the 2D
map" and finds viewpoint candidates at its junctions (:mod:`planner.core.junctions`). Here:

1. **Distance transform.** Exact Euclidean distance, in pixels, from every free pixel to the nearest
   non-free pixel (``cv2.distanceTransform``, ``DIST_MASK_PRECISE``). Pixels beyond the array's edge
   count as non-free: the skeleton is that of the known free space.
2. **Laplacian ridges.** The distance field rises with slope 1 away from walls and folds along the
   medial axis, where its 4-neighbour Laplacian is strongly negative (-2 on a one-pixel crease, -1 on
   each pixel of a two-pixel plateau) while it is about 0 on the slopes and positive near convex
   obstacle corners. Pixels with ``laplacian <= -ridge_threshold`` and clearance
   ``>= min_ridge_clearance_px`` are *ridge* pixels. Ridges alone are not a skeleton: they are one to
   two pixels wide and have gaps where the fold is shallow (e.g. where a corridor enters a crossing).
3. **Anchored homotopic thinning.** The free space is thinned by parallel directional passes that
   delete only *simple* pixels (whose removal changes neither the 8-connected components of the set
   nor the 4-connected components of its complement), never ridge pixels. What remains is the ridges
   plus the thinnest paths that keep them connected exactly as the free space is connected: one
   skeleton component per free component that has a ridge, one loop per obstacle inside it. So the
   skeleton stays connected through corridors and crossings even where the ridge has gaps. A final
   pass without anchors (end points kept) thins the ridge bands to one pixel.
4. **Spur pruning (one pass).** A *spur* is a skeleton branch from an end point to a branch point.
   It is removed when it is shorter (in pixels) than ``max(min_spur_length_px, spur_clearance_ratio
   * clearance at its branch point)``: such a branch runs into a convex corner of the free space (the
   outer corner of an L bend, the two corners of a dead end) or to a bump in a wall, and lies
   almost entirely inside the largest free disc at the branch point, so it carries no topology. A
   branch point whose every branch is a spur keeps them all: that is the star at the centre of a
   square room, which the paper wants as a candidate. Pruning is not repeated, because a second pass
   would eat the branches that the first pass shortened (e.g. a room's centre line).

Obstacle specks (components of non-free pixels not touching the edge, at most ``max_hole_area_px``
pixels) are filled before step 1 so that one mis-classified cell does not put a loop in a room.
"""

from __future__ import annotations

from functools import cache

import cv2
import numpy as np
from scipy import ndimage

#: The 8-neighbourhood in ring order: bit i of a neighbour code is the pixel at offset RING_OFFSETS[i]
#: (d_row, d_col) from the centre. The ring goes round the centre, so consecutive entries are adjacent.
RING_OFFSETS: tuple[tuple[int, int], ...] = (
    (-1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
)

#: Ring bits of the four 4-neighbours, in the order of the thinning passes: row-1, row+1, col-1, col+1.
_BORDER_BITS = (0, 4, 6, 2)

_EIGHT = np.ones((3, 3), dtype=bool)


def neighbour_code(mask: np.ndarray) -> np.ndarray:
    """8-neighbour codes of every pixel (pixels beyond the edge count as False).

    Args:
        mask: (rows, cols) bool.
    Returns:
        (rows, cols) uint8; bit i is set where the neighbour at ``RING_OFFSETS[i]`` is True.
    """
    padded = np.pad(mask, 1).astype(np.uint8)
    rows, cols = mask.shape
    code = np.zeros((rows, cols), dtype=np.uint8)
    for bit, (dr, dc) in enumerate(RING_OFFSETS):
        code |= padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols] << np.uint8(bit)
    return code


def _ring(code: int) -> list[bool]:
    return [bool(code >> i & 1) for i in range(8)]


def _count_arms(code: int) -> int:
    """Runs of set pixels going round the ring (the crossing number): the branches leaving a pixel."""
    ring = _ring(code)
    if all(ring):
        return 1
    return sum(1 for i in range(8) if ring[i] and not ring[i - 1])


def _is_simple(code: int) -> bool:
    """Whether a set centre pixel with this neighbourhood can be removed without changing topology.

    Foreground 8-connected, background 4-connected: the set neighbours form exactly one 8-connected
    group and the unset neighbours exactly one 4-connected group touching a 4-neighbour of the centre.
    """
    patch = np.zeros((3, 3), dtype=bool)
    for bit, (dr, dc) in enumerate(RING_OFFSETS):
        patch[1 + dr, 1 + dc] = bool(code >> bit & 1)
    _, n_fg = ndimage.label(patch, structure=_EIGHT)
    background = ~patch
    background[1, 1] = False
    labels, _ = ndimage.label(background)
    touching = {labels[0, 1], labels[2, 1], labels[1, 0], labels[1, 2]} - {0}
    return n_fg == 1 and len(touching) == 1


@cache
def neighbourhood_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lookup tables over the 256 neighbour codes (read-only).

    Returns:
        ``(arms, simple, count)``: (256,) uint8 number of branches (runs round the ring), (256,) bool
        whether a set centre is a simple pixel, (256,) uint8 number of set neighbours.
    """
    arms = np.array([_count_arms(c) for c in range(256)], dtype=np.uint8)
    simple = np.array([_is_simple(c) for c in range(256)], dtype=bool)
    count = np.array([bin(c).count("1") for c in range(256)], dtype=np.uint8)
    for table in (arms, simple, count):
        table.setflags(write=False)
    return arms, simple, count


def thin(
    mask: np.ndarray, anchors: np.ndarray | None = None, keep_end_points: bool = True
) -> np.ndarray:
    """Topology-preserving parallel thinning.

    Each cycle runs four passes (border pixels open towards row-1, row+1, col-1, col+1); a pass deletes,
    all at once, the pixels of its border that are simple, not anchors and, if ``keep_end_points``, not
    end points (exactly one neighbour). Deleting simple pixels of one border direction in parallel
    preserves topology (Rosenfeld's directional scheme); the one exception, a component made only of
    deletable pixels vanishing, can happen only when ``keep_end_points`` is False and the component has
    no anchor. Cycles repeat until nothing changes.

    Args:
        mask: (rows, cols) bool set to thin.
        anchors: optional (rows, cols) bool pixels that are never deleted.
        keep_end_points: keep pixels with exactly one neighbour (a skeleton's line ends).
    Returns:
        (rows, cols) bool, a subset of ``mask``.
    """
    _, simple, count = neighbourhood_tables()
    mask = np.asarray(mask, dtype=bool)
    rows, cols = mask.shape
    width = cols + 2
    # Flat copy with a one-pixel False border, so every pixel's 8 neighbours are at fixed flat offsets.
    fg = np.pad(mask, 1).astype(np.uint8).ravel()
    keep = np.zeros(fg.size, dtype=bool)
    if anchors is not None:
        keep = np.pad(np.asarray(anchors, dtype=bool), 1).ravel()
    offsets = np.array([dr * width + dc for dr, dc in RING_OFFSETS], dtype=np.int64)
    deletable_code = simple & (count >= 2) if keep_end_points else simple

    # Only border pixels can go, and a pixel's deletability changes only when a neighbour goes: each
    # pass tests the current candidates, and a cycle's deletions make their neighbours the next
    # candidates. Work is proportional to the boundary, not the image.
    interior = mask.copy()
    interior[1:, :] &= mask[:-1, :]
    interior[:-1, :] &= mask[1:, :]
    interior[:, 1:] &= mask[:, :-1]
    interior[:, :-1] &= mask[:, 1:]
    rr, cc = np.nonzero(mask & ~interior)
    candidates = (rr + 1) * width + (cc + 1)
    slot = np.zeros(
        fg.size, dtype=np.int64
    )  # scratch for de-duplicating index lists without sorting
    while candidates.size:
        deleted_in_cycle = []
        for bit in _BORDER_BITS:
            code = np.zeros(candidates.size, dtype=np.uint8)
            for k in range(8):
                code |= fg[candidates + offsets[k]] << np.uint8(k)
            delete = (
                (fg[candidates] == 1)
                & ~keep[candidates]
                & (code & np.uint8(1 << bit) == 0)
                & deletable_code[code]
            )
            if not delete.any():
                continue
            gone = candidates[delete]
            fg[gone] = 0
            deleted_in_cycle.append(gone)
            around = (gone[:, None] + offsets[None, :]).ravel()
            candidates = _unique(
                np.concatenate([candidates[~delete], around[fg[around] == 1]]), slot
            )
        if not deleted_in_cycle:
            break
        gone = np.concatenate(deleted_in_cycle)
        around = (gone[:, None] + offsets[None, :]).ravel()
        candidates = _unique(around[fg[around] == 1], slot)
    return fg.reshape(rows + 2, width)[1:-1, 1:-1].astype(bool)


def _unique(index: np.ndarray, slot: np.ndarray) -> np.ndarray:
    """The distinct values of ``index`` (order of last occurrence), using ``slot`` as scratch space."""
    position = np.arange(index.size)
    slot[index] = position
    return index[slot[index] == position]


def skeletonize_free_space(
    free: np.ndarray,
    ridge_threshold: float = 0.5,
    min_ridge_clearance_px: float = 2.0,
    spur_clearance_ratio: float = 1.5,
    min_spur_length_px: int = 3,
    max_hole_area_px: int = 4,
) -> np.ndarray:
    """One-pixel-wide skeleton of the free space (see the module docstring for the algorithm).

    Args:
        free: (rows, cols) bool, True on free pixels (e.g. ``OccupancyGrid.free``).
        ridge_threshold: a free pixel is a ridge pixel where the 4-neighbour Laplacian of the distance
            field (pixels per pixel squared) is at most ``-ridge_threshold``; 0.5 keeps the creases of
            corridors of odd (-2) and even (-1) width and the diagonals into room corners (-2), and
            rejects the ripples (|L| < 0.3) that pixelated oblique walls leave in the field.
        min_ridge_clearance_px: ridge pixels nearer than this to a non-free pixel (in pixels) are
            ignored, so wall roughness leaves no anchors. A free component narrower than about twice
            this has no ridge and thins to a single pixel (or to loops round the obstacles in it).
        spur_clearance_ratio: a spur shorter than this times the clearance (pixels) at its branch point
            is pruned (module docstring, step 4); sqrt(2) is the length of a branch into a right-angled
            corner relative to that clearance, so 1.5 removes those.
        min_spur_length_px: spurs shorter than this are pruned whatever the clearance.
        max_hole_area_px: obstacle components of at most this many pixels that do not touch the edge
            are treated as free.
    Returns:
        (rows, cols) bool skeleton, a subset of ``free``.
    Raises:
        ValueError: ``free`` not a 2-D bool array, or a negative parameter.
    """
    free = np.asarray(free)
    if free.ndim != 2 or free.dtype != np.bool_:
        raise ValueError(
            f"free must be a 2-D bool array, got shape {free.shape} dtype {free.dtype}"
        )
    for name, value in (
        ("ridge_threshold", ridge_threshold),
        ("min_ridge_clearance_px", min_ridge_clearance_px),
        ("spur_clearance_ratio", spur_clearance_ratio),
        ("min_spur_length_px", min_spur_length_px),
        ("max_hole_area_px", max_hole_area_px),
    ):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value}")
    if not free.any():
        return np.zeros_like(free)

    space = _fill_specks(free, max_hole_area_px)
    clearance_px = free_space_clearance_px(space)
    laplacian = cv2.Laplacian(clearance_px, cv2.CV_32F, ksize=1, borderType=cv2.BORDER_REPLICATE)
    ridge = space & (laplacian <= -ridge_threshold) & (clearance_px >= min_ridge_clearance_px)

    skeleton = thin(space, anchors=ridge, keep_end_points=False)
    skeleton = thin(skeleton, anchors=None, keep_end_points=True)
    skeleton = _prune_spurs(skeleton, clearance_px, spur_clearance_ratio, min_spur_length_px)
    return skeleton & free


def free_space_clearance_px(free: np.ndarray) -> np.ndarray:
    """Euclidean distance, pixels, from each free pixel's centre to the nearest non-free pixel's centre.

    Args:
        free: (rows, cols) bool.
    Returns:
        (rows, cols) float32; 0 on non-free pixels; pixels beyond the edge count as non-free.
    """
    padded = np.pad(free, 1).astype(np.uint8)
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.ascontiguousarray(dist[1:-1, 1:-1])


def _fill_specks(free: np.ndarray, max_hole_area_px: int) -> np.ndarray:
    if max_hole_area_px <= 0:
        return free
    labels, n = ndimage.label(~free)
    if n == 0:
        return free
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    speck = sizes <= max_hole_area_px
    speck[0] = False
    speck[edge] = False
    return free | speck[labels]


def _prune_spurs(
    skeleton: np.ndarray, clearance_px: np.ndarray, ratio: float, min_length_px: int
) -> np.ndarray:
    """One pass of spur pruning (module docstring, step 4)."""
    arms, _, count = neighbourhood_tables()
    code = neighbour_code(skeleton)
    branch = skeleton & (arms[code] >= 3)
    if not branch.any():
        return skeleton
    end = skeleton & (count[code] == 1)
    # Branch points and their neighbours form junction zones; removing them splits the skeleton into
    # branches that touch each other only through a zone (the first pixels of two arms of one branch
    # point are often 8-adjacent to each other).
    zone = skeleton & ndimage.binary_dilation(branch, structure=_EIGHT)
    zone_label, n_zones = ndimage.label(zone, structure=_EIGHT)
    seg_label, n_segs = ndimage.label(skeleton & ~zone, structure=_EIGHT)
    if n_segs == 0:
        return skeleton

    pairs = _touching_pairs(seg_label, zone_label)
    seg_zone_count = np.bincount(pairs[:, 0], minlength=n_segs + 1)
    seg_ends = np.bincount(seg_label[end], minlength=n_segs + 1)
    seg_length = np.bincount(seg_label.ravel(), minlength=n_segs + 1)
    zone_clearance = np.zeros(n_zones + 1, dtype=np.float64)
    np.maximum.at(zone_clearance, zone_label[zone], clearance_px[zone])

    # A spur: a segment with an end point hanging off exactly one junction zone. Its length counts the
    # zone pixel that links it to the branch point.
    seg_zone = np.zeros(n_segs + 1, dtype=np.int64)
    single = pairs[seg_zone_count[pairs[:, 0]] == 1]
    seg_zone[single[:, 0]] = single[:, 1]
    is_spur = (seg_zone_count == 1) & (seg_ends >= 1)
    is_spur[0] = False
    limit = np.maximum(float(min_length_px), ratio * zone_clearance[seg_zone])
    short = is_spur & (seg_length + 1 < limit)

    # Keep every spur of a zone none of whose branches would survive (the star at a room's centre).
    branches_per_zone = np.bincount(pairs[:, 1], minlength=n_zones + 1)
    pruned_per_zone = np.bincount(seg_zone[short], minlength=n_zones + 1)
    keep_all = pruned_per_zone >= branches_per_zone
    short &= ~keep_all[seg_zone]
    if not short.any():
        return skeleton

    pruned = skeleton & ~short[seg_label]
    # The zone pixels that linked pruned spurs are now loose ends next to the branch point: drop zone
    # pixels that are not branch points and became end points, then re-thin the zone.
    for _ in range(2):
        code = neighbour_code(pruned)
        loose = pruned & zone & ~branch & (count[code] <= 1)
        if not loose.any():
            break
        pruned &= ~loose
    return thin(pruned, anchors=None, keep_end_points=True)


def _touching_pairs(seg_label: np.ndarray, zone_label: np.ndarray) -> np.ndarray:
    """(P, 2) int64 unique (segment, zone) label pairs whose pixels are 8-adjacent."""
    rows, cols = seg_label.shape
    zp = np.pad(zone_label, 1)
    found = []
    for dr, dc in RING_OFFSETS:
        z = zp[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
        hit = (seg_label > 0) & (z > 0)
        if hit.any():
            found.append(np.stack([seg_label[hit], z[hit]], axis=1))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    return np.unique(np.concatenate(found).astype(np.int64), axis=0)
