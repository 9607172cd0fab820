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
    _sight_from,
    _window_distances,
    astar_path,
    coarse_pairwise_path_lengths,
    distance_field,
    line_of_sight,
    pairwise_path_lengths,
    path_length_m,
    segment_cells,
    smooth_path,
)
from planner.core.traversability import (
    blocked_reach_cells2,
    obstacle_distance_m,
    snap_to_traversable,
    traversable_mask,
)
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


def test_blocked_reach_known_answers():
    # 0.25 m at 0.05 m: offsets (5, 0) and (3, 4) are both exactly 0.25 m, not clear; (5, 1) is.
    assert blocked_reach_cells2(0.05, 0.25) == 25
    assert blocked_reach_cells2(0.05, 0.0) == 0  # only the blocked cell itself
    assert blocked_reach_cells2(0.1, 0.15) == 2  # sqrt(2) cells is 0.141 m
    # 0.75 m at 0.05 m: (15, 0) gives 0.75 but (9, 12) rounds to 0.7500000000000001 > 0.75, so the
    # rule depends on which nearest cell the distance transform reports.
    assert blocked_reach_cells2(0.05, 0.75) is None


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    rows=st.integers(1, 45),
    cols=st.integers(1, 45),
    p_blocked=st.floats(0.0, 0.15),
    resolution_m=st.sampled_from([0.02, 0.05, 0.1, 0.03]),
    radius_m=st.sampled_from([0.0, 0.01, 0.1, 0.15, 0.25, 0.3, 0.35, 0.5, 0.75, 0.9]),
)
def test_fast_traversable_mask_is_the_distance_transform_rule_exactly(
    seed, rows, cols, p_blocked, resolution_m, radius_m
):
    rng = np.random.default_rng(seed)
    u = rng.random((rows, cols))
    cells = np.full((rows, cols), Cell.FREE, dtype=np.uint8)
    cells[u < p_blocked / 2] = Cell.OCCUPIED
    cells[(u >= p_blocked / 2) & (u < p_blocked)] = Cell.UNKNOWN
    grid = _grid(cells, resolution_m)
    rule = grid.free & (obstacle_distance_m(grid) > radius_m)
    assert np.array_equal(traversable_mask(grid, radius_m), rule)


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


bigger_masks = st.integers(6, 24).flatmap(
    lambda rows: st.integers(6, 24).flatmap(
        lambda cols: st.floats(0.05, 0.45).flatmap(
            lambda p: st.integers(0, 2**32 - 1).map(
                lambda seed: np.random.default_rng(seed).random((rows, cols)) >= p
            )
        )
    )
)


def _is_grid_path(mask: np.ndarray, path: np.ndarray, a, b) -> bool:
    steps = np.diff(path, axis=0)
    corner_ok = all(
        mask[p[0] + s[0], p[1]] and mask[p[0], p[1] + s[1]]
        for p, s in zip(path[:-1], steps, strict=True)
        if s[0] and s[1]
    )
    return (
        path[0].tolist() == list(a)
        and path[-1].tolist() == list(b)
        and bool(mask[path[:, 0], path[:, 1]].all())
        and np.abs(steps).max(initial=0) <= 1
        and bool((np.abs(steps).sum(axis=1) > 0).all())
        and corner_ok
    )


def test_graph_edges_are_exactly_the_8_neighbourhood_without_corner_cutting():
    rng = np.random.default_rng(5)
    for _ in range(20):
        mask = rng.random((7, 9)) < 0.7
        graph = GridGraph(mask, GridSpec(RES, 0.0, 0.0, 7, 9))
        dense = graph.csr.toarray()
        want = np.zeros_like(dense)
        for i, (r, c) in enumerate(graph.cells_rc):
            for dr, dc in itertools.product((-1, 0, 1), repeat=2):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= rr < 7 and 0 <= cc < 9) or not mask[rr, cc]:
                    continue
                if dr and dc and not (mask[rr, c] and mask[r, cc]):
                    continue
                want[i, graph.node_of[rr, cc]] = math.hypot(dr, dc) * RES
        assert np.array_equal(dense, want)


