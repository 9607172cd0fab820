"""Route and path-distance figures (paper Sec. III-B): tour quality against the exact optimum, speeds.

- ``tour_over_optimal``: mean ratio of :func:`plan_route`'s open-path length (default call, no rng) to
  Held-Karp's exact optimum, on a fixed seeded set of 100 instances (20 with ``quick``) with n = 12
  targets: half Euclidean (points in a 20 m square), half grid-path metrics (path lengths on a random
  cluttered 8 x 8 m map).
  ``tour_worst_over_optimal`` is the worst instance, ``tour_nn_over_optimal`` the nearest-neighbour
  start alone (what the local search improves on), ``tour_rng_over_optimal`` the same with an rng and
  8 random restarts.
- ``tour_ms_n12`` / ``held_karp_ms_n12``: mean time of plan_route and of the exact DP at n = 12.
- ``path_graph_build_ms_400``: building :class:`GridGraph` for a 400 x 400 map of rooms and doors;
  ``dijkstra_ms_400_30_sources``: one 30-source distance query on it; ``path_graph_nodes_400`` its size.
- ``astar_ms_400_pair`` / ``graph_path_ms_400_pair``: one long connected pair (about 28 m of path
  through eight doors) by Python A* and by the graph;
  ``path_to_ms_400``: the same pair by :meth:`GridGraph.path_to` (growing limit).
  ``path_cells_ms_400_near`` / ``path_to_ms_400_near``: 20 pairs 1-3 m apart (a robot's next target),
  full search against growing limit.

On env_a's ground truth (400 x 400 cells, robot radius 0.25 m), the route's distance matrix for 15
traversable points (fixed seed): ``pairwise_ms_400_15`` exact (one whole-map Dijkstra per point),
``coarse_pairwise_ms_400_15`` by :func:`coarse_pairwise_path_lengths` (factor 2, building its lattice
included), ``coarse_pairwise_speedup`` their ratio; ``coarse_pairwise_max_rel_error`` and
``coarse_pairwise_max_excess_m`` the worst (coarse - exact) / exact and coarse - exact over the pairs
(coarse is never shorter), ``coarse_pairwise_same_inf`` whether both have inf at the same pairs.

The closest frontier on env_a's ground truth with everything east of x = 16 m unknown and the robot
near (15, 12) m: ``closest_frontier_ms_env_a_full`` with every path length (``all_lengths=True``),
``closest_frontier_ms_env_a_limited`` with the search stopped once it proves the closest
(``all_lengths=False``, the same choice).
"""

from __future__ import annotations

import time

import numpy as np
from scipy import ndimage

from planner.core.frontiers import FrontierMemory, choose_exploration_target
from planner.core.paths import (
    GridGraph,
    astar_path,
    coarse_pairwise_path_lengths,
    pairwise_path_lengths,
)
from planner.core.tour import (
    held_karp_open_path,
    nearest_neighbour_order,
    open_path_length,
    plan_route,
)
from planner.core.traversability import snap_to_traversable, traversable_mask
from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.params import Params
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.loaders import load_world

N_TARGETS = 12


def _euclidean_instance(rng: np.random.Generator, n: int) -> np.ndarray:
    pts = rng.uniform(0.0, 20.0, size=(n + 1, 2))
    return np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))


