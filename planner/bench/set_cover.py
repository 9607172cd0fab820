"""Viewpoint selection figures (paper Sec. II-C): greedy set cover against the exact ILP, and GHEC.

Instances are GHEC's own: on a fixed, seeded set of random office floor plans (rooms split by walls
with doors, desks and shelves along the walls; :func:`random_floor_plan`), the informative region
(II-B), the real coverage model (II-C-2), the junction candidates (II-C-1) and the first GHEC pool
(candidates plus as many auxiliary candidates sampled from their coverage map, II-C-3). Each instance
is the set cover of that pool over the informative region at ``coverage_threshold``.

- ``set_cover_greedy_over_ilp``: mean ratio of greedy's viewpoint count to the ILP optimum (aim
  <= 1.15); ``set_cover_greedy_over_ilp_worst`` the worst instance; ``set_cover_instances`` how many
  (20, 5 with ``quick``); ``set_cover_ilp_not_optimal`` how many ILP solves hit their time limit
  (those ratios are against the best solution found, not a proven optimum).
- ``set_cover_sets_mean`` / ``set_cover_cells_mean``: pool size and informative cells per instance;
  ``set_cover_greedy_ms_mean`` / ``set_cover_ilp_ms_mean``: solve times (reduction included).
- ``candidates_mean``, ``candidate_rounds_mean``, ``candidates_covered_mean``: the candidates (II-C-1).
- ``ghec_iterations_mean``, ``ghec_converged_share``, ``ghec_viewpoints_mean``, ``ghec_s_mean``,
  ``ghec_covered_mean``: full GHEC runs with the greedy solver and the default Params.
"""

from __future__ import annotations

import time

import numpy as np

from planner.core.candidates import observation_candidates
from planner.core.coverage import CoverageModel, SensorModel
from planner.core.ghec import solve_ghec
from planner.core.informative import informative_region
from planner.core.set_cover import (
    greedy_on_instance,
    ilp_on_instance,
    reduce_instance,
)
from planner.core.traversability import traversable_mask
from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.params import Params

#: Seed of the first instance; instance k uses SEED + k.
SEED = 20240
ILP_TIME_LIMIT_S = 20.0


def random_floor_plan(
    rng: np.random.Generator,
    width_m: float = 12.0,
    height_m: float = 10.0,
    resolution_m: float = 0.05,
    min_room_m: float = 2.5,
    wall_m: float = 0.1,
    door_m: float = 0.9,
) -> OccupancyGrid:
    """A random office floor: the outline split recursively into rooms, one door per split wall.

    Rooms smaller than ``min_room_m`` are not split further; up to two desks or shelves (0.6-1.4 m long,
    0.4-0.7 m deep) stand against random walls of each room. Everything is FREE or OCCUPIED.

    Args:
        rng: the only source of randomness.
        width_m, height_m: outline, metres.
        resolution_m: cell size, metres.
        min_room_m: smallest room side, metres.
        wall_m, door_m: wall thickness and door width, metres.
    Returns:
        The grid, origin (0, 0).
    """
    spec = GridSpec.covering((0.0, 0.0), (width_m, height_m), resolution_m)
    occupied = np.ones(spec.shape, dtype=bool)
    wall = max(1, round(wall_m / resolution_m))
    door = max(1, round(door_m / resolution_m))
    min_room = round(min_room_m / resolution_m)
    rooms: list[tuple[int, int, int, int]] = []

    def split(r0: int, r1: int, c0: int, c1: int, depth: int) -> None:
        h, w = r1 - r0, c1 - c0
        can_r, can_c = h >= 2 * min_room + wall, w >= 2 * min_room + wall
        if depth == 0 or not (can_r or can_c) or rng.random() < 0.1:
            occupied[r0:r1, c0:c1] = False
            rooms.append((r0, r1, c0, c1))
            return
        across_rows = can_r and (not can_c or (h > w if rng.random() < 0.8 else rng.random() < 0.5))
        if across_rows:
            cut = int(rng.integers(r0 + min_room, r1 - min_room - wall + 1))
            split(r0, cut, c0, c1, depth - 1)
            split(cut + wall, r1, c0, c1, depth - 1)
            d = int(rng.integers(c0 + 2, max(c0 + 3, c1 - door - 2)))
            occupied[cut : cut + wall, d : d + door] = False
        else:
            cut = int(rng.integers(c0 + min_room, c1 - min_room - wall + 1))
            split(r0, r1, c0, cut, depth - 1)
            split(r0, r1, cut + wall, c1, depth - 1)
            d = int(rng.integers(r0 + 2, max(r0 + 3, r1 - door - 2)))
            occupied[d : d + door, cut : cut + wall] = False

    split(wall, spec.rows - wall, wall, spec.cols - wall, depth=3)
    for r0, r1, c0, c1 in rooms:
        for _ in range(int(rng.integers(0, 3))):
            length = round(rng.uniform(0.6, 1.4) / resolution_m)
            depth = round(rng.uniform(0.4, 0.7) / resolution_m)
            side = int(rng.integers(4))
            along = (c1 - c0) if side < 2 else (r1 - r0)
            if along <= length + 4:
                continue
            start = int(rng.integers(2, along - length - 2))
            if side == 0:
                occupied[r0 : r0 + depth, c0 + start : c0 + start + length] = True
            elif side == 1:
                occupied[r1 - depth : r1, c0 + start : c0 + start + length] = True
            elif side == 2:
                occupied[r0 + start : r0 + start + length, c0 : c0 + depth] = True
            else:
                occupied[r0 + start : r0 + start + length, c1 - depth : c1] = True
    cells = np.where(occupied, np.uint8(Cell.OCCUPIED), np.uint8(Cell.FREE))
    return OccupancyGrid(spec, cells)