@settings(max_examples=60, deadline=None)
@given(mask=bigger_masks, data=st.data())
def test_a_limited_search_equals_the_unlimited_one_within_the_limit(mask, data):
    rows, cols = mask.shape
    graph = GridGraph(mask, GridSpec(RES, 0.0, 0.0, rows, cols))
    a = np.array([data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))])
    b = np.array([data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))])
    full = graph.distances_from(a[None])[0]
    limit = data.draw(st.sampled_from([0.0, RES, 3 * RES, 0.4, 1.0, np.inf]))
    limited = graph.distances_from(a[None], limit_m=limit)[0]
    inside = full <= limit
    # Bit for bit, not approximately: the settled distances are the same sums.
    assert np.array_equal(limited[inside], full[inside])
    assert np.isinf(limited[~inside]).all()
    d = full[b[0], b[1]]
    if not np.isfinite(d):
        assert graph.path_cells(a, b, limit_m=limit) is None
        return
    # Any limit at least the path length gives a shortest path; a smaller one gives None.
    for lim, found in ((d, True), (d + 0.3, True), (np.nextafter(d, 0.0), d == 0.0)):
        cells = graph.path_cells(a, b, limit_m=lim)
        assert (cells is not None) == found
        if found:
            assert _is_grid_path(mask, cells, a, b)
            assert path_length_m(graph.spec.cell_to_world(cells)) == pytest.approx(d, rel=1e-12)
            assert graph.path(a, b, limit_m=lim).shape == cells.shape


@settings(max_examples=80, deadline=None)
@given(mask=bigger_masks, data=st.data())
def test_path_to_finds_a_shortest_path_exactly_when_path_cells_does(mask, data):
    rows, cols = mask.shape
    graph = GridGraph(mask, GridSpec(RES, 0.0, 0.0, rows, cols))
    a = np.array([data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))])
    b = np.array([data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))])
    ref = graph.path_cells(a, b)
    fast = graph.path_to(a, b)
    assert (ref is None) == (fast is None)
    if ref is None:
        return
    assert _is_grid_path(mask, fast, a, b)
    length = path_length_m(graph.spec.cell_to_world(fast))
    assert length == pytest.approx(path_length_m(graph.spec.cell_to_world(ref)), rel=1e-12)


def test_path_to_grows_its_limit_round_a_long_detour():
    # A 2 m wall with its only gap at the far end: the octile distance across is 0.3 m, the path about
    # 4 m, so the first limit (1.5 x 0.3 + 1 m) is too short and has to double twice.
    mask = np.ones((50, 30), dtype=bool)
    mask[0:47, 15] = False
    graph = GridGraph(mask, GridSpec(RES, 0.0, 0.0, 50, 30))
    a, b = np.array([5, 12]), np.array([5, 18])
    fast = graph.path_to(a, b)
    d = graph.distances_from(a[None])[0][5, 18]
    assert d > 4.0 * (1.5 * 6 * RES + 1.0) / 2
    assert _is_grid_path(mask, fast, a, b)
    assert path_length_m(graph.spec.cell_to_world(fast)) == pytest.approx(d, rel=1e-12)
    # Closing the gap: another component, None without a search.
    mask[47:, 15] = False
    closed = GridGraph(mask, GridSpec(RES, 0.0, 0.0, 50, 30))
    assert closed.component_labels[5, 12] != closed.component_labels[5, 18]
    assert closed.path_to(a, b) is None
    assert closed.path_to(a, a).tolist() == [[5, 12]]
    assert closed.path_to(a, np.array([10, 15])) is None  # the target is in the wall


@settings(max_examples=40, deadline=None)
@given(mask=bigger_masks, data=st.data())
def test_components_are_what_the_search_reaches(mask, data):
    rows, cols = mask.shape
    graph = GridGraph(mask, GridSpec(RES, 0.0, 0.0, rows, cols))
    a = np.array([data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))])
    labels = graph.component_labels
    assert np.array_equal(labels > 0, mask)
    reached = np.isfinite(graph.distances_from(a[None])[0])
    if mask[a[0], a[1]]:
        assert np.array_equal(reached, labels == labels[a[0], a[1]])
    else:
        assert not reached.any()


