"""Rooms cut at doors and closed rooms (extension of Sec. III-B): known answers on hand-made maps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.core.frontiers import frontier_cells
from planner.core.rooms import closed_rooms, room_neighbours, segment_rooms
from planner.grid import Cell, GridSpec, OccupancyGrid

RES = 0.1
DOOR_M = (
    0.2  # two cells: core cells are farther than 0.1 m + one cell = 2 cells from non-free cells
)

# Two rooms joined by a two-cell door in the wall at column 9.
TWO_ROOMS = """
####################
#........#.........#
#........#.........#
#........#.........#
#..................#
#..................#
#........#.........#
#........#.........#
#........#.........#
####################
"""


def _rows(text: str) -> list[str]:
    return list(reversed(text.strip("\n").splitlines()))  # row 0 = bottom line, as ascii_grid


def test_a_narrow_door_cuts_two_rooms_and_splits_the_doorway(ascii_grid):
    grid = ascii_grid(TWO_ROOMS, RES)
    labels, count = segment_rooms(grid, DOOR_M)
    assert labels.dtype == np.int32 and labels.shape == grid.spec.shape
    assert count == 2
    left, right = labels[1:9, 1:9], labels[1:9, 10:19]
    assert np.unique(left).size == 1 and np.unique(right).size == 1
    assert left[0, 0] != right[0, 0]
    # The doorway cells (column 9, rows 4-5 from the bottom) belong to one of the two rooms.
    assert set(labels[4:6, 9].tolist()) <= {int(left[0, 0]), int(right[0, 0])}
    assert np.array_equal(labels > 0, grid.free)


def test_a_door_wider_than_door_width_joins_the_rooms(ascii_grid):
    rows = _rows(TWO_ROOMS)
    rows[3] = rows[3][:9] + "." + rows[3][10:]
    rows[6] = rows[6][:9] + "." + rows[6][10:]
    rows[2] = rows[2][:9] + "." + rows[2][10:]
    grid = ascii_grid("\n".join(reversed(rows)), RES)  # a five-cell door
    labels, count = segment_rooms(grid, DOOR_M)
    assert count == 1
    assert np.array_equal(labels == 1, grid.free)


def test_a_pocket_no_core_reaches_is_a_room_of_its_own(ascii_grid):
    grid = ascii_grid(
        """
##########
#........#
#........#
#........#
#........#
#........#
#........#
##########
#..#######
##########
""",
        RES,
    )
    labels, count = segment_rooms(grid, DOOR_M)
    assert count == 2
    assert labels[1, 1] == labels[1, 2] == 2  # the pocket, labelled after the cores' rooms
    assert np.all(labels[3:9, 1:9] == 1)


def test_a_room_with_a_frontier_is_open_and_the_other_closed(ascii_grid):
    rows = _rows(TWO_ROOMS)
    rows[7] = rows[7][:19] + "?"  # part of the right room's east wall not seen yet
    rows[6] = rows[6][:19] + "?"
    grid = ascii_grid("\n".join(reversed(rows)), RES)
    labels, count = segment_rooms(grid, DOOR_M)
    closed = closed_rooms(labels, count, frontier_cells(grid))
    assert closed[1:9, 1:9].all()
    assert not closed[1:9, 10:19].any()
    assert not (closed & ~grid.free).any()
    # Without that frontier both rooms are closed.
    assert np.array_equal(
        closed_rooms(labels, count, np.zeros(grid.spec.shape, dtype=bool)), grid.free
    )


def test_edge_cases_and_validation(ascii_grid):
    unknown = OccupancyGrid(GridSpec(RES, 0.0, 0.0, 4, 5), np.full((4, 5), Cell.UNKNOWN, np.uint8))
    labels, count = segment_rooms(unknown, DOOR_M)
    assert count == 0 and not labels.any()
    assert not closed_rooms(labels, count, np.zeros((4, 5), dtype=bool)).any()
    one = ascii_grid("###\n#.#\n###", RES)
    labels, count = segment_rooms(one, DOOR_M)
    assert count == 1 and labels[1, 1] == 1
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="door_width_m"):
            segment_rooms(one, bad)
    with pytest.raises(ValueError, match="shape"):
        closed_rooms(labels, count, np.zeros((2, 2), dtype=bool))
    with pytest.raises(ValueError, match="labels"):
        closed_rooms(labels, 0, np.zeros((3, 3), dtype=bool))


@settings(max_examples=40, deadline=None)
@given(
    st.integers(4, 24),
    st.integers(4, 24),
    st.integers(0, 2**32 - 1),
    st.floats(0.1, 1.0),
)
def test_every_free_cell_has_one_room_and_closed_rooms_are_whole(rows, cols, seed, door_m):
    rng = np.random.default_rng(seed)
    cells = rng.choice(
        np.array([Cell.FREE, Cell.OCCUPIED, Cell.UNKNOWN], dtype=np.uint8),
        size=(rows, cols),
        p=[0.7, 0.2, 0.1],
    )
    grid = OccupancyGrid(GridSpec(RES, 0.0, 0.0, rows, cols), cells)
    labels, count = segment_rooms(grid, door_m)
    assert np.array_equal(labels > 0, grid.free)
    assert set(np.unique(labels[grid.free]).tolist()) == set(range(1, count + 1))
    frontier = frontier_cells(grid)
    closed = closed_rooms(labels, count, frontier)
    assert not (closed & frontier).any()
    assert not (closed & ~grid.free).any()
    for room in range(1, count + 1):
        inside = closed[labels == room]
        assert inside.all() or not inside.any()


# A corridor with two rooms north of it, each behind a two-cell door: the corridor touches both
# rooms, each room only the corridor.
CORRIDOR = """
#####################
#........#..........#
#........#..........#
#........#..........#
#........#..........#
#........#..........#
#........#..........#
####..########..#####
#...................#
#...................#
#...................#
#...................#
#...................#
#####################
"""


def test_a_corridor_touches_every_room_along_it(ascii_grid):
    grid = ascii_grid(CORRIDOR, RES)
    labels, count = segment_rooms(grid, DOOR_M)
    assert count == 3
    corridor, west, east = labels[3, 10], labels[10, 3], labels[10, 15]
    assert len({int(corridor), int(west), int(east)}) == 3
    touch = room_neighbours(labels, count)
    assert touch.shape == (4, 4)
    assert np.array_equal(touch, touch.T) and not touch.diagonal().any() and not touch[0].any()
    assert touch[corridor, west] and touch[corridor, east] and not touch[west, east]
    assert touch.sum(axis=1)[corridor] == 2


# An alcove (7 x 7 cells, a core of 3 x 3 cells = 0.09 m^2) behind a two-cell gap off a room whose
# core is 6 x 8 cells = 0.48 m^2.
ALCOVE = """
####################
#.......#..........#
#.......#..........#
#.......#..........#
#..................#
#..................#
#.......#..........#
#.......#..........#
#########..........#
????????#..........#
????????############
"""


def test_a_core_below_the_minimum_area_joins_the_room_around_it(ascii_grid):
    grid = ascii_grid(ALCOVE, RES)
    labels, count = segment_rooms(grid, DOOR_M)
    assert count == 2
    assert np.unique(labels[3:10, 1:8]).size == 1 and labels[3, 1] != labels[1, 12]
    labels, count = segment_rooms(grid, DOOR_M, min_core_area_m2=0.2)
    assert count == 1
    assert np.array_equal(labels == 1, grid.free)
    with pytest.raises(ValueError, match="min_core_area_m2"):
        segment_rooms(grid, DOOR_M, min_core_area_m2=-1.0)
