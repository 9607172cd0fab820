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
  HiGHS): binary ``x_j`` per set, ``y_c`` in [0, 1] per element class, ``y_c <= sum_{j covers c} x_j``,
  ``sum_c w_c y_c >= required``, minimise ``sum_j x_j`` (``y`` need not be integer: with binary ``x``
  it can reach 1 exactly on covered classes). Elements contained in exactly the same sets are one
  class of weight ``w_c`` (their count), which is exact and shrinks thousands of grid cells to the
  regions of the viewpoints' overlap pattern.

**Exact solver, step by step** (each step keeps the optimum): drop sets contained in another set
(swap them for the container); take greedy's answer improved by local search (drop redundant sets,
replace two sets by one) as the incumbent; if it meets the LP relaxation's bound rounded up, it is
optimal and no branching is needed (the usual case on GHEC's instances, whose LP bound is tight);
otherwise branch and bound with ``sum_j x_j <= incumbent - 1``: its optimum, or "infeasible", which
proves the incumbent optimal. The whole is time-limited; when the limit is hit the best solution known
is returned and :class:`IlpSetCover` says it is not proven optimal.

Both return the chosen set indices sorted ascending.
"""

from __future__ import annotations

import itertools
import math
import time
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
    locate = _locator(universe)
    hits: list[np.ndarray] = []
    for j, members in enumerate(sets):
        members = np.asarray(members)
        if members.ndim != 1 or (members.size and not np.issubdtype(members.dtype, np.integer)):
            raise ValueError(
                f"sets[{j}] must be a 1-D integer array, got shape {members.shape} dtype {members.dtype}"
            )
        hits.append(locate(members.astype(np.int64)) if members.size else np.zeros(0, np.int64))
    row = np.repeat(np.arange(n_sets, dtype=np.int64), [h.size for h in hits])
    col = np.concatenate(hits) if hits else np.zeros(0, dtype=np.int64)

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
    elem_of = np.cumsum(is_coverable) - 1
    elem = elem_of[col]
    bits = np.zeros((n_cov, (n_sets + 63) // 64), dtype=np.uint64)
    for j, h in enumerate(hits):
        # a set's positions are distinct, so a plain fancy-indexed OR is exact
        bits[elem_of[h], j // 64] |= np.uint64(1) << np.uint64(j % 64)
    first, inverse, weights = _group_equal_rows(bits)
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


def _locator(universe: np.ndarray):
    """A function mapping element ids to their distinct positions in the sorted ``universe``.

    Ids that are not in the universe are dropped. Dense id ranges (grid cell indices) use a lookup
    table; others binary search.
    """
    if universe.size and universe[0] >= 0 and universe[-1] < max(1 << 22, 8 * universe.size):
        table = np.full(int(universe[-1]) + 1, -1, dtype=np.int64)
        table[universe] = np.arange(universe.size)

        def locate(members: np.ndarray) -> np.ndarray:
            members = members[(members >= 0) & (members < table.size)]
            return _distinct(table[members][table[members] >= 0])

        return locate

    def search(members: np.ndarray) -> np.ndarray:
        pos = np.searchsorted(universe, members)
        inside = pos < universe.size
        pos, members = pos[inside], members[inside]
        return _distinct(pos[universe[pos] == members])

    return search


def _distinct(pos: np.ndarray) -> np.ndarray:
    # Coverage sets arrive sorted and distinct; only sort when they are not.
    return pos if np.all(pos[1:] > pos[:-1]) else np.unique(pos)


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
            best solution known: the branch and bound's incumbent, or greedy improved by local search).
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
    """The exact set cover on an already reduced instance (module docstring, "Exact solver")."""
    if not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise ValueError(f"time_limit_s must be positive and finite, got {time_limit_s}")
    if instance.required == 0:
        return IlpSetCover([], True, "nothing to cover")
    deadline = time.perf_counter() + time_limit_s
    keep = _undominated(instance.incidence)
    a = instance.incidence[keep].tocsc()
    w = instance.weights
    best = _local_search(a, w, instance.required, _greedy(a, w, instance.required), deadline)
    n_sets, n_classes = a.shape
    objective, constraints, integrality = _program(a, w, instance.required)

    lp = milp(objective, constraints=constraints, bounds=Bounds(0, 1), options=_options(deadline))
    if lp.status == 0 and len(best) <= math.ceil(lp.fun - 1e-6):
        return IlpSetCover(
            _original(keep, best), True, f"optimal: {len(best)} sets meet the LP bound {lp.fun:.3f}"
        )

    # Search only for solutions better than the heuristic one.
    fewer = LinearConstraint(
        np.concatenate([np.ones(n_sets), np.zeros(n_classes)])[None, :], 0, len(best) - 1
    )
    res = milp(
        objective,
        constraints=[*constraints, fewer],
        integrality=integrality,
        bounds=Bounds(0, 1),
        options=_options(deadline),
    )
    if res.status == 0:
        return IlpSetCover(_original(keep, _chosen(res.x, n_sets)), True, str(res.message))
    if res.status == 2:
        return IlpSetCover(
            _original(keep, best), True, f"optimal: no cover with fewer than {len(best)} sets"
        )
    if res.x is not None:
        return IlpSetCover(_original(keep, _chosen(res.x, n_sets)), False, str(res.message))
    return IlpSetCover(
        _original(keep, best), False, f"{res.message}; the local-search solution is returned"
    )


def _options(deadline: float) -> dict:
    return {"time_limit": max(1e-3, deadline - time.perf_counter()), "disp": False}


def _program(
    a: sparse.csc_matrix, w: np.ndarray, required: int
) -> tuple[np.ndarray, list, np.ndarray]:
    """Objective, constraints and integrality of the ILP over variables (x_1..x_N, y_1..y_C)."""
    n_sets, n_classes = a.shape
    # y_c <= sum_{j covers c} x_j and sum_c w_c y_c >= required. y may stay continuous: with x binary
    # the right-hand side is an integer, so y_c can be 1 exactly when some chosen set covers c.
    link = sparse.hstack([-a.T, sparse.identity(n_classes, format="csr")], format="csr")
    count = sparse.csr_matrix(np.concatenate([np.zeros(n_sets), w.astype(np.float64)])[None, :])
    constraints = [
        LinearConstraint(link, lb=-np.inf, ub=0),
        LinearConstraint(count, lb=required, ub=np.inf),
    ]
    objective = np.concatenate([np.ones(n_sets), np.zeros(n_classes)])
    integrality = np.concatenate([np.ones(n_sets), np.zeros(n_classes)])
    return objective, constraints, integrality


def _undominated(a: sparse.csc_matrix) -> np.ndarray:
    """Sets not contained in another set (of equal sets the lowest index stays), ascending.

    Any solution stays a solution, with no more sets, when a contained set is swapped for its container,
    so the optimum over the remaining sets is the optimum.
    """
    rows = a.tocsr().astype(np.int32)
    size = np.asarray(rows.sum(axis=1)).ravel()
    overlap = (rows @ rows.T).toarray()
    inside = overlap == size[:, None]  # inside[j, i]: set j is contained in set i
    np.fill_diagonal(inside, False)
    equal = inside & inside.T
    lower = np.tril(np.ones_like(equal), k=-1).astype(bool)  # i < j
    dominated = (inside & ~equal).any(axis=1) | (equal & lower).any(axis=1)
    return np.flatnonzero(~dominated)


def _greedy(a: sparse.csc_matrix, w: np.ndarray, required: int) -> list[int]:
    return greedy_on_instance(CoverInstance(a, w, required, int(w.sum()), int(w.sum())))


def _local_search(
    a: sparse.csc_matrix, w: np.ndarray, required: int, start: list[int], deadline: float
) -> list[int]:
    """Improve a solution by dropping redundant sets and swapping two sets for one, until neither
    helps or the deadline (``time.perf_counter()`` seconds) passes."""
    rows = a.tocsr()
    chosen = list(start)

    def covered_by(sets: list[int]) -> np.ndarray:
        if not sets:
            return np.zeros(a.shape[1], dtype=np.int64)
        return np.asarray(rows[sets].sum(axis=0)).ravel()

    improved = True
    while improved and time.perf_counter() < deadline:
        improved = False
        for j in sorted(chosen, reverse=True):
            rest = [k for k in chosen if k != j]
            if int(w[covered_by(rest) > 0].sum()) >= required:
                chosen, improved = rest, True
        for p, q in itertools.combinations(sorted(chosen), 2):
            rest = [k for k in chosen if k not in (p, q)]
            count = covered_by(rest)
            need = required - int(w[count > 0].sum())
            gain = rows @ np.where(count == 0, w, 0)
            j = int(np.argmax(gain))
            if gain[j] >= need:
                chosen, improved = sorted([*rest, j]), True
                break
    return sorted(chosen)


def _original(keep: np.ndarray, chosen: list[int]) -> list[int]:
    return sorted(int(keep[j]) for j in chosen)


def _chosen(x: np.ndarray, n_sets: int) -> list[int]:
    return sorted(int(j) for j in np.flatnonzero(x[:n_sets] > 0.5))


def covered_count(instance: CoverInstance, chosen: list[int]) -> int:
    """Universe elements covered by the sets ``chosen`` (weighted class count)."""
    if not chosen:
        return 0
    hit = np.asarray(instance.incidence[chosen].sum(axis=0)).ravel() > 0
    return int(instance.weights[hit].sum())