def run(quick: bool) -> dict:
    params = Params()
    n = 5 if quick else 20
    ratios, greedy_ms, ilp_ms, n_sets, n_cells = [], [], [], [], []
    not_optimal = 0
    cand_n, cand_rounds, cand_cov = [], [], []
    ghec_it, ghec_conv, ghec_vp, ghec_s, ghec_cov = [], [], [], [], []
    for k in range(n):
        grid = random_floor_plan(np.random.default_rng(SEED + k))
        region = informative_region(grid, params.informative_distance_m)
        model = CoverageModel(grid, region, SensorModel.from_params(params))
        traversable = traversable_mask(grid, params.robot_radius_m)
        samples = grid.spec.cell_to_world(np.argwhere(traversable))
        cand = observation_candidates(
            grid,
            region.mask,
            model.covered_many,
            params.coverage_threshold,
            params.junction_max_rounds,
            traversable,
        )
        cand_n.append(len(cand.candidates_xy_m))
        cand_rounds.append(cand.rounds)
        cand_cov.append(cand.covered_fraction)

        # The first GHEC pool: the candidates and the auxiliary candidates of GHEC's first iteration.
        first = solve_ghec(
            cand.candidates_xy_m, region.mask, model.covered_many, samples,
            params.coverage_threshold, np.random.default_rng(SEED + k), spec=grid.spec,
            max_iterations=1,
        )  # fmt: skip
        pool = np.concatenate([cand.candidates_xy_m, first.aux_candidates_xy_m])
        sets = model.covered_many(pool)
        universe = np.flatnonzero(region.mask)
        t0 = time.perf_counter()
        greedy = greedy_on_instance(reduce_instance(sets, universe, params.coverage_threshold))
        t1 = time.perf_counter()
        exact = ilp_on_instance(
            reduce_instance(sets, universe, params.coverage_threshold), ILP_TIME_LIMIT_S
        )
        t2 = time.perf_counter()
        ratios.append(len(greedy) / len(exact.chosen))
        not_optimal += not exact.proven_optimal
        greedy_ms.append(1e3 * (t1 - t0))
        ilp_ms.append(1e3 * (t2 - t1))
        n_sets.append(len(sets))
        n_cells.append(universe.size)

        t0 = time.perf_counter()
        full = solve_ghec(
            cand.candidates_xy_m, region.mask, model.covered_many, samples,
            params.coverage_threshold, np.random.default_rng(SEED + k), spec=grid.spec,
            solver="greedy", hausdorff_tolerance_m=params.ghec_hausdorff_tolerance_m,
            max_iterations=params.ghec_max_iterations,
        )  # fmt: skip
        ghec_s.append(time.perf_counter() - t0)
        ghec_it.append(full.iterations)
        ghec_conv.append(full.stop_reason.startswith("converged"))
        ghec_vp.append(len(full.viewpoints_xy_m))
        ghec_cov.append(full.covered_fraction)

    def mean(xs: list) -> float:
        return round(float(np.mean(xs)), 4)

    return {
        "set_cover_greedy_over_ilp": mean(ratios),
        "set_cover_greedy_over_ilp_worst": round(float(np.max(ratios)), 4),
        "set_cover_instances": n,
        "set_cover_ilp_not_optimal": not_optimal,
        "set_cover_sets_mean": mean(n_sets),
        "set_cover_cells_mean": mean(n_cells),
        "set_cover_greedy_ms_mean": mean(greedy_ms),
        "set_cover_ilp_ms_mean": mean(ilp_ms),
        "candidates_mean": mean(cand_n),
        "candidate_rounds_mean": mean(cand_rounds),
        "candidates_covered_mean": mean(cand_cov),
        "ghec_iterations_mean": mean(ghec_it),
        "ghec_converged_share": mean(ghec_conv),
        "ghec_viewpoints_mean": mean(ghec_vp),
        "ghec_covered_mean": mean(ghec_cov),
        "ghec_s_mean": mean(ghec_s),
    }
