"""Rooms of the robot's map, and which of them are closed (an extension of the paper's Sec. III-B).

The paper regenerates observation viewpoints whenever the known free area has grown by th_f. On a
partial map that plans rooms glimpsed through a door, and walls whose best viewpoint is not mapped
yet. This module supplies what a generation needs to plan only *finished* rooms: the free space cut
into rooms at its doors, and the rooms with no frontier left (nothing of them is still unknown).

Segmentation (:func:`segment_rooms`), a morphological one:

1. **Cores**: the free cells farther than half the door width plus one cell from every cell that is
   not free (occupied or unknown; exact Euclidean distance between cell centres). A doorway of
   ``door_width_m`` or narrower holds no core cell, so it cuts the free space, while a corridor wider
   than that keeps a core along its middle. Each 8-connected component of core cells is a room core;
   cores smaller than ``min_core_area_m2`` (a nook between two desks) are dropped, so their cells join
   the room around them in step 2.
2. **Rooms**: every free cell joins the core it reaches first through free space (geodesic distance,
   4-neighbour steps; a cell reached by two cores in the same step joins the higher label). Doorway
   cells so split between the two rooms they join.
3. Free components no core reaches (a nook narrower than a door, a sliver of free space behind
   furniture) are rooms of their own, labelled after the others.

A room is closed (:func:`closed_rooms`) when none of its cells is in the given frontier mask (free
cells next to unknown space, :func:`planner.core.frontiers.frontier_cells`, or only the clusters the
exploration still pursues). :func:`room_neighbours` tells which rooms touch (a corridor touches every
room along it).
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from planner.grid import OccupancyGrid

_FOUR = ndimage.generate_binary_structure(2, 1)
_EIGHT = ndimage.generate_binary_structure(2, 2)
_FOUR_U8 = _FOUR.astype(np.uint8)


def segment_rooms(
    grid: OccupancyGrid, door_width_m: float, min_core_area_m2: float = 0.0
) -> tuple[np.ndarray, int]:
    """Cut the known free space of ``grid`` into rooms at openings up to ``door_width_m`` wide.

    Args:
        grid: the robot's map; only FREE cells belong to rooms (occupied and unknown cells bound them).
        door_width_m: widest opening, metres, that separates two rooms.
        min_core_area_m2: cores smaller than this are dropped, so the nook between two pieces of
            furniture joins the room around it instead of being a room (0: keep every core).
    Returns:
        labels: (rows, cols) int32, 0 on cells that are not free, 1..count on free cells (every free
            cell has a room).
        count: the number of rooms.
    Raises:
        ValueError: ``door_width_m`` not positive and finite, or ``min_core_area_m2`` negative.
    """
    if not (np.isfinite(door_width_m) and door_width_m > 0):
        raise ValueError(f"door_width_m must be positive and finite, got {door_width_m}")
    if not (np.isfinite(min_core_area_m2) and min_core_area_m2 >= 0):
        raise ValueError(f"min_core_area_m2 must be >= 0 and finite, got {min_core_area_m2}")
    free = grid.free
    labels = np.zeros(grid.spec.shape, dtype=np.int32)
    if not free.any():
        return labels, 0
    res = grid.spec.resolution_m
    # Distance in cells from each free cell centre to the nearest non-free cell centre; the grid's
    # edge counts as not free (a room cut off by the edge of the map is bounded by it).
    clearance_cells = ndimage.distance_transform_edt(np.pad(free, 1, constant_values=False))[
        1:-1, 1:-1
    ]
    cores = clearance_cells > 0.5 * door_width_m / res + 1.0
    core_labels, count = ndimage.label(cores, structure=_EIGHT)
    if min_core_area_m2 > 0 and count:
        sizes = np.bincount(core_labels.ravel(), minlength=count + 1)
        keep = sizes * grid.spec.cell_area_m2 >= min_core_area_m2
        keep[0] = False
        renumber = np.zeros(count + 1, dtype=np.int32)
        renumber[keep] = np.arange(1, int(keep.sum()) + 1, dtype=np.int32)
        core_labels = renumber[core_labels]
        count = int(keep.sum())
    labels[:] = core_labels
    # Geodesic growth of the cores through free space, one 4-neighbour step per round; it ends when a
    # round adds nothing (at most the longest geodesic distance from a core, tens of rounds).
    # OpenCV's dilation (a max filter; ties go to the higher label) on uint16 is about ten times
    # faster than ndimage's; labels beyond uint16 (never on a building's map) take ndimage's.
    open_cells = free & (labels == 0)
    if count < np.iinfo(np.uint16).max:
        work = labels.astype(np.uint16)

        def dilate(a):
            return cv2.dilate(a, _FOUR_U8, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    else:
        work = labels

        def dilate(a):
            return ndimage.grey_dilation(a, footprint=_FOUR, mode="constant", cval=0)

    while count and open_cells.any():
        grown = dilate(work)
        new = open_cells & (grown > 0)
        if not new.any():
            break
        work[new] = grown[new]
        open_cells &= ~new
    labels[:] = work
    if open_cells.any():
        rest, n_rest = ndimage.label(open_cells, structure=_FOUR)
        labels[open_cells] = rest[open_cells] + count
        count += n_rest
    return labels, int(count)


def room_neighbours(labels: np.ndarray, count: int) -> np.ndarray:
    """Which rooms touch: two rooms are neighbours where a cell of one shares an edge with the other.

    Args:
        labels: (rows, cols) int32 rooms from :func:`segment_rooms` (0: not free).
        count: the number of rooms.
    Returns:
        (count + 1, count + 1) bool symmetric, False on the diagonal and in row and column 0.
    """
    labels = np.asarray(labels)
    touch = np.zeros((count + 1, count + 1), dtype=bool)
    for a, b in ((labels[:-1, :], labels[1:, :]), (labels[:, :-1], labels[:, 1:])):
        pair = (a != b) & (a > 0) & (b > 0)
        touch[a[pair], b[pair]] = True
    touch |= touch.T
    return touch


def closed_rooms(labels: np.ndarray, count: int, frontier: np.ndarray) -> np.ndarray:
    """The cells of the rooms that hold no frontier cell.

    Args:
        labels: (rows, cols) int32 rooms from :func:`segment_rooms` (0: not free).
        count: the number of rooms (labels run 1..count).
        frontier: (rows, cols) bool, the frontier cells that keep a room open.
    Returns:
        (rows, cols) bool, True on the free cells of closed rooms.
    Raises:
        ValueError: shapes differ, or a label outside 0..count.
    """
    labels = np.asarray(labels)
    frontier = np.asarray(frontier, dtype=bool)
    if labels.shape != frontier.shape:
        raise ValueError(f"labels {labels.shape} and frontier {frontier.shape} differ in shape")
    if labels.size and (labels.min() < 0 or labels.max() > count):
        raise ValueError(f"labels must lie in 0..{count}, got {labels.min()}..{labels.max()}")
    open_room = np.zeros(count + 1, dtype=bool)
    open_room[labels[frontier]] = True
    open_room[0] = True  # not a room
    return ~open_room[labels]


__all__ = ["closed_rooms", "room_neighbours", "segment_rooms"]
