"""Partial set cover: the paper's greedy algorithm and the exact integer program (Sec. II-C-3).

GHEC picks observation viewpoints by solving the Set Coverage Problem over the informative region
(paper refs. [19], [20]): choose as few candidate viewpoints (sets) as possible so that together they
see at least ``threshold`` (th_c) of the target cells (elements).

**Coverage is counted over the coverable universe.** Elements that no set contains are removed from the
universe first, and ``threshold`` applies to the rest: "cover at least th_c of what any candidate can
see". Otherwise a handful of cells hidden from every candidate (behind a cupboard) would make the
problem infeasible or send the greedy to its end. Both solvers use this same definition and the same
required count, ``ceil(threshold * U_c)`` elements for ``U_c`` coverable ones
(:func:`required_count`).

* :func:`greedy_set_cover` is Chvátal's greedy: repeatedly take the set that covers the most
  still-uncovered elements (ties to the lowest index) until the required count is reached. Its count
  is within ``H(max set size)`` of optimal for full cover.
* :func:`ilp_set_cover` is the exact minimum by mixed-integer programming (``scipy.optimize.milp``,
  HiGHS): binary ``x_j`` per set, binary ``y_c`` per element class, ``y_c <= sum_{j covers c} x_j``,
  ``sum_c w_c y_c >= required``, minimise ``sum_j x_j``. Elements contained in exactly the same sets
  are one class of weight ``w_c`` (their count); this is exact and shrinks a grid's thousands of cells
  to the few hundred regions of the viewpoints' overlap pattern. It is time-limited; when the limit
  is hit the better of the solver's incumbent and the greedy answer is returned, and
  :class:`IlpSetCover` says it is not proven optimal.

Both return the chosen set indices sorted ascending.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

#: Relative slack when turning ``threshold * U`` into a count, so 0.95 * 20 is 19, not 20.
_COUNT_TOLERANCE = 1e-9


def required_count(threshold: float, n_coverable: int) -> int:
    """Elements a solution must cover: ``ceil(threshold * n_coverable)`` (with float slack)."""
    return min(
        n_coverable, math.ceil(threshold * n_coverable - _COUNT_TOLERANCE * max(1, n_coverable))
    )


@dataclass(frozen=True)
class CoverInstance:
    """A set cover instance reduced to element classes.

    Attributes:
        incidence: (N, C) scipy.sparse CSC matrix of int8 (1 where set j contains class c), N sets.
        weights: (C,) int64 number of universe elements in each class.
        required: int, weighted count a solution must reach (:func:`required_count`).
        n_coverable: int, universe elements contained in at least one set.
        n_universe: int, distinct elements of the universe.
    """

    incidence: sparse.csc_matrix
    weights: np.ndarray
    required: int
    n_coverable: int
    n_universe: int


def reduce_instance(
    sets: list[np.ndarray], universe: np.ndarray, threshold: float, required: int | None = None
) -> CoverInstance:
    """Validate an instance and group its coverable elements into classes (module docstring).

    Args:
        sets: N arrays of element ids (any integer dtype, any order, duplicates and ids outside the
            universe allowed; they are ignored).
        universe: (U,) integer element ids to cover (duplicates ignored).
        threshold: share of the coverable universe to cover, in (0, 1].
        required: if given, the number of universe elements to cover instead of
            ``required_count(threshold, U_c)`` (GHEC counts its threshold over every cell its
            candidates ever saw); at most the number of coverable elements.
    Returns:
        The :class:`CoverInstance`.
    Raises:
        ValueError: threshold outside (0, 1], a non-integer or non-1-D array, ``required`` negative
            or above the coverable count.
    """
    if not (0.0 < threshold <= 1.0):
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    universe = np.asarray(universe)
    if universe.ndim != 1 or (universe.size and not np.issubdtype(universe.dtype, np.integer)):
        raise ValueError(
            f"universe must be a 1-D integer array, got shape {universe.shape} dtype {universe.dtype}"
        )
    universe = universe.astype(np.int64)
    if not np.all(universe[1:] > universe[:-1]):
        universe = np.unique(universe)
    n_sets = len(sets)
    rows, cols = [], []
    for j, members in enumerate(sets):
        members = np.asarray(members)
        if members.ndim != 1 or (members.size and not np.issubdtype(members.dtype, np.integer)):
            raise ValueError(
                f"sets[{j}] must be a 1-D integer array, got shape {members.shape} dtype {members.dtype}"
            )
        if members.size == 0 or universe.size == 0:
            continue
        hit = _positions_in(universe, members.astype(np.int64))
        rows.append(np.full(hit.size, j, dtype=np.int64))
        cols.append(hit)
    row = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
    col = np.concatenate(cols) if cols else np.zeros(0, dtype=np.int64)

    is_coverable = np.zeros(universe.size, dtype=bool)
    is_coverable[col] = True
    coverable = np.flatnonzero(is_coverable)
    n_cov = int(coverable.size)
    if required is None:
        required = required_count(threshold, n_cov)
    elif not (0 <= required <= n_cov):
        raise ValueError(
            f"required must be in [0, {n_cov}] (the coverable elements), got {required}"
        )
    if n_cov == 0:
        empty = sparse.csc_matrix((n_sets, 0), dtype=np.int8)
        return CoverInstance(
            empty, np.zeros(0, dtype=np.int64), int(required), 0, int(universe.size)
        )
    # Class of an element = the exact list of sets containing it (a row of membership bits).
    elem = np.searchsorted(coverable, col)
    first, inverse, weights = _group_equal_rows(_membership_bits(elem, row, n_cov, n_sets))
    # Incidence of classes: keep the pairs of each class's first element only.
    is_first = np.zeros(n_cov, dtype=bool)
    is_first[first] = True
    keep = is_first[elem]
    incidence = sparse.csc_matrix(
        (np.ones(int(keep.sum()), dtype=np.int8), (row[keep], inverse[elem[keep]])),
        shape=(n_sets, first.size),
    )
    return CoverInstance(
        incidence,
        weights.astype(np.int64),
        int(required),
        n_cov,
        int(universe.size),
    )


def _positions_in(sorted_universe: np.ndarray, members: np.ndarray) -> np.ndarray:
    """Distinct positions in ``sorted_universe`` of the members that belong to it."""
    pos = np.searchsorted(sorted_universe, members)
    inside = pos < sorted_universe.size
    pos, members = pos[inside], members[inside]
    pos = pos[sorted_universe[pos] == members]
    # Coverage sets arrive sorted and distinct; only sort when they are not.
    return pos if np.all(pos[1:] > pos[:-1]) else np.unique(pos)


def _membership_bits(elem: np.ndarray, row: np.ndarray, n_elem: int, n_sets: int) -> np.ndarray:
    """(n_elem, W) uint64: bit ``j % 64`` of word ``j // 64`` of row e is set iff set j holds e."""
    bits = np.zeros((n_elem, (n_sets + 63) // 64), dtype=np.uint64)
    np.bitwise_or.at(
        bits, (elem, row // 64), np.left_shift(np.uint64(1), (row % 64).astype(np.uint64))
    )
    return bits


def _group_equal_rows(bits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group identical rows: (first row of each group, group of each row, group sizes).

    Rows are hashed to one uint64 each and grouped by hash; the grouping is then checked row by row
    against each group's first row, and redone by exact row sorting in the (astronomically unlikely)
    case of a hash collision, so the result is exact.
    """
    mix = np.uint64(0x9E3779B97F4A7C15)
    h = np.zeros(bits.shape[0], dtype=np.uint64)
    for w in range(bits.shape[1]):
        h = (h ^ bits[:, w]) * mix
        h ^= h >> np.uint64(29)
    _, first, inverse, counts = np.unique(
        h, return_index=True, return_inverse=True, return_counts=True
    )
    inverse = inverse.ravel()
    if not np.array_equal(bits, bits[first[inverse]]):
        _, first, inverse, counts = np.unique(
            bits, axis=0, return_index=True, return_inverse=True, return_counts=True
        )
        inverse = inverse.ravel()
    return first, inverse, counts


def greedy_set_cover(sets: list[np.ndarray], universe: np.ndarray, threshold: float) -> list[int]:
    """Chvátal's greedy partial set cover (module docstring).

    Args:
        sets: N arrays of element ids (e.g. the flat cell indices a viewpoint covers).
        universe: (U,) element ids to cover (e.g. the flat indices of the target cells).
        threshold: share of the coverable universe to cover, in (0, 1].
    Returns:
        Indices into ``sets`` of the chosen sets, ascending. Empty when nothing is coverable.
    """
    return greedy_on_instance(reduce_instance(sets, universe, threshold))


def greedy_on_instance(instance: CoverInstance) -> list[int]:
    """:func:`greedy_set_cover` on an already reduced instance."""
    a = instance.incidence
    if instance.required == 0:
        return []
    a_rows = a.tocsr()
    uncovered = np.ones(a.shape[1], dtype=bool)
    gain = np.asarray(a_rows @ instance.weights, dtype=np.int64).ravel()
    covered = 0
    chosen: list[int] = []
    while covered < instance.required:
        j = int(np.argmax(gain))  # first maximum: ties go to the lowest index
        if gain[j] <= 0:
            break
        chosen.append(j)
        new = a_rows.indices[a_rows.indptr[j] : a_rows.indptr[j + 1]]
        new = new[uncovered[new]]
        uncovered[new] = False
        covered += int(instance.weights[new].sum())
        gain -= np.asarray(a[:, new] @ instance.weights[new], dtype=np.int64).ravel()
    return sorted(chosen)


@dataclass(frozen=True)
class IlpSetCover:
    """Result of the exact set cover.

    Attributes:
        chosen: indices of the chosen sets, ascending.
        proven_optimal: False when the time limit stopped the solver first (``chosen`` is then the
            better of the solver's best solution so far and the greedy one).
        message: the solver's status in words.
    """

    chosen: list[int]
    proven_optimal: bool
    message: str


def ilp_set_cover(
    sets: list[np.ndarray], universe: np.ndarray, threshold: float, time_limit_s: float = 10.0
) -> list[int]:
    """The minimum number of sets covering ``threshold`` of the coverable universe (module docstring).

    Args:
        sets: N arrays of element ids.
        universe: (U,) element ids to cover.
        threshold: share of the coverable universe to cover, in (0, 1].
        time_limit_s: wall-clock limit for the solver; see :func:`ilp_set_cover_status`.
    Returns:
        Indices into ``sets`` of the chosen sets, ascending.
    """
    return ilp_on_instance(reduce_instance(sets, universe, threshold), time_limit_s).chosen


def ilp_set_cover_status(
    sets: list[np.ndarray], universe: np.ndarray, threshold: float, time_limit_s: float = 10.0
) -> IlpSetCover:
    """:func:`ilp_set_cover`, also saying whether the answer is proven optimal."""
    return ilp_on_instance(reduce_instance(sets, universe, threshold), time_limit_s)


def ilp_on_instance(instance: CoverInstance, time_limit_s: float = 10.0) -> IlpSetCover:
    """The exact set cover on an already reduced instance."""
    if not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise ValueError(f"time_limit_s must be positive and finite, got {time_limit_s}")
    if instance.required == 0:
        return IlpSetCover([], True, "nothing to cover")
    a = instance.incidence
    n_sets, n_classes = a.shape
    full = instance.required >= int(instance.weights.sum())
    if full:
        # Every class must be covered: the classic formulation A^T x >= 1, no y variables needed.
        constraints = [LinearConstraint(a.T.tocsr(), lb=1, ub=np.inf)]
        c = np.ones(n_sets)
        n_var = n_sets
    else:
        # y_c - sum_{j covers c} x_j <= 0 and sum_c w_c y_c >= required.
        link = sparse.hstack([-a.T, sparse.identity(n_classes, format="csr")], format="csr")
        count = sparse.csr_matrix(
            np.concatenate([np.zeros(n_sets), instance.weights.astype(np.float64)])[None, :]
        )
        constraints = [
            LinearConstraint(link, lb=-np.inf, ub=0),
            LinearConstraint(count, lb=instance.required, ub=np.inf),
        ]
        c = np.concatenate([np.ones(n_sets), np.zeros(n_classes)])
        n_var = n_sets + n_classes
    res = milp(
        c,
        constraints=constraints,
        integrality=np.ones(n_var),
        bounds=Bounds(0, 1),
        options={"time_limit": float(time_limit_s), "disp": False},
    )
    if res.status == 0:
        return IlpSetCover(_chosen(res.x, n_sets), True, str(res.message))
    # Stopped by the limit: the incumbent, if any, can be far from optimal (HiGHS may not have
    # improved its first feasible point yet), so return the better of it and the greedy answer.
    greedy = greedy_on_instance(instance)
    if res.x is None:
        return IlpSetCover(greedy, False, f"{res.message}; no incumbent, greedy solution returned")
    incumbent = _chosen(res.x, n_sets)
    if len(greedy) < len(incumbent):
        return IlpSetCover(
            greedy, False, f"{res.message}; greedy solution was better than the incumbent"
        )
    return IlpSetCover(incumbent, False, str(res.message))


def _chosen(x: np.ndarray, n_sets: int) -> list[int]:
    return sorted(int(j) for j in np.flatnonzero(x[:n_sets] > 0.5))


def covered_count(instance: CoverInstance, chosen: list[int]) -> int:
    """Universe elements covered by the sets ``chosen`` (weighted class count)."""
    if not chosen:
        return 0
    hit = np.asarray(instance.incidence[chosen].sum(axis=0)).ravel() > 0
    return int(instance.weights[hit].sum())
