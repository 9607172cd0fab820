"""Frontier clusters and the exploration target (paper Sec. III-A): known answers on hand-made maps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.core.frontiers import (
    FrontierMemory,
    choose_exploration_target,
    cluster_frontiers,
    frontier_cells,
    select_exploration_target,
    snap_frontier_target,
    with_targets,
)
from planner.core.paths import GridGraph
from planner.core.traversability import snap_to_traversable, traversable_mask
from planner.grid import Cell, GridSpec, OccupancyGrid

RES = 0.05
RADIUS_M = 0.1  # 2 cells: keeps the hand-made maps small
SNAP_M = 1.0
TH_D = 0.25
TH_N = 13


def _grid(cells: np.ndarray) -> OccupancyGrid:
    return OccupancyGrid(GridSpec(RES, 0.0, 0.0, *cells.shape), cells.astype(np.uint8))


def _room(rows: int, cols: int) -> np.ndarray:
    cells = np.full((rows, cols), Cell.FREE, dtype=np.uint8)
    cells[[0, -1], :] = Cell.OCCUPIED
    cells[:, [0, -1]] = Cell.OCCUPIED
    return cells


def _choose(grid: OccupancyGrid, robot_rc, memory=None, min_cluster_size=TH_N):
    graph = GridGraph(traversable_mask(grid, RADIUS_M), grid.spec)
    return choose_exploration_target(
        grid,
        graph,
        np.array(robot_rc),
        memory or FrontierMemory(),
        cluster_distance_m=TH_D,
        min_cluster_size=min_cluster_size,
        snap_distance_m=SNAP_M,
        robot_radius_m=RADIUS_M,
    )


def _clusters(grid: OccupancyGrid, min_cluster_size=TH_N):
    return cluster_frontiers(frontier_cells(grid), grid.spec, TH_D, min_cluster_size)


def test_frontier_cells_are_free_cells_sharing_an_edge_with_unknown(ascii_grid):
    grid = ascii_grid(
        """
        ......
        ...?..
        ......
        ......
        """.replace(" ", "")
    )
    # Rows count from the bottom: '?' is at (2, 3).
    want = np.zeros(grid.spec.shape, dtype=bool)
    want[[1, 3, 2, 2], [3, 3, 2, 4]] = True
    assert np.array_equal(frontier_cells(grid), want)
    # A fully known map has no frontier, and the grid's edge is not one.
    assert not frontier_cells(_grid(_room(6, 6))).any()
    assert not frontier_cells(_grid(np.full((4, 4), Cell.FREE))).any()


@settings(max_examples=60, deadline=None)
@given(
    cells=st.integers(1, 12).flatmap(
        lambda r: st.integers(1, 12).flatmap(
            lambda c: st.lists(st.sampled_from([0, 1, 2]), min_size=r * c, max_size=r * c).map(
                lambda v: np.array(v, dtype=np.uint8).reshape(r, c)
            )
        )
    )
)
def test_frontier_cells_match_the_definition_cell_by_cell(cells):
    rows, cols = cells.shape
    got = frontier_cells(_grid(cells))
    for r in range(rows):
        for c in range(cols):
            near = [
                cells[r + dr, c + dc] == Cell.UNKNOWN
                for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))
                if 0 <= r + dr < rows and 0 <= c + dc < cols
            ]
            assert got[r, c] == (cells[r, c] == Cell.FREE and any(near))


def _strip(length: int) -> OccupancyGrid:
    """A room with an unknown pocket above row 14 whose frontier is exactly ``length`` cells of row 14."""
    cells = _room(22, length + 12)
    cells[15:21, 5 : 5 + length] = Cell.UNKNOWN
    cells[15:21, 4] = Cell.OCCUPIED
    cells[15:21, 5 + length] = Cell.OCCUPIED
    return _grid(cells)


def test_cluster_of_th_n_cells_is_dropped_and_one_more_is_kept():
    assert frontier_cells(_strip(13)).sum() == 13
    assert _clusters(_strip(13)) == []
    kept = _clusters(_strip(14))
    assert len(kept) == 1 and kept[0].size == 14
    assert kept[0].cells_rc[:, 0].tolist() == [14] * 14
    assert kept[0].centroid_xy_m == pytest.approx(
        _strip(14).spec.cell_to_world(np.array([14, 11.5]))
    )
    assert kept[0].target_rc is None  # not snapped until with_targets


def _two_segments(gap_cells: int) -> OccupancyGrid:
    """Two frontier segments of 8 cells on row 14, nearest cells ``gap_cells`` apart (centre to centre)."""
    cells = _room(22, 40)
    cells[15:21, 1:39] = Cell.OCCUPIED
    cells[15:21, 3:11] = Cell.UNKNOWN
    cells[15:21, 10 + gap_cells : 18 + gap_cells] = Cell.UNKNOWN
    return _grid(cells)


@pytest.mark.parametrize(("gap_cells", "count"), [(6, 2), (5, 2), (4, 1)])
def test_clusters_merge_only_when_closer_than_th_d(gap_cells, count):
    # 6 cells = 0.30 m apart: separate; exactly 0.25 m: separate (strictly closer joins); 0.20 m: one.
    grid = _two_segments(gap_cells)
    clusters = _clusters(grid, min_cluster_size=5)
    assert len(clusters) == count
    assert sum(c.size for c in clusters) == 16


@settings(max_examples=60, deadline=None)
@given(
    mask=st.lists(st.booleans(), min_size=144, max_size=144).map(
        lambda v: np.array(v).reshape(12, 12)
    ),
    th_cells=st.floats(0.5, 6.0),
)
def test_clusters_equal_brute_force_single_linkage(mask, th_cells):
    spec = GridSpec(RES, 0.0, 0.0, 12, 12)
    clusters = cluster_frontiers(mask, spec, th_cells * RES, 0)
    cells = np.argwhere(mask)
    parent = list(range(len(cells)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(cells)):
        for j in range(i + 1, len(cells)):
            if np.hypot(*(cells[i] - cells[j])) < th_cells - 1e-6:
                parent[find(i)] = find(j)
    want = {}
    for i, c in enumerate(cells):
        want.setdefault(find(i), set()).add(tuple(c))
    got = [{tuple(c) for c in cl.cells_rc.tolist()} for cl in clusters]
    assert sorted(map(sorted, got)) == sorted(map(sorted, want.values()))


def _wall_map(gap_open: bool) -> OccupancyGrid:
    """Robot's side left of a wall at column 12; frontier A just behind the wall, frontier B far down-left.

    A is closer to the robot in a straight line, but the only way to it is round the top of the wall
    (when ``gap_open``), a long detour, so B is closer by path.
    """
    cells = _room(60, 40)
    cells[1:53, 12] = Cell.OCCUPIED
    if not gap_open:
        cells[53:59, 12] = Cell.OCCUPIED
    cells[26:35, 16:21] = Cell.UNKNOWN  # A
    cells[2:6, 2:6] = Cell.UNKNOWN  # B
    return _grid(cells)


ROBOT = (30, 6)


def _which(choice) -> str:
    _, c = choice.cluster.centroid_rc
    return "A" if c > 12 else "B"


def test_closest_frontier_is_chosen_by_path_not_straight_line():
    grid = _wall_map(gap_open=True)
    choice = _choose(grid, ROBOT)
    assert len(choice.clusters) == 2
    a = next(cl for cl in choice.clusters if cl.centroid_rc[1] > 12)
    b = next(cl for cl in choice.clusters if cl.centroid_rc[1] < 12)
    straight = {name: np.hypot(*(cl.centroid_rc - ROBOT)) for name, cl in (("A", a), ("B", b))}
    assert straight["A"] < straight["B"]
    assert _which(choice) == "B"
    lengths = dict(
        zip(["A" if cl is a else "B" for cl in choice.clusters], choice.path_lengths_m, strict=True)
    )
    assert lengths["B"] < lengths["A"] < np.inf
    assert choice.path_length_m == pytest.approx(lengths["B"])
    # The target is traversable, on B's side, and reachable.
    graph = GridGraph(traversable_mask(grid, RADIUS_M), grid.spec)
    assert graph.traversable[tuple(choice.target_rc)]
    assert graph.distances_from(np.array([ROBOT]))[0][tuple(choice.target_rc)] == pytest.approx(
        choice.path_length_m
    )
    assert choice.set_aside == () and choice.reason == ""


def test_a_target_does_not_snap_through_a_wall():
    grid = _wall_map(gap_open=False)
    trav = traversable_mask(grid, RADIUS_M)
    (a,) = [
        cl for cl in with_targets(_clusters(grid), grid, trav, SNAP_M) if cl.centroid_rc[1] > 12
    ]
    # Traversable cells left of the wall are within 1 m of A's centroid, but A's target is right of it.
    assert a.target_rc is not None and a.target_rc[1] > 12
    left_of_wall = trav.copy()
    left_of_wall[:, 12:] = False
    assert snap_frontier_target(a, grid, left_of_wall, SNAP_M) is None


def test_unreachable_frontier_is_set_aside_and_tried_again_after_the_map_changes():
    closed = _wall_map(gap_open=False)
    first = _choose(closed, ROBOT)
    assert _which(first) == "B"
    (entry,) = first.set_aside
    assert "unreachable from the robot at" in entry.reason and "centroid (" in entry.reason
    assert entry.window_rc == (0, 60, 0, 40)  # reachability depends on the whole map
    # Same map: still set aside, straight from memory, nothing released.
    again = _choose(closed, ROBOT, first.memory)
    assert again.released == () and again.set_aside == first.set_aside
    # The wall opens: the entry is released, A is reachable again and considered.
    opened = _wall_map(gap_open=True)
    third = _choose(opened, ROBOT, again.memory)
    assert third.released == (entry,)
    assert third.set_aside == ()
    assert np.isfinite(third.path_lengths_m).all()


def test_only_an_unreachable_frontier_left_means_no_target_with_a_reason():
    cells = _wall_map(gap_open=False).cells.copy()
    cells[2:6, 2:6] = Cell.FREE  # B explored
    choice = _choose(_grid(cells), ROBOT)
    assert choice.cluster is None and choice.target_rc is None and np.isinf(choice.path_length_m)
    assert "all 1 frontier clusters are set aside" in choice.reason
    assert len(choice.set_aside) == 1


def _ledge() -> np.ndarray:
    """A one-cell strip of free cells (row 61) between a wall (row 60) and unknown above: a frontier
    the robot's centre can never get near, since everything within 2 cells of it is wall or unknown."""
    cells = _room(70, 40)
    cells[60, 1:39] = Cell.OCCUPIED
    cells[61:69, 1:39] = Cell.OCCUPIED
    cells[61, 5:31] = Cell.FREE
    cells[62:69, 5:31] = Cell.UNKNOWN
    return cells