def test_limits_and_factors_are_validated():
    graph = GridGraph(np.ones((4, 4), dtype=bool), GridSpec(RES, 0.0, 0.0, 4, 4))
    for bad in (-0.1, np.nan):
        with pytest.raises(ValueError, match="limit_m"):
            graph.node_distances_from(np.array([0, 0]), limit_m=bad)
        with pytest.raises(ValueError, match="limit_m"):
            graph.path_cells(np.array([0, 0]), np.array([1, 1]), limit_m=bad)
    with pytest.raises(ValueError, match="factor"):
        coarse_pairwise_path_lengths(graph.traversable, graph.spec, np.array([[0, 0]]), 0)
    with pytest.raises(ValueError, match="outside"):
        coarse_pairwise_path_lengths(graph.traversable, graph.spec, np.array([[4, 0]]))


# --- coarse path lengths for route order -----------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(mask=bigger_masks, seed=st.integers(0, 2**32 - 1))
def test_coarse_lengths_with_factor_one_are_the_exact_ones(mask, seed):
    rows, cols = mask.shape
    spec = GridSpec(RES, 0.0, 0.0, rows, cols)
    rng = np.random.default_rng(seed)
    pts = np.stack([rng.integers(0, rows, 6), rng.integers(0, cols, 6)], axis=1)
    pts = np.vstack([pts, pts[:1]])  # a repeated point is 0 from its twin
    exact = pairwise_path_lengths(GridGraph(mask, spec), pts)
    coarse = coarse_pairwise_path_lengths(mask, spec, pts, factor=1)
    assert np.array_equal(np.isinf(coarse), np.isinf(exact))
    finite = np.isfinite(exact)
    np.testing.assert_allclose(coarse[finite], exact[finite], rtol=1e-12, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(mask=bigger_masks, seed=st.integers(0, 2**32 - 1), factor=st.sampled_from([2, 3]))
def test_coarse_lengths_are_never_shorter_than_a_real_path(mask, seed, factor):
    # Random clutter cuts many lattice runs, so this is no accuracy test: every coarse length must
    # still be the length of some real fine path, and inf exactly where there is no path.
    rows, cols = mask.shape
    spec = GridSpec(RES, 0.0, 0.0, rows, cols)
    rng = np.random.default_rng(seed)
    pts = np.stack([rng.integers(0, rows, 8), rng.integers(0, cols, 8)], axis=1)
    exact = pairwise_path_lengths(GridGraph(mask, spec), pts)
    coarse = coarse_pairwise_path_lengths(mask, spec, pts, factor=factor)
    assert np.array_equal(coarse, coarse.T) and np.all(np.diag(coarse) == 0)
    assert np.array_equal(np.isinf(coarse), np.isinf(exact))
    finite = np.isfinite(coarse)
    assert np.all(coarse[finite] >= exact[finite] - 1e-9)
    # Closed under the triangle inequality through the points.
    through = np.min(coarse[:, :, None] + coarse[None, :, :], axis=1)
    assert np.all(coarse[finite] <= through[finite] + 1e-9)


@settings(max_examples=60, deadline=None)
@given(mask=bigger_masks, seed=st.integers(0, 2**32 - 1), half=st.integers(1, 6))
def test_window_distances_are_dijkstra_on_each_window_bit_for_bit(mask, seed, half):
    rows, cols = mask.shape
    free = np.argwhere(mask)
    if free.shape[0] == 0:
        return
    centres = free[np.random.default_rng(seed).integers(free.shape[0], size=5)]
    got = _window_distances(mask, centres, half, RES)
    for (r, c), d in zip(centres, got, strict=True):
        r0, c0 = max(0, r - half), max(0, c - half)
        r1, c1 = min(rows, r + half + 1), min(cols, c + half + 1)
        window = GridGraph(mask[r0:r1, c0:c1], GridSpec(RES, 0.0, 0.0, r1 - r0, c1 - c0))
        want = np.full(d.shape, np.inf)
        a0, b0 = r0 - (r - half), c0 - (c - half)
        want[a0 : a0 + r1 - r0, b0 : b0 + c1 - c0] = window.distances_from(
            np.array([r - r0, c - c0])
        )[0]
        assert np.array_equal(d, want)


def _rooms(rng: np.random.Generator) -> OccupancyGrid:
    """A house of 2-4 x 2-4 rooms (2-3.5 m) with 0.1 m walls and one or two doors 0.9-1.3 m wide
    between neighbours, furniture blocks in some; outer wall all round. Every gap is >= 0.9 m."""
    n_r, n_c = rng.integers(2, 5, size=2)
    heights = rng.integers(40, 71, size=n_r)
    widths = rng.integers(40, 71, size=n_c)
    wall = 2
    rows = int(heights.sum() + wall * (n_r + 1))
    cols = int(widths.sum() + wall * (n_c + 1))
    cells = np.full((rows, cols), Cell.OCCUPIED, dtype=np.uint8)
    r_edges = np.concatenate([[0], np.cumsum(heights + wall)])
    c_edges = np.concatenate([[0], np.cumsum(widths + wall)])
    for i in range(n_r):
        for j in range(n_c):
            r0, c0 = r_edges[i] + wall, c_edges[j] + wall
            cells[r0 : r0 + heights[i], c0 : c0 + widths[j]] = Cell.FREE
            h, w = rng.integers(4, 13, size=2)
            gap = 19  # furniture keeps more than 0.9 m from every wall: no gap narrower than a door
            if rng.random() < 0.7 and heights[i] >= h + 2 * gap and widths[j] >= w + 2 * gap:
                br = r0 + rng.integers(gap, heights[i] - h - gap + 1)
                bc = c0 + rng.integers(gap, widths[j] - w - gap + 1)
                cells[br : br + h, bc : bc + w] = Cell.OCCUPIED
            for right in (True, False):  # doors to the neighbour right of and above this room
                if (right and j + 1 == n_c) or (not right and i + 1 == n_r):
                    continue
                for _ in range(rng.integers(1, 3)):
                    door = int(rng.integers(18, 27))  # 0.9-1.3 m
                    span = heights[i] if right else widths[j]
                    at = int(rng.integers(0, span - door + 1))
                    if right:
                        wc = c0 + widths[j]
                        cells[r0 + at : r0 + at + door, wc : wc + wall] = Cell.FREE
                    else:
                        wr = r0 + heights[i]
                        cells[wr : wr + wall, c0 + at : c0 + at + door] = Cell.FREE
    return _grid(cells)


@pytest.mark.parametrize("seed", range(12))
def test_coarse_lengths_are_close_upper_bounds_on_maps_of_rooms_and_doors(seed):
    rng = np.random.default_rng(seed)
    grid = _rooms(rng)
    trav = traversable_mask(grid, 0.25)
    graph = GridGraph(trav, grid.spec)
    free = graph.cells_rc
    pts = free[rng.choice(free.shape[0], size=12, replace=False)]
    walls = np.argwhere(~trav)
    pts = np.vstack(
        [pts, walls[rng.integers(walls.shape[0])], pts[0] + 0]
    )  # one off the mask, a twin
    exact = pairwise_path_lengths(graph, pts)
    coarse = coarse_pairwise_path_lengths(trav, grid.spec, pts, factor=2)
    assert np.array_equal(coarse, coarse.T) and np.all(np.diag(coarse) == 0)
    assert np.array_equal(np.isinf(coarse), np.isinf(exact))
    finite = np.isfinite(exact)
    assert finite.sum() > 12 * 12 - 12  # the rooms are connected: a real test of the lengths
    # Every coarse path is a real fine path: never shorter; and only a few cells longer per leg.
    assert np.all(coarse[finite] >= exact[finite] - 1e-9)
    assert np.all(coarse[finite] <= 1.05 * exact[finite] + 0.2)
    assert coarse[0, -1] == 0.0


def test_a_passage_the_lattice_misses_is_joined_by_the_exact_fallback():
    # Two open halves joined by a corridor one cell wide. At factor 2 the lattice holds the even rows
    # and columns: a corridor on an odd row has no lattice run, one on an even row does. Either way
    # the result is finite (the components say the halves are joined) and never below exact.
    spec = GridSpec(RES, 0.0, 0.0, 20, 31)
    pts = np.array([[3, 3], [16, 27], [5, 8]])
    for row in (9, 10):
        mask = np.zeros((20, 31), dtype=bool)
        mask[:, :12] = True
        mask[:, 19:] = True
        mask[row, 12:19] = True
        graph = GridGraph(mask, spec)
        exact = pairwise_path_lengths(graph, pts)
        assert np.isfinite(exact).all()
        assert coarse_pairwise_path_lengths(mask, spec, pts, factor=1) == pytest.approx(exact)
        d = coarse_pairwise_path_lengths(mask, spec, pts, factor=2)
        assert np.all(d >= exact - 1e-12) and np.all(d <= exact + 2 * RES)
        assert np.array_equal(d, coarse_pairwise_path_lengths(mask, spec, pts, 2, fine_graph=graph))
    with pytest.raises(ValueError, match="fine_graph"):
        coarse_pairwise_path_lengths(mask, spec, pts, 2, fine_graph=GridGraph(~mask, spec))


def test_a_point_in_a_sliver_off_the_lattice_keeps_its_lengths():
    # A one-cell strip on odd row 7 off an open room: a target there (as frontier targets on a partial
    # map often are) has no lattice node within its window, yet it is reachable.
    mask = np.zeros((30, 40), dtype=bool)
    mask[12:28, 2:38] = True
    mask[7, 2:30] = True
    mask[7:12, 29] = True
    spec = GridSpec(RES, 0.0, 0.0, 30, 40)
    pts = np.array([[20, 5], [7, 3], [25, 35], [7, 10]])
    exact = pairwise_path_lengths(GridGraph(mask, spec), pts)
    d = coarse_pairwise_path_lengths(mask, spec, pts, factor=2)
    assert np.isfinite(exact).all() and np.isfinite(d).all()
    assert np.all(d >= exact - 1e-12) and np.all(d <= 1.05 * exact + 0.2)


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


def _greedy_smooth(mask: np.ndarray, path: np.ndarray) -> np.ndarray:
    """smooth_path's rule one sight check at a time: skip ahead while the next cell is in sight."""
    keep, anchor, last = [0], 0, path.shape[0] - 1
    while anchor < last:
        j = anchor + 1
        while j < last and line_of_sight(mask, path[anchor], path[j + 1]):
            j += 1
        keep.append(j)
        anchor = j
    return path[np.array(keep)]


@settings(max_examples=300, deadline=None)
@given(mask=bigger_masks, data=st.data())
def test_batched_sight_checks_are_exactly_line_of_sight(mask, data):
    rows, cols = mask.shape
    a = np.array([data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))])
    bs = np.array(
        data.draw(
            st.lists(
                st.tuples(st.integers(0, rows - 1), st.integers(0, cols - 1)),
                min_size=1,
                max_size=12,
            )
        )
    )
    got = _sight_from(mask, a, bs)
    assert got.tolist() == [line_of_sight(mask, a, b) for b in bs]


