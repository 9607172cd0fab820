"""Benchmark of the viewpoint coverage model (Sec. II-C-2) against the straightforward reference.

On the complete map of ``env_a`` (its ground truth at the LIDAR height, 20 m x 20 m at 0.05 m =
400 x 400 cells), with the paper's sensor (0.5-8 m, 7 x 57 deg, 80 deg incidence) and the 1 m
informative band:

* ``coverage_ms_per_viewpoint``: :meth:`CoverageModel.covered` on ~200 viewpoints sampled on free
  cells with ``np.random.default_rng(0)`` (model construction excluded, it is reported separately);
* ``coverage_reference_ms_per_viewpoint``: :func:`reference_covered` on a subset of those viewpoints;
* ``coverage_speedup``: the ratio of the two, measured in the same process;
* ``coverage_agreement_jaccard``: |fast & ref| / |fast | ref| over the cells of the subset (1.0 = equal);
* ``coverage_model_build_ms`` (tables, once per map) and ``coverage_cells_per_viewpoint``.

:func:`procedural_office_grid` makes office-like maps of any size for tests that need realistic clutter
without the simulator.
"""

from __future__ import annotations

import time

import numpy as np

from planner.core.coverage import CoverageModel, SensorModel
from planner.core.coverage_reference import reference_covered
from planner.core.informative import informative_region
from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.params import Params
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.loaders import load_world


def procedural_office_grid(
    rng: np.random.Generator, size_m: float = 20.0, resolution_m: float = 0.05
) -> OccupancyGrid:
    """A complete office-like map: rooms off a corridor, 0.15 m walls, doorways, furniture, unknown outside.

    Returns a ``size_m`` square :class:`OccupancyGrid` (origin 0, 0) with the building inset 0.5 m.
    """
    n = round(size_m / resolution_m)
    cells = np.full((n, n), Cell.UNKNOWN, dtype=np.uint8)

    def cell(v_m: float) -> int:
        return round(v_m / resolution_m)

    lo, hi = cell(0.5), cell(size_m - 0.5)
    wall = max(2, cell(0.15))
    cells[lo:hi, lo:hi] = Cell.OCCUPIED
    cells[lo + wall : hi - wall, lo + wall : hi - wall] = Cell.FREE
    # A corridor along the middle (y), rooms on both sides split by cross walls at random widths.
    mid = n // 2
    corridor_half = cell(0.9)
    for y0 in (mid - corridor_half - wall, mid + corridor_half):
        cells[y0 : y0 + wall, lo:hi] = Cell.OCCUPIED
    door = cell(0.9)
    for side in (0, 1):
        y_lo, y_hi = (
            (lo, mid - corridor_half - wall) if side == 0 else (mid + corridor_half + wall, hi)
        )
        x = lo
        while True:
            x += cell(rng.uniform(3.0, 6.0))
            room_x_hi = min(x, hi - wall)
            # Doorway from this room to the corridor.
            dx = int(rng.integers(cell(0.5), max(cell(0.6), room_x_hi - x + cell(3.0) - door)))
            door_x = max(lo + wall + 1, room_x_hi - cell(3.0)) + dx % max(1, cell(2.0))
            y_door = y_hi - wall if side == 0 else y_lo - wall
            cells[y_door : y_door + wall, door_x : door_x + door] = Cell.FREE
            if x >= hi - wall - cell(2.0):
                break
            cells[y_lo:y_hi, x : x + wall] = Cell.OCCUPIED
            # Furniture along the room's walls (desks, shelves) and one free-standing table.
            for _ in range(int(rng.integers(2, 5))):
                w, d = cell(rng.uniform(0.8, 1.8)), cell(rng.uniform(0.4, 0.8))
                if rng.random() < 0.5:
                    fx = int(rng.integers(x - cell(5.5), x - w))
                    fy = y_lo + wall if rng.random() < 0.5 else y_hi - wall - d
                    cells[fy : fy + d, max(lo, fx) : max(lo, fx) + w] = Cell.OCCUPIED
                else:
                    fy = int(rng.integers(y_lo + wall, max(y_lo + wall + 1, y_hi - wall - w)))
                    cells[fy : fy + w, x - d : x] = Cell.OCCUPIED
            tx = int(rng.integers(max(lo, x - cell(4.0)), x - cell(1.5)))
            ty = int(rng.integers(y_lo + cell(1.5), max(y_lo + cell(1.6), y_hi - cell(2.0))))
            cells[ty : ty + cell(0.8), tx : tx + cell(1.2)] = Cell.OCCUPIED
            x += wall
    return OccupancyGrid(GridSpec(resolution_m, 0.0, 0.0, n, n), cells)


def env_a_complete_map(params: Params) -> OccupancyGrid:
    """The complete map of the bundled ``env_a``: its ground truth at the LIDAR height (FREE/OCCUPIED)."""
    world = load_world("env_a")
    return ground_truth_grid(world, params.grid_resolution_m, params.lidar_height_m)


def run(quick: bool) -> dict:
    params = Params()
    grid = env_a_complete_map(params)
    region = informative_region(grid, params.informative_distance_m)
    sensor = SensorModel.from_params(params)

    t0 = time.perf_counter()
    model = CoverageModel(grid, region, sensor)
    build_ms = (time.perf_counter() - t0) * 1e3

    rng = np.random.default_rng(0)
    free_rc = np.argwhere(grid.free)
    n_fast, n_ref = (50, 3) if quick else (200, 20)
    pick = rng.choice(len(free_rc), size=n_fast, replace=False)
    viewpoints = grid.spec.cell_to_world(free_rc[pick])

    model.covered(viewpoints[0])  # warm caches before timing
    t0 = time.perf_counter()
    fast = model.covered_many(viewpoints)
    fast_ms = (time.perf_counter() - t0) * 1e3 / n_fast

    t0 = time.perf_counter()
    ref = [reference_covered(grid, region, sensor, v) for v in viewpoints[:n_ref]]
    ref_ms = (time.perf_counter() - t0) * 1e3 / n_ref

    inter = sum(np.intersect1d(a, b).size for a, b in zip(fast[:n_ref], ref, strict=True))
    union = sum(np.union1d(a, b).size for a, b in zip(fast[:n_ref], ref, strict=True))
    return {
        "coverage_ms_per_viewpoint": round(fast_ms, 4),
        "coverage_reference_ms_per_viewpoint": round(ref_ms, 2),
        "coverage_speedup": round(ref_ms / fast_ms, 1),
        "coverage_agreement_jaccard": 1.0 if union == 0 else inter / union,
        "coverage_model_build_ms": round(build_ms, 2),
        "coverage_cells_per_viewpoint": round(float(np.mean([s.size for s in fast])), 1),
    }