def test_frontier_with_no_traversable_cell_near_it_is_set_aside_until_its_window_changes():
    grid = _grid(_ledge())
    first = _choose(grid, (8, 20), min_cluster_size=TH_N)
    assert first.cluster is None
    (entry,) = first.set_aside
    assert entry.reason.startswith("no traversable cell within 1.00 m of centroid (")
    assert entry.window_rc[0] > 0  # a local decision watches a window, not the whole map
    # A change far from the ledge (outside its window) does not release it ...
    far = _ledge()
    far[3, 3] = Cell.OCCUPIED
    assert _choose(_grid(far), (8, 20), first.memory, TH_N).released == ()
    # ... a change next to it does: the unknown behind the ledge turns out to be free room.
    near = _ledge()
    near[62:69, 5:31] = Cell.FREE
    near[60, 15:22] = Cell.FREE
    later = _choose(_grid(near), (8, 20), first.memory, TH_N)
    assert later.released == (entry,)


def test_memory_is_immutable_and_caller_failures_stop_the_spinning():
    grid = _wall_map(gap_open=True)
    first = _choose(grid, ROBOT)
    assert _which(first) == "B"
    # The robot got to B's target but the frontier did not go away: the caller sets it aside.
    memory = first.memory.set_aside(
        first.cluster, "reached its target, frontier stayed", grid, margin_m=1.0
    )
    assert first.memory.entries == ()
    second = _choose(grid, ROBOT, memory)
    assert _which(second) == "A"
    assert [e.reason for e in second.set_aside] == ["reached its target, frontier stayed"]