def _cluttered_mask(rng: np.random.Generator, size: int) -> np.ndarray:
    mask = np.ones((size, size), dtype=bool)
    mask[[0, -1], :] = False
    mask[:, [0, -1]] = False
    for _ in range(18):
        h, w = rng.integers(4, size // 4, size=2)
        r, c = rng.integers(1, size - 1, size=2)
        mask[r : r + h, c : c + w] = False
    return mask


def _grid_instance(rng: np.random.Generator, n: int) -> np.ndarray:
    size = 160
    spec = GridSpec(0.05, 0.0, 0.0, size, size)
    while True:
        mask = _cluttered_mask(rng, size)
        labels, count = ndimage.label(mask, structure=np.ones((3, 3)))
        if count == 0:
            continue
        biggest = np.argmax(np.bincount(labels.ravel())[1:]) + 1
        cells = np.argwhere(labels == biggest)
        if cells.shape[0] >= 2000:
            break
    # The 8-connected components of label() over-approximate the graph's (no corner cutting);
    # keep only points the graph connects to the first one.
    graph = GridGraph(mask, spec)
    pick = cells[rng.choice(cells.shape[0], size=4 * (n + 1), replace=False)]
    reach = np.isfinite(graph.distances_from(pick[:1])[0][pick[:, 0], pick[:, 1]])
    pts = pick[reach][: n + 1]
    if pts.shape[0] < n + 1:
        return _grid_instance(rng, n)
    return pairwise_path_lengths(graph, pts)


def _rooms_mask(size: int) -> np.ndarray:
    """Rooms of 80 x 80 cells (4 m at 0.05 m) with 3-cell walls and 20-cell doors."""
    mask = np.ones((size, size), dtype=bool)
    for k in range(40, size, 80):
        mask[k : k + 3, :] = False
        mask[:, k : k + 3] = False
    for k in range(40, size, 80):
        for j in range(10, size, 80):
            mask[k : k + 3, j : j + 20] = True
            mask[j : j + 20, k : k + 3] = True
    mask[[0, -1], :] = False
    mask[:, [0, -1]] = False
    return mask


def _ms(fn, repeats: int) -> float:
    best = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best.append(time.perf_counter() - t0)
    return float(np.mean(best) * 1e3)


def _near_pairs(graph: GridGraph, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """``count`` pairs of connected cells 1-3 m apart (straight line)."""
    res = graph.spec.resolution_m
    labels = graph.component_labels
    pairs = []
    while len(pairs) < count:
        a, b = graph.cells_rc[rng.integers(graph.n_nodes, size=2)]
        if 1.0 <= np.hypot(*(a - b)) * res <= 3.0 and labels[tuple(a)] == labels[tuple(b)]:
            pairs.append(np.stack([a, b]))
    return pairs


def _env_a_figures(repeats: int) -> dict:
    params = Params()
    world = load_world("env_a")
    gt = ground_truth_grid(world, params.grid_resolution_m, params.lidar_height_m)
    trav = traversable_mask(gt, params.robot_radius_m)
    graph = GridGraph(trav, gt.spec)
    rng = np.random.default_rng(15)
    points = graph.cells_rc[rng.choice(graph.n_nodes, size=15, replace=False)]
    exact_ms = _ms(lambda: pairwise_path_lengths(graph, points), repeats)
    coarse_ms = _ms(lambda: coarse_pairwise_path_lengths(trav, gt.spec, points), repeats)
    exact = pairwise_path_lengths(graph, points)
    coarse = coarse_pairwise_path_lengths(trav, gt.spec, points)
    pair = np.isfinite(exact) & (exact > 0)

    # Mid-exploration: everything east of x = 16 m unknown, the robot 1 m short of that frontier.
    cells = gt.cells.copy()
    cells[:, int(gt.spec.world_to_cell(np.array([16.0, 0.0]))[1]) :] = Cell.UNKNOWN
    half = OccupancyGrid(gt.spec, cells)
    half_trav = traversable_mask(half, params.robot_radius_m)
    half_graph = GridGraph(half_trav, gt.spec)
    robot_rc = snap_to_traversable(half_trav, gt.spec.world_to_cell(np.array([15.0, 12.0])), 40)

    def choose(all_lengths: bool):
        return choose_exploration_target(
            half,
            half_graph,
            robot_rc,
            FrontierMemory(),
            cluster_distance_m=params.frontier_cluster_distance_m,
            min_cluster_size=params.frontier_min_cluster_size,
            snap_distance_m=params.frontier_snap_distance_m,
            robot_radius_m=params.robot_radius_m,
            all_lengths=all_lengths,
        )

    full, limited = choose(True), choose(False)
    same = full.cluster is not None and limited.target_rc.tolist() == full.target_rc.tolist()
    return {
        "pairwise_ms_400_15": exact_ms,
        "coarse_pairwise_ms_400_15": coarse_ms,
        "coarse_pairwise_speedup": exact_ms / coarse_ms,
        "coarse_pairwise_max_rel_error": float(np.max((coarse[pair] - exact[pair]) / exact[pair])),
        "coarse_pairwise_max_excess_m": float(np.max(coarse[pair] - exact[pair])),
        "coarse_pairwise_same_inf": bool(np.array_equal(np.isinf(coarse), np.isinf(exact))),
        "closest_frontier_ms_env_a_full": _ms(lambda: choose(True), repeats),
        "closest_frontier_ms_env_a_limited": _ms(lambda: choose(False), repeats),
        "closest_frontier_same_choice": bool(same),
        "closest_frontier_search_limit_m": limited.search_limit_m,
    }


def run(quick: bool) -> dict:
    rng = np.random.default_rng(20240611)
    instances = 20 if quick else 100
    mats = [_euclidean_instance(rng, N_TARGETS) for _ in range(instances // 2)]
    mats += [_grid_instance(rng, N_TARGETS) for _ in range(instances - instances // 2)]

    ratios, nn_ratios, rng_ratios, route_ms, exact_ms = [], [], [], [], []
    for k, dist in enumerate(mats):
        t0 = time.perf_counter()
        exact = held_karp_open_path(dist)[1]
        exact_ms.append((time.perf_counter() - t0) * 1e3)
        t0 = time.perf_counter()
        route = plan_route(dist)
        route_ms.append((time.perf_counter() - t0) * 1e3)
        ratios.append(route.length_m / exact)
        nn_ratios.append(open_path_length(dist, nearest_neighbour_order(dist)) / exact)
        rng_ratios.append(
            plan_route(dist, np.random.default_rng(k), random_starts=8).length_m / exact
        )

    size = 400
    spec = GridSpec(0.05, 0.0, 0.0, size, size)
    mask = _rooms_mask(size)
    repeats = 1 if quick else 3
    build_ms = _ms(lambda: GridGraph(mask, spec), repeats)
    graph = GridGraph(mask, spec)
    sources = graph.cells_rc[np.random.default_rng(7).choice(graph.n_nodes, size=30, replace=False)]
    dijkstra_ms = _ms(lambda: graph.node_distances_from(sources), repeats)
    # Corner to far room (the corner room beyond the last walls has no door, so not size - 6).
    a, b = np.array([5, 5]), np.array([size - 45, size - 45])
    astar_ms = _ms(lambda: astar_path(mask, spec, a, b), repeats)
    graph_path_ms = _ms(lambda: graph.path_cells(a, b), repeats)
    path_to_ms = _ms(lambda: graph.path_to(a, b), repeats)
    near = _near_pairs(graph, np.random.default_rng(3), 20)
    near_cells_ms = _ms(lambda: [graph.path_cells(p, q) for p, q in near], repeats) / len(near)
    near_to_ms = _ms(lambda: [graph.path_to(p, q) for p, q in near], repeats) / len(near)

    return {
        "tour_over_optimal": float(np.mean(ratios)),
        "tour_worst_over_optimal": float(np.max(ratios)),
        "tour_nn_over_optimal": float(np.mean(nn_ratios)),
        "tour_rng_over_optimal": float(np.mean(rng_ratios)),
        "tour_instances": len(mats),
        "tour_ms_n12": float(np.mean(route_ms)),
        "held_karp_ms_n12": float(np.mean(exact_ms)),
        "path_graph_nodes_400": graph.n_nodes,
        "path_graph_build_ms_400": build_ms,
        "dijkstra_ms_400_30_sources": dijkstra_ms,
        "astar_ms_400_pair": astar_ms,
        "graph_path_ms_400_pair": graph_path_ms,
        "path_to_ms_400": path_to_ms,
        "path_cells_ms_400_near": near_cells_ms,
        "path_to_ms_400_near": near_to_ms,
        **_env_a_figures(repeats),
    }
