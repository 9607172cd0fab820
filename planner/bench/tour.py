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
- ``astar_ms_400_pair`` / ``graph_path_ms_400_pair``: one long pair by Python A* and by the graph.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import ndimage

from planner.core.paths import GridGraph, astar_path, pairwise_path_lengths
from planner.core.tour import (
    held_karp_open_path,
    nearest_neighbour_order,
    open_path_length,
    plan_route,
)
from planner.grid import GridSpec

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
    a, b = np.array([5, 5]), np.array([size - 6, size - 6])
    astar_ms = _ms(lambda: astar_path(mask, spec, a, b), repeats)
    graph_path_ms = _ms(lambda: graph.path_cells(a, b), repeats)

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
    }