def test_choice_inputs_are_validated():
    grid = _wall_map(gap_open=True)
    other = GridGraph(np.ones((5, 5), dtype=bool), GridSpec(RES, 0.0, 0.0, 5, 5))
    with pytest.raises(ValueError, match="spec"):
        select_exploration_target(
            [],
            other,
            grid,
            np.array(ROBOT),
            FrontierMemory(),
            snap_distance_m=1.0,
            robot_radius_m=0.1,
        )
    with pytest.raises(ValueError, match="cluster_distance_m"):
        cluster_frontiers(np.zeros((3, 3), dtype=bool), GridSpec(RES, 0.0, 0.0, 3, 3), 0.0, 1)


def test_no_frontier_means_no_target():
    choice = _choose(_grid(_room(10, 10)), (5, 5))
    assert choice.cluster is None and choice.clusters == ()
    assert "no frontier cluster" in choice.reason


@settings(max_examples=40, deadline=None)
@given(
    blocks=st.lists(
        st.tuples(
            st.integers(1, 38),
            st.integers(1, 38),
            st.integers(1, 12),
            st.integers(1, 12),
            st.sampled_from([1, 2]),
        ),
        max_size=8,
    ),
    robot=st.tuples(st.integers(1, 38), st.integers(1, 38)),
)
def test_a_chosen_target_is_traversable_reachable_and_the_closest(blocks, robot):
    cells = _room(40, 40)
    for r, c, h, w, value in blocks:
        cells[r : r + h, c : c + w] = value
    grid = _grid(cells)
    choice = _choose(grid, robot, min_cluster_size=3)
    if choice.cluster is None:
        assert choice.reason
        return
    trav = traversable_mask(grid, RADIUS_M)
    assert trav[tuple(choice.target_rc)]
    assert np.isfinite(choice.path_length_m)
    assert choice.path_length_m == np.min(choice.path_lengths_m)
    dist = np.hypot(*(choice.target_rc - choice.cluster.centroid_rc))
    assert dist <= SNAP_M / RES + 1e-9


