"""Traversability and shortest paths (paper Sec. III-B): known answers and invariants."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.core.paths import (
    GridGraph,
    astar_path,
    distance_field,
    line_of_sight,
    pairwise_path_lengths,
    path_length_m,
    segment_cells,
    smooth_path,
)
from planner.core.traversability import obstacle_distance_m, snap_to_traversable, traversable_mask
from planner.grid import Cell, GridSpec, OccupancyGrid

RES = 0.05


def _grid(cells: np.ndarray, res: float = RES) -> OccupancyGrid:
    return OccupancyGrid(GridSpec(res, 0.0, 0.0, *cells.shape), cells.astype(np.uint8))


def _octile(a, b) -> float:
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dr, dc) + (math.sqrt(2) - 1) * min(dr, dc)


masks = st.integers(3, 9).flatmap(
    lambda rows: st.integers(3, 9).flatmap(
        lambda cols: st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols).map(
            lambda v: np.array(v, dtype=bool).reshape(rows, cols)
        )
    )
)


# --- traversability ---------------------------------------------------------------------------


def test_radius_zero_leaves_every_free_cell_traversable(ascii_grid):
    grid = ascii_grid(
        """
        #####
        #..?#
        #.#.#
        #####
        """.replace(" ", "")
    )
    assert np.array_equal(traversable_mask(grid, 0.0), grid.free)


def test_inflation_rule_is_centre_distance_strictly_greater_than_radius():
    cells = np.full((11, 11), Cell.FREE, dtype=np.uint8)
    cells[5, 5] = Cell.OCCUPIED
    grid = _grid(np.pad(cells, 6, constant_values=Cell.FREE))
    trav = traversable_mask(grid, 2 * RES)[6:-6, 6:-6]
    # Exactly 2 cells (0.10 m) away: not traversable; sqrt(5) cells (0.112 m): traversable.
    assert not trav[5, 7] and not trav[7, 5] and not trav[5, 3]
    assert trav[6, 7] and trav[7, 6] and trav[4, 3]
    assert not trav[6, 6]  # sqrt(2) cells
    assert trav[5, 8] and trav[2, 5]


def test_unknown_cells_and_the_grid_edge_inflate_like_walls():
    cells = np.full((9, 9), Cell.FREE, dtype=np.uint8)
    cells[4, 4] = Cell.UNKNOWN
    trav = traversable_mask(_grid(cells), RES)
    assert not trav[4, 4] and not trav[4, 5] and not trav[3, 4]
    assert trav[3, 3]  # diagonal: sqrt(2) cells > 1 cell
    # The row next to the grid's edge is one cell from "outside", which counts as unknown.
    assert not trav[0, 2] and not trav[8, 2] and not trav[2, 0] and not trav[2, 8]
    assert trav[1, 2]


@settings(max_examples=60, deadline=None)
@given(
    cells=st.integers(4, 10).flatmap(
        lambda n: st.lists(st.sampled_from([0, 0, 0, 1, 2]), min_size=n * n, max_size=n * n).map(
            lambda v: np.array(v, dtype=np.uint8).reshape(n, n)
        )
    ),
    radius_cells=st.floats(0.0, 3.0),
)
def test_traversable_cells_keep_the_radius_from_every_blocked_cell(cells, radius_cells):
    grid = _grid(cells)
    radius = radius_cells * RES
    trav = traversable_mask(grid, radius)
    rows, cols = cells.shape
    blocked = np.argwhere(np.pad(cells != Cell.FREE, 1, constant_values=True)) - 1
    for r in range(rows):
        for c in range(cols):
            d = np.min(np.hypot(blocked[:, 0] - r, blocked[:, 1] - c)) * RES
            assert trav[r, c] == (cells[r, c] == Cell.FREE and d > radius)
            assert obstacle_distance_m(grid)[r, c] == pytest.approx(
                d if cells[r, c] == Cell.FREE else 0.0
            )


def test_snap_finds_the_nearest_allowed_cell_or_none():
    mask = np.zeros((7, 7), dtype=bool)
    mask[1, 1] = mask[5, 6] = True
    assert snap_to_traversable(mask, np.array([2.0, 2.0]), 3).tolist() == [1, 1]
    assert snap_to_traversable(mask, np.array([4.6, 5.5]), 1.0).tolist() == [5, 6]
    assert snap_to_traversable(mask, np.array([3.0, 3.5]), 1.5) is None
    # Exactly on the radius counts.
    assert snap_to_traversable(mask, np.array([1.0, 3.0]), 2.0).tolist() == [1, 1]
    # Ties go to the smaller (row, col).
    mask[:] = False
    mask[2, 4] = mask[4, 2] = True
    assert snap_to_traversable(mask, np.array([3.0, 3.0]), 2).tolist() == [2, 4]
    with pytest.raises(ValueError, match="max_distance_cells"):
        snap_to_traversable(mask, np.array([3.0, 3.0]), -1)


# --- graph and shortest paths -------------------------------------------------------------------


def test_open_grid_distances_are_octile():
    spec = GridSpec(RES, 0.0, 0.0, 6, 9)
    field = distance_field(np.ones((6, 9), dtype=bool), np.array([1, 2]), spec)
    for r in range(6):
        for c in range(9):
            assert field[r, c] == pytest.approx(_octile((1, 2), (r, c)) * RES)


def test_diagonal_steps_do_not_cut_corners():
    mask = np.array(
        [
            [True, False, True],
            [True, True, True],
            [True, True, True],
        ]
    )
    spec = GridSpec(1.0, 0.0, 0.0, 3, 3)
    field = distance_field(mask, np.array([0, 0]), spec)
    # (0,0) -> (1,1) passes the blocked (0,1): not allowed, so it takes two axis steps.
    assert field[1, 1] == pytest.approx(2.0)
    # (0,0) -> (0,2) around the block: every diagonal next to (0,1) is refused, so four axis steps.
    assert field[0, 2] == pytest.approx(4.0)
    assert field[0, 2] == pytest.approx(
        astar_path(mask, spec, np.array([0, 0]), np.array([0, 2]))[1]
    )
    # Two blocked cells touching at a corner: no squeezing between them.
    mask = np.ones((2, 2), dtype=bool)
    mask[0, 1] = mask[1, 0] = False
    field = distance_field(mask, np.array([0, 0]), GridSpec(1.0, 0.0, 0.0, 2, 2))
    assert np.isinf(field[1, 1])


def test_wall_with_a_door_gives_the_known_detour(ascii_grid):
    text = """
        .........
        .........
        ####.####
        .........
        .........
        """.replace(" ", "")
    grid = ascii_grid(text, resolution_m=1.0)
    trav = grid.free
    spec = grid.spec
    # rows count from the bottom: the wall is row 2, the door at column 4.
    field = distance_field(trav, np.array([0, 0]), spec)
    assert np.isinf(field[2, 0])
    # (0,0) -> (1,3) diag... -> door (2,4) -> (4,8): 3 diagonals + ... computed by hand:
    # to the door: octile((0,0),(2,4)) but the last step into the door must not cut the wall corner.
    # (0,0)->(1,1) diag, (1,1)->(1,4) 3 axis, (1,4)->(2,4) axis = sqrt2 + 4.
    assert field[2, 4] == pytest.approx(math.sqrt(2) + 4)
    # From the door (2,4) to (4,8): (3,4) axis then octile((3,4),(4,8)) = 3 + sqrt2.
    assert field[4, 8] == pytest.approx(math.sqrt(2) + 4 + 1 + 3 + math.sqrt(2))


def test_unreachable_and_non_traversable_sources_are_inf():
    mask = np.ones((5, 5), dtype=bool)
    mask[:, 2] = False
    graph = GridGraph(mask, GridSpec(RES, 0.0, 0.0, 5, 5))
    d = graph.distances_from(np.array([[0, 0], [0, 2]]))
    assert d.shape == (2, 5, 5)
    assert np.isfinite(d[0, :, :2]).all() and np.isinf(d[0, :, 2:]).all()
    assert np.isinf(d[1]).all()
    assert graph.path_cells(np.array([0, 0]), np.array([0, 4])) is None
    with pytest.raises(ValueError, match="outside"):
        graph.distances_from(np.array([[5, 0]]))


def test_pairwise_is_symmetric_with_zero_diagonal_and_inf_across_walls():
    mask = np.ones((6, 8), dtype=bool)
    mask[:, 4] = False
    graph = GridGraph(mask, GridSpec(RES, 0.0, 0.0, 6, 8))
    pts = np.array([[0, 0], [5, 3], [2, 6], [1, 4]])
    d = pairwise_path_lengths(graph, pts)
    assert np.array_equal(d, d.T)
    assert np.all(np.diag(d) == 0)
    assert d[0, 1] == pytest.approx(_octile((0, 0), (5, 3)) * RES)
    assert np.isinf(d[0, 2]) and np.isinf(d[1, 2])
    assert np.isinf(d[3, :3]).all()  # (1, 4) is in the wall


@settings(max_examples=80, deadline=None)
@given(mask=masks, data=st.data())
def test_astar_and_dijkstra_agree_and_paths_are_valid(mask, data):
    rows, cols = mask.shape
    spec = GridSpec(RES, 0.0, 0.0, rows, cols)
    a = np.array([data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))])
    b = np.array([data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))])
    graph = GridGraph(mask, spec)
    d = graph.distances_from(a[None])[0][b[0], b[1]]
    star = astar_path(mask, spec, a, b)
    cells = graph.path_cells(a, b)
    if not np.isfinite(d):
        assert star is None and cells is None
        return
    assert star is not None and cells is not None
    assert star[1] == pytest.approx(d, rel=1e-12)
    for path in (star[0], cells):
        assert path[0].tolist() == a.tolist() and path[-1].tolist() == b.tolist()
        assert mask[path[:, 0], path[:, 1]].all()
        steps = np.diff(path, axis=0)
        assert np.abs(steps).max(initial=0) <= 1 and (np.abs(steps).sum(axis=1) > 0).all()
        for p, s in zip(path[:-1], steps, strict=True):
            if s[0] and s[1]:  # no corner cutting
                assert mask[p[0] + s[0], p[1]] and mask[p[0], p[1] + s[1]]
        assert path_length_m(spec.cell_to_world(path)) == pytest.approx(d, rel=1e-9)


# --- exact cell traversal and smoothing ----------------------------------------------------------


def _touches(a, b, cell) -> bool:
    """Exact: does the closed segment a-b meet the closed square of ``cell`` (Liang-Barsky, rationals)?"""
    lo, hi = Fraction(0), Fraction(1)
    for axis in (0, 1):
        p0, dp = Fraction(int(a[axis])), Fraction(int(b[axis]) - int(a[axis]))
        smin, smax = Fraction(2 * int(cell[axis]) - 1, 2), Fraction(2 * int(cell[axis]) + 1, 2)
        if dp == 0:
            if not (smin <= p0 <= smax):
                return False
            continue
        t1, t2 = (smin - p0) / dp, (smax - p0) / dp
        lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
    return lo <= hi


@settings(max_examples=150, deadline=None)
@given(st.tuples(*[st.integers(-6, 6)] * 4))
def test_segment_cells_are_exactly_the_touched_squares(coords):
    a, b = np.array(coords[:2]), np.array(coords[2:])
    got = segment_cells(a, b)
    assert len({tuple(c) for c in got.tolist()}) == got.shape[0]
    assert got[0].tolist() == a.tolist() and got[-1].tolist() == b.tolist()
    lo, hi = np.minimum(a, b) - 1, np.maximum(a, b) + 1
    want = {
        (r, c)
        for r in range(lo[0], hi[0] + 1)
        for c in range(lo[1], hi[1] + 1)
        if _touches(a, b, (r, c))
    }
    assert {tuple(c) for c in got.tolist()} == want


def test_a_diagonal_step_is_in_sight_only_where_the_graph_allows_it():
    mask = np.ones((2, 2), dtype=bool)
    assert line_of_sight(mask, np.array([0, 0]), np.array([1, 1]))
    mask[0, 1] = False
    assert not line_of_sight(mask, np.array([0, 0]), np.array([1, 1]))


def test_smoothing_an_open_path_leaves_its_two_ends():
    mask = np.ones((10, 10), dtype=bool)
    graph = GridGraph(mask, GridSpec(RES, 0.0, 0.0, 10, 10))
    path = graph.path_cells(np.array([0, 0]), np.array([9, 4]))
    assert smooth_path(mask, path).tolist() == [[0, 0], [9, 4]]


@settings(max_examples=80, deadline=None)
@given(mask=masks, data=st.data())
def test_smoothed_paths_stay_on_traversable_cells_and_are_not_longer(mask, data):
    rows, cols = mask.shape
    spec = GridSpec(RES, 0.0, 0.0, rows, cols)
    free = np.argwhere(mask)
    if free.shape[0] < 2:
        return
    i = data.draw(st.integers(0, free.shape[0] - 1))
    j = data.draw(st.integers(0, free.shape[0] - 1))
    path = GridGraph(mask, spec).path_cells(free[i], free[j])
    if path is None:
        return
    smooth = smooth_path(mask, path)
    assert smooth[0].tolist() == path[0].tolist() and smooth[-1].tolist() == path[-1].tolist()
    for p, q in itertools.pairwise(smooth):
        touched = segment_cells(p, q)
        assert mask[touched[:, 0], touched[:, 1]].all()
    assert (
        path_length_m(spec.cell_to_world(smooth)) <= path_length_m(spec.cell_to_world(path)) + 1e-12
    )


def test_smoothing_goes_around_a_wall(ascii_grid):
    text = """
        ..........
        ..........
        .######...
        ..........
        """.replace(" ", "")
    grid = ascii_grid(text, resolution_m=1.0)
    graph = GridGraph(grid.free, grid.spec)
    path = graph.path_cells(np.array([3, 1]), np.array([0, 2]))
    smooth = smooth_path(grid.free, path)
    assert smooth.shape[0] >= 3  # it cannot be one straight segment through the wall
    assert not line_of_sight(grid.free, smooth[0], smooth[-1])