@settings(max_examples=60, deadline=None)
@given(mask=bigger_masks, data=st.data())
def test_smoothing_keeps_the_one_check_at_a_time_result(mask, data):
    rows, cols = mask.shape
    free = np.argwhere(mask)
    if free.shape[0] < 2:
        return
    i = data.draw(st.integers(0, free.shape[0] - 1))
    j = data.draw(st.integers(0, free.shape[0] - 1))
    path = GridGraph(mask, GridSpec(RES, 0.0, 0.0, rows, cols)).path_cells(free[i], free[j])
    if path is None:
        return
    assert np.array_equal(smooth_path(mask, path), _greedy_smooth(mask, path))


def test_smoothing_a_long_open_path_in_batches():
    # 300 cells in sight of each other: several growing batches from the first anchor, one segment.
    mask = np.ones((5, 320), dtype=bool)
    path = np.stack([np.full(300, 2), np.arange(300)], axis=1)
    assert smooth_path(mask, path).tolist() == [[2, 0], [2, 299]]
    mask[2, 150] = False
    mask[1, 150] = False
    detour = GridGraph(mask, GridSpec(RES, 0.0, 0.0, 5, 320)).path_cells(path[0], path[-1])
    assert np.array_equal(smooth_path(mask, detour), _greedy_smooth(mask, detour))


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