# --- the limited search finds the same closest frontier ------------------------------------------


def _reference_choice(grid: OccupancyGrid, robot_rc, memory: FrontierMemory):
    """The closest-frontier rule written out plainly: one unlimited Dijkstra, reachable = finite."""
    trav = traversable_mask(grid, RADIUS_M)
    graph = GridGraph(trav, grid.spec)
    clusters = with_targets(_clusters(grid, 3), grid, trav, SNAP_M)
    memory, _ = memory.refreshed(grid)
    lengths = np.full(len(clusters), np.inf)
    targets = [None] * len(clusters)
    aside = []
    start = snap_to_traversable(trav, np.asarray(robot_rc, dtype=float), SNAP_M / RES)
    if start is None or not clusters:
        return None, None, lengths, aside
    field = graph.distances_from(start[None])[0]
    for i, cl in enumerate(clusters):
        if memory.lookup(cl) is not None:
            aside.append(memory.lookup(cl).reason)
            continue
        if snap_frontier_target(cl, grid, trav, SNAP_M) is None:
            aside.append("no traversable cell")
            continue
        t = snap_frontier_target(cl, grid, np.isfinite(field), SNAP_M)
        if t is None:
            aside.append("unreachable")
            continue
        targets[i] = t
        lengths[i] = field[t[0], t[1]]
    if not np.isfinite(lengths).any():
        return None, None, lengths, aside
    best = int(np.argmin(lengths))
    return clusters[best].key, targets[best], lengths, aside


