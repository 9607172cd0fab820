"""GHEC: the Generalized Hybrid Evolutionary Coverage solver for observation viewpoints (Sec. II-C-3).

The paper (after its ref. [18], Figs. 7-8) refines the viewpoint candidates ``V'_o-can`` (junctions,
:mod:`planner.core.candidates`) into few viewpoints that see the informative region:

1. Build the coverage map of the current candidates: how many of them see each target cell.
2. Sample auxiliary candidates ``V'_o-aux``, as many as there are candidates, "based on the distribution
   function of the coverage region": brighter (more often seen) regions are more likely.
3. Solve the set cover over ``V'_o-can ∪ V'_o-aux`` to ``coverage_threshold`` of the target cells
   (greedy, the paper's choice, or the exact ILP; :mod:`planner.core.set_cover`). The chosen sets are
   the current viewpoints ``V'_o``.
4. Rebuild the coverage map from ``V'_o``, sample new auxiliary candidates from it, solve again over
   ``V'_o ∪ V_o-aux``, and repeat until the Hausdorff distance between successive solutions is below
   ``hausdorff_tolerance_m`` or ``max_iterations`` solves have run.

Choices where the paper is brief (all documented here and parameters of :func:`solve_ghec`):

* **Sampling distribution.** The coverage map counts, per target cell, the viewpoints of the current
  pool that see it. Auxiliary candidates are drawn from ``sample_space_xy`` (the caller's traversable,
  reachable free cells), without replacement and never on a position already in the pool. Position
  ``s`` is drawn with probability proportional to ``m(s) + floor * max(m)``, where ``m(s)`` is the
  mean of the coverage map over the square window of half-width ``sampling_window_m`` centred on
  ``s``'s cell: target cells lie along the walls and viewpoints do not, so a window is needed to carry
  the map's brightness onto the free space from which the robot observes. The floor (default 1 % of
  the brightest) keeps every position possible; with an all-dark map the draw is uniform.
* **How many.** Every iteration samples as many auxiliary candidates as the call was given candidates
  (fewer if the sample space runs out).
* **Order of the pool.** The pool lists the carried-over candidates before the new samples and both
  solvers break ties towards lower indices, so an equally good new sample never displaces an existing
  viewpoint: solutions settle, and the Hausdorff test can see them settle.
* **Coverage threshold** is over the target cells that some set in the pool can see (see
  :mod:`planner.core.set_cover`); :attr:`GhecResult.covered_fraction` reports the share of *all*
  target cells the viewpoints see.

Randomness comes only from the ``rng`` argument: a seed gives the same viewpoints.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from scipy.spatial.distance import directed_hausdorff

from planner.core.set_cover import (
    greedy_on_instance,
    ilp_on_instance,
    reduce_instance,
    required_count,
)
from planner.grid import GridSpec

CoverFunction = Callable[[np.ndarray], list[np.ndarray]]


@dataclass(frozen=True)
class GhecResult:
    """Viewpoints chosen by :func:`solve_ghec`.

    Attributes:
        viewpoints_xy_m: (K, 2) float64 (x, y) world frame, metres: the final solution ``V_o``, each a
            row of the input candidates or of the sample space.
        aux_candidates_xy_m: (A, 2) float64 the auxiliary candidates sampled in the last iteration.
        coverage_count: (rows, cols) uint16, per target cell, how many members of the last iteration's
            candidate pool (previous viewpoints plus the last auxiliary candidates) see it; 0 elsewhere.
        covered_fraction: share of all target cells seen by at least one viewpoint.
        coverable_fraction: share of all target cells seen by at least one member of the last pool (the
            set cover reaches the threshold of these).
        iterations: set cover solves run.
        viewpoint_counts: (iterations,) number of viewpoints each solve chose.
        stop_reason: why it stopped, with numbers.
    """

    viewpoints_xy_m: np.ndarray
    aux_candidates_xy_m: np.ndarray
    coverage_count: np.ndarray
    covered_fraction: float
    coverable_fraction: float
    iterations: int
    viewpoint_counts: tuple[int, ...]
    stop_reason: str


def solve_ghec(
    candidates_xy_m: np.ndarray,
    target_mask: np.ndarray,
    cover: CoverFunction,
    sample_space_xy: np.ndarray,
    coverage_threshold: float,
    rng: np.random.Generator,
    *,
    spec: GridSpec,
    solver: Literal["greedy", "ilp"] = "greedy",
    hausdorff_tolerance_m: float = 0.25,
    max_iterations: int = 10,
    sampling_window_m: float = 1.0,
    sampling_floor: float = 0.01,
    ilp_time_limit_s: float = 10.0,
    threshold_of: Literal["coverable", "all"] = "coverable",
) -> GhecResult:
    """Choose observation viewpoints by GHEC (module docstring).

    Args:
        candidates_xy_m: (N, 2) (x, y) world frame, metres: the initial candidates ``V'_o-can``.
        target_mask: (rows, cols) bool on ``spec``: the cells to see (the unobserved informative region).
        cover: maps (P, 2) viewpoints (x, y) metres to P int arrays of the flat cell indices (row-major
            on ``spec``) each one sees, e.g. ``CoverageModel.covered_many``. Cells outside
            ``target_mask`` are ignored.
        sample_space_xy: (M, 2) (x, y) metres, positions auxiliary candidates may be drawn from (the
            centres of traversable, reachable free cells); all inside the grid.
        coverage_threshold: th_c, share of the coverable target cells to cover, in (0, 1].
        rng: the only source of randomness.
        spec: the grid of ``target_mask`` and of the flat indices ``cover`` returns.
        solver: "greedy" (the paper's) or "ilp" (exact, time-limited per solve).
        hausdorff_tolerance_m: stop when successive solutions are closer than this, metres.
        max_iterations: cap on set cover solves, >= 1.
        sampling_window_m: half-width of the window that spreads the coverage map onto the sample
            space, metres (module docstring).
        sampling_floor: probability floor as a share of the brightest window, >= 0.
        ilp_time_limit_s: time limit of each ILP solve, seconds.
        threshold_of: "coverable" counts the threshold over the target cells some evaluated position
            sees (the default); "all" over every target cell, capped at what the pool can see. A
            mission uses "all": its th_c is a share of the whole informative region (II-C-1), and
            planning to 95 % of the coverable 99 % leaves it short and forces an extra trip.
    Returns:
        The :class:`GhecResult`.
    Raises:
        ValueError: a malformed array or an out-of-range parameter, named in the message.
    """
    cand = _points(candidates_xy_m, "candidates_xy_m")
    samples = _points(sample_space_xy, "sample_space_xy")
    target_mask = np.asarray(target_mask)
    if target_mask.shape != spec.shape or target_mask.dtype != np.bool_:
        raise ValueError(
            f"target_mask must be a bool array of the grid's shape {spec.shape}, got {target_mask.shape} {target_mask.dtype}"
        )
    if threshold_of not in ("coverable", "all"):
        raise ValueError(f"threshold_of must be 'coverable' or 'all', got {threshold_of!r}")
    if not (0.0 < coverage_threshold <= 1.0):
        raise ValueError(f"coverage_threshold must be in (0, 1], got {coverage_threshold}")
    if solver not in ("greedy", "ilp"):
        raise ValueError(f"solver must be 'greedy' or 'ilp', got {solver!r}")
    if not (np.isfinite(hausdorff_tolerance_m) and hausdorff_tolerance_m > 0):
        raise ValueError(f"hausdorff_tolerance_m must be positive, got {hausdorff_tolerance_m}")
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations}")
    if not (np.isfinite(sampling_window_m) and sampling_window_m >= 0):
        raise ValueError(f"sampling_window_m must be >= 0, got {sampling_window_m}")
    if not (np.isfinite(sampling_floor) and sampling_floor >= 0):
        raise ValueError(f"sampling_floor must be >= 0, got {sampling_floor}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    sample_rc = spec.world_to_cell(samples)
    if samples.shape[0] and not spec.contains(sample_rc).all():
        bad = samples[~spec.contains(sample_rc)][0]
        raise ValueError(f"sample_space_xy has a position outside the grid: {bad.tolist()}")
    sample_flat = sample_rc[:, 0] * spec.cols + sample_rc[:, 1]

    universe = np.flatnonzero(target_mask)
    empty = np.zeros((0, 2), dtype=np.float64)
    zero_map = np.zeros(spec.shape, dtype=np.uint16)
    if universe.size == 0:
        return GhecResult(
            empty, empty, zero_map, 1.0, 1.0, 0, (), "nothing to cover: no target cells"
        )
    if cand.shape[0] == 0:
        return GhecResult(empty, empty, zero_map, 0.0, 0.0, 0, (), "no candidates to start from")

    coverage: dict[tuple[float, float], np.ndarray] = {}
    seen_ever = np.zeros(spec.rows * spec.cols, dtype=bool)

    def sets_of(points: np.ndarray) -> list[np.ndarray]:
        todo = [p for p in map(_key, points) if p not in coverage]
        if todo:
            got = cover(np.array(todo, dtype=np.float64))
            if len(got) != len(todo):
                raise ValueError(f"cover returned {len(got)} sets for {len(todo)} viewpoints")
            for p, cells in zip(todo, got, strict=True):
                cells = np.asarray(cells, dtype=np.int64)
                if cells.size and (cells.min() < 0 or cells.max() >= seen_ever.size):
                    raise ValueError(
                        f"cover returned a cell index outside the grid for viewpoint {p}"
                    )
                coverage[p] = cells[target_mask.ravel()[cells]] if cells.size else cells
                seen_ever[coverage[p]] = True
        return [coverage[_key(p)] for p in points]

    n_aux = cand.shape[0]
    window_px = round(sampling_window_m / spec.resolution_m)
    pool = _unique_rows(cand)
    previous: np.ndarray | None = None
    counts: list[int] = []
    solutions: list[tuple[np.ndarray, int, int]] = []  # (viewpoints, cells covered, cells required)
    not_optimal = 0
    hausdorff_m = np.inf
    converged = False
    aux = empty
    pool_all = pool
    chosen_xy = empty
    for _ in range(int(max_iterations)):
        count_map = _count_map(sets_of(pool), spec)
        aux = _sample(
            count_map, samples, sample_flat, pool, spec, n_aux, window_px, sampling_floor, rng
        )
        pool_all = np.concatenate([pool, aux]) if aux.size else pool
        pool_sets = sets_of(pool_all)
        # The threshold counts over every target cell any evaluated position has seen, so coverage
        # cannot drift down as candidates leave the pool; the pool can always reach it, because it
        # holds the previous solution and the new samples that saw the newly counted cells.
        n_seen = int(np.count_nonzero(seen_ever))
        in_pool = np.zeros(seen_ever.size, dtype=bool)
        for cells in pool_sets:
            in_pool[cells] = True
        n_pool = int(np.count_nonzero(in_pool))
        base = universe.size if threshold_of == "all" else n_seen
        required = min(required_count(coverage_threshold, base), n_pool)
        instance = reduce_instance(pool_sets, universe, coverage_threshold, required=required)
        if solver == "greedy":
            chosen = greedy_on_instance(instance)
        else:
            result = ilp_on_instance(instance, ilp_time_limit_s)
            chosen = result.chosen
            not_optimal += not result.proven_optimal
        chosen_xy = pool_all[chosen]
        counts.append(len(chosen))
        solutions.append((chosen_xy, _covered_count(sets_of(chosen_xy), seen_ever.size), required))
        if previous is not None:
            hausdorff_m = _hausdorff(chosen_xy, previous)
            if hausdorff_m < hausdorff_tolerance_m:
                converged = True
                break
        previous = chosen_xy
        pool = chosen_xy

    smallest_note = ""
    if not converged and solutions:
        # At the cap the last solution is one of a sequence that keeps moving; any earlier one that
        # covers what the last one had to is as good an answer, so the smallest of those is returned.
        last_required = solutions[-1][2]
        fit = [i for i, (xy, got, _) in enumerate(solutions) if got >= last_required]
        best = min(fit, key=lambda i: (len(solutions[i][0]), -i))
        if len(solutions[best][0]) < len(chosen_xy):
            chosen_xy = solutions[best][0]
            smallest_note = f"; returned the smallest solution seen ({len(chosen_xy)} viewpoints, iteration {best + 1})"
    final_map = _count_map(sets_of(pool_all), spec)
    seen = np.zeros(spec.rows * spec.cols, dtype=bool)
    for cells in sets_of(chosen_xy):
        seen[cells] = True
    covered_fraction = float(np.count_nonzero(seen[universe])) / universe.size
    coverable_fraction = float(np.count_nonzero(seen_ever)) / universe.size
    n_it = len(counts)
    if converged:
        reason = f"converged: Hausdorff {hausdorff_m:.2f} m < {hausdorff_tolerance_m:.2f} m after {n_it} iterations"
    elif np.isfinite(hausdorff_m):
        reason = f"iteration cap {n_it} reached; Hausdorff {hausdorff_m:.2f} m"
    else:
        reason = f"iteration cap {n_it} reached; Hausdorff n/a (one solve)"
    reason += smallest_note
    if not_optimal:
        reason += f"; ILP stopped by its {ilp_time_limit_s:g} s limit in {not_optimal} of {n_it} solves (not proven optimal)"
    return GhecResult(
        viewpoints_xy_m=chosen_xy,
        aux_candidates_xy_m=aux,
        coverage_count=final_map,
        covered_fraction=covered_fraction,
        coverable_fraction=coverable_fraction,
        iterations=n_it,
        viewpoint_counts=tuple(counts),
        stop_reason=reason,
    )


def _covered_count(sets: list[np.ndarray], n_cells: int) -> int:
    """Number of distinct cells in the union of ``sets`` (flat indices below ``n_cells``)."""
    seen = np.zeros(n_cells, dtype=bool)
    for cells in sets:
        seen[cells] = True
    return int(np.count_nonzero(seen))


def sampling_weights(
    count_map: np.ndarray,
    sample_rc: np.ndarray,
    window_px: int,
    floor: float,
) -> np.ndarray:
    """Unnormalised sampling weights of positions (module docstring, "Sampling distribution").

    Args:
        count_map: (rows, cols) coverage counts (any real dtype).
        sample_rc: (M, 2) int ``(row, col)`` cells of the positions, inside the grid.
        window_px: half-width of the averaging window, cells.
        floor: share of the largest weight added to every weight.
    Returns:
        (M,) float64, all > 0 when M > 0.
    """
    size = 2 * window_px + 1
    smooth = cv2.boxFilter(
        count_map.astype(np.float32),
        -1,
        (size, size),
        normalize=True,
        borderType=cv2.BORDER_CONSTANT,
    )
    m = smooth[sample_rc[:, 0], sample_rc[:, 1]].astype(np.float64)
    top = float(m.max()) if m.size else 0.0
    if top <= 0:
        return np.ones(m.shape, dtype=np.float64)
    return m + floor * top


def _sample(
    count_map: np.ndarray,
    samples: np.ndarray,
    sample_flat: np.ndarray,
    pool: np.ndarray,
    spec: GridSpec,
    n: int,
    window_px: int,
    floor: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Draw up to ``n`` distinct auxiliary positions not in ``pool``'s cells (module docstring)."""
    if samples.shape[0] == 0 or n <= 0:
        return np.zeros((0, 2), dtype=np.float64)
    pool_rc = spec.world_to_cell(pool)
    pool_flat = pool_rc[:, 0] * spec.cols + pool_rc[:, 1]
    free = ~np.isin(sample_flat, pool_flat)
    idx = np.flatnonzero(free)
    if idx.size == 0:
        return np.zeros((0, 2), dtype=np.float64)
    weights = sampling_weights(
        count_map,
        np.stack([sample_flat[idx] // spec.cols, sample_flat[idx] % spec.cols], 1),
        window_px,
        floor,
    )
    p = weights / weights.sum()
    take = min(n, int(np.count_nonzero(p > 0)))
    picked = rng.choice(idx.size, size=take, replace=False, p=p)
    return samples[idx[picked]]


def _count_map(sets: list[np.ndarray], spec: GridSpec) -> np.ndarray:
    flat = np.concatenate(sets) if sets else np.zeros(0, dtype=np.int64)
    counts = np.bincount(flat, minlength=spec.rows * spec.cols)
    return np.minimum(counts, np.iinfo(np.uint16).max).astype(np.uint16).reshape(spec.shape)


def _hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Hausdorff distance between two point sets, metres (0 for two empty sets)."""
    if a.shape[0] == 0 and b.shape[0] == 0:
        return 0.0
    if a.shape[0] == 0 or b.shape[0] == 0:
        return float("inf")
    return float(max(directed_hausdorff(a, b)[0], directed_hausdorff(b, a)[0]))


def _key(p: np.ndarray) -> tuple[float, float]:
    return (float(p[0]), float(p[1]))


def _unique_rows(points: np.ndarray) -> np.ndarray:
    """Rows in first-occurrence order, duplicates dropped."""
    _, first = np.unique(points, axis=0, return_index=True)
    return points[np.sort(first)]


def _points(points: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    return arr