def _maze(seed: int, size: int = 160) -> np.ndarray:
    """8 x 8 m of long walls with gaps and patches of unknown: detours several times the straight line."""
    rng = np.random.default_rng(seed)
    cells = _room(size, size)
    for _ in range(rng.integers(2, 9)):
        at, lo = rng.integers(5, size - 5, size=2)
        hi = min(size - 1, lo + rng.integers(20, size))
        if rng.random() < 0.5:
            cells[at : at + 2, lo:hi] = Cell.OCCUPIED
        else:
            cells[lo:hi, at : at + 2] = Cell.OCCUPIED
    for _ in range(rng.integers(1, 7)):
        r, c = rng.integers(2, size - 10, size=2)
        h, w = rng.integers(4, 30, size=2)
        cells[r : r + h, c : c + w] = Cell.UNKNOWN
    return cells


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), robot=st.tuples(st.integers(2, 157), st.integers(2, 157)))
def test_the_limited_search_chooses_exactly_what_the_full_search_chooses(seed, robot):
    grid = _grid(_maze(seed))
    graph = GridGraph(traversable_mask(grid, RADIUS_M), grid.spec)
    memory = FrontierMemory()
    for _ in range(2):  # the second round starts from the first round's memory
        key, target, lengths, aside = _reference_choice(grid, robot, memory)
        choices = [
            choose_exploration_target(
                grid,
                graph,
                np.array(robot),
                memory,
                cluster_distance_m=TH_D,
                min_cluster_size=3,
                snap_distance_m=SNAP_M,
                robot_radius_m=RADIUS_M,
                all_lengths=all_lengths,
            )
            for all_lengths in (True, False)
        ]
        full, fast = choices
        for choice in choices:
            assert (choice.cluster is None) == (key is None)
            assert len(choice.set_aside) == len(aside)
            if key is None:
                continue
            assert choice.cluster.key == key
            assert choice.target_rc.tolist() == target.tolist()
            assert choice.path_length_m == lengths.min()  # bit for bit
        assert np.array_equal(full.path_lengths_m, lengths)
        assert full.search_limit_m == np.inf
        within = lengths <= fast.search_limit_m
        assert np.array_equal(fast.path_lengths_m[within], lengths[within])
        assert np.isinf(fast.path_lengths_m[~within]).all()
        assert [e.reason for e in fast.memory.entries] == [e.reason for e in full.memory.entries]
        memory = full.memory
        if full.cluster is not None:
            memory = memory.set_aside(full.cluster, "tried", grid, margin_m=SNAP_M)


def _corridor_map(gap_far: bool) -> OccupancyGrid:
    """10 m x 2 m, the robot at the left end: frontier A just across a wall that ends 1 m below the
    robot, B at the far right end. With ``gap_far`` a second wall from that end makes the way to A
    run 2.5 m to the right and back."""
    cells = _room(40, 200)
    cells[1:30, 10] = Cell.OCCUPIED  # wall right of the robot, open below row 30
    cells[5:15, 12:16] = Cell.UNKNOWN  # A: 0.25 m across the wall from the robot
    cells[5:15, 190:194] = Cell.UNKNOWN  # B: 9 m away
    if gap_far:
        cells[28:30, 10:60] = Cell.OCCUPIED  # the way to A goes on to column 60 and back
    return _grid(cells)


def test_the_search_limit_doubles_until_the_closest_frontier_lies_within_it():
    for gap_far in (False, True):
        grid = _corridor_map(gap_far)
        graph = GridGraph(traversable_mask(grid, RADIUS_M), grid.spec)
        full, fast = (
            choose_exploration_target(
                grid,
                graph,
                np.array([10, 5]),
                FrontierMemory(),
                cluster_distance_m=TH_D,
                min_cluster_size=TH_N,
                snap_distance_m=SNAP_M,
                robot_radius_m=RADIUS_M,
                all_lengths=all_lengths,
            )
            for all_lengths in (True, False)
        )
        assert fast.cluster.key == full.cluster.key and fast.path_length_m == full.path_length_m
        assert full.cluster.centroid_rc[1] < 20  # A wins: the detour is shorter than B
        assert np.isfinite(full.path_lengths_m).all()
        # The limit starts at 1.5 x A's straight distance (0.25 m across the wall) + 0.5 m and
        # doubles until A's path (round the wall's lower end, 2.6 m; round both walls, about 6 m)
        # is inside it; a target beyond the limit (B, over 9 m, when A is near) has no length.
        straight_m = float(np.min(np.hypot(*(fast.target_rc - [10, 5]))) * grid.spec.resolution_m)
        limits = [(1.5 * straight_m + 0.5) * 2.0**k for k in range(8)]
        assert fast.search_limit_m in limits
        assert fast.search_limit_m >= full.path_length_m > fast.search_limit_m / 2
        assert full.path_length_m > 4.0 if gap_far else full.path_length_m < 3.0
        beyond = full.path_lengths_m > fast.search_limit_m
        assert np.array_equal(np.isinf(fast.path_lengths_m), beyond)
        assert np.array_equal(fast.path_lengths_m[~beyond], full.path_lengths_m[~beyond])
        assert beyond.sum() == (0 if gap_far else 1)
