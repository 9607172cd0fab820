"""The route: the visiting order of the viewpoints as an open path from the robot (paper Sec. III-B).

The paper merges the exploration viewpoint and the observation viewpoints, V = V_e ∪ V_o, and orders
them as a travelling-salesman problem solved with 2-opt, on A* path distances (III-B). The robot does
not come back, so the tour is an *open path* that starts at the robot and ends anywhere.

Algorithm (:func:`plan_route`), on the (n+1) x (n+1) path-length matrix with index 0 = the robot:

1. Drop the targets with no path from the robot (inf), with a recorded reason; solve on the rest.
2. Start orders: nearest neighbour from the robot, the input order, and (only when an ``rng`` is
   given) ``random_starts`` random orders.
3. Improve each start to a local optimum of two neighbourhoods, both by best improvement (the single
   best move of the neighbourhood is applied, vectorised with numpy), alternating until neither
   improves by more than a relative 1e-12:

   - 2-opt: reverse a segment of the order (the paper's move). The free end is handled by a dummy
     node at distance 0 from everything, appended after the last target; reversing a suffix is then
     an ordinary 2-opt move.
   - Or-opt: move a segment of 1 to 3 consecutive targets to another place, either orientation.

4. Keep the shortest result; it is never longer than nearest neighbour or the input order, since
   local search only ever shortens its start.

Path lengths on an undirected grid graph are symmetric, and segment reversal relies on it: the
matrix must be symmetric (checked). For reference, :func:`held_karp_open_path` is the exact dynamic
programme (Held and Karp) over subsets, vectorised by subset size, for n <= 15, and
:func:`brute_force_open_path` enumerates every order for n <= 8.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

UNREACHABLE_REASON = "no path from the robot (path length inf)"


@dataclass(frozen=True)
class RouteResult:
    """A planned route.

    Attributes:
        order: target indices (1..n of the input matrix) in visiting order, each reachable one once.
        length_m: path length of robot -> order[0] -> ... -> order[-1], metres (0 for no targets).
        dropped: (index, reason) for each target left out, in index order.
    """

    order: tuple[int, ...]
    length_m: float
    dropped: tuple[tuple[int, str], ...]


def _check_matrix(dist: np.ndarray) -> np.ndarray:
    d = np.asarray(dist, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1] or d.shape[0] < 1:
        raise ValueError(
            f"dist must be a square (n+1, n+1) matrix with n >= 0, got shape {np.shape(dist)}"
        )
    if np.any(np.isnan(d)):
        raise ValueError(f"dist has NaN at {np.argwhere(np.isnan(d))[0].tolist()}")
    if np.any(d < 0):
        raise ValueError(f"dist has a negative entry at {np.argwhere(d < 0)[0].tolist()}")
    off = ~np.eye(d.shape[0], dtype=bool)
    same_inf = np.isinf(d) == np.isinf(d.T)
    finite = np.isfinite(d) & np.isfinite(d.T)
    safe = np.where(finite, d, 0.0)
    close = np.abs(safe - safe.T) <= 1e-9 * (1.0 + np.abs(safe))
    bad = off & ~(same_inf & close)
    if np.any(bad):
        i, j = np.argwhere(bad)[0].tolist()
        raise ValueError(
            f"dist must be symmetric: dist[{i}, {j}]={d[i, j]} but dist[{j}, {i}]={d[j, i]}"
        )
    return d


def open_path_length(dist: np.ndarray, order: tuple[int, ...] | list[int] | np.ndarray) -> float:
    """Length of robot (index 0) -> order[0] -> ... -> order[-1] on ``dist`` (n+1, n+1), metres."""
    d = np.asarray(dist, dtype=np.float64)
    seq = np.concatenate([[0], np.asarray(order, dtype=np.int64)])
    if seq.size < 2:
        return 0.0
    return float(np.sum(d[seq[:-1], seq[1:]]))


def nearest_neighbour_order(dist: np.ndarray) -> tuple[int, ...]:
    """Greedy order from the robot (index 0): always the nearest unvisited target, ties to the lower index."""
    d = np.asarray(dist, dtype=np.float64)
    n = d.shape[0] - 1
    visited = np.zeros(n + 1, dtype=bool)
    visited[0] = True
    order = []
    here = 0
    for _ in range(n):
        row = np.where(visited, np.inf, d[here])
        nxt = int(np.argmin(row))
        if visited[nxt]:
            # Only inf remains: take the lowest unvisited index so the order is still complete.
            nxt = int(np.flatnonzero(~visited)[0])
        order.append(nxt)
        visited[nxt] = True
        here = nxt
    return tuple(order)


def _two_opt_best(de: np.ndarray, s: np.ndarray, eps: float) -> bool:
    """Apply the best improving segment reversal of s[1..m] in place (s[-1] is the dummy end)."""
    m = s.size - 2
    if m < 2:
        return False
    idx = np.arange(1, m + 1)
    before, first = s[idx - 1], s[idx]
    last, after = s[idx], s[idx + 1]
    delta = (
        de[before[:, None], last[None, :]]
        + de[first[:, None], after[None, :]]
        - de[before, first][:, None]
        - de[last, after][None, :]
    )
    delta[np.tril_indices(m)] = np.inf  # only i < j
    k = int(np.argmin(delta))
    i, j = divmod(k, m)
    if not delta[i, j] < -eps:
        return False
    s[i + 1 : j + 2] = s[i + 1 : j + 2][::-1].copy()
    return True


def _or_opt_best(de: np.ndarray, s: np.ndarray, eps: float) -> bool:
    """Apply the best improving move of 1-3 consecutive targets to another edge, in place."""
    m = s.size - 2
    best = (-eps, None)
    for seg_len in (1, 2, 3):
        if seg_len >= m:
            break
        for i in range(1, m - seg_len + 2):
            a, b = s[i], s[i + seg_len - 1]
            p, q = s[i - 1], s[i + seg_len]
            removal_gain = de[p, a] + de[b, q] - de[p, q]
            rest = np.concatenate([s[:i], s[i + seg_len :]])
            u, v = rest[:-1], rest[1:]
            base = de[u, v]
            forward = de[u, a] + de[b, v] - base - removal_gain
            reverse = de[u, b] + de[a, v] - base - removal_gain
            for orient, delta in ((0, forward), (1, reverse)):
                k = int(np.argmin(delta))
                if delta[k] < best[0]:
                    best = (float(delta[k]), (i, seg_len, k, orient))
    if best[1] is None:
        return False
    i, seg_len, k, orient = best[1]
    seg = s[i : i + seg_len].copy()
    if orient:
        seg = seg[::-1]
    rest = np.concatenate([s[:i], s[i + seg_len :]])
    s[:] = np.concatenate([rest[: k + 1], seg, rest[k + 1 :]])
    return True


def improve_open_path(dist: np.ndarray, order: tuple[int, ...]) -> tuple[tuple[int, ...], float]:
    """2-opt and Or-opt (best improvement, alternating) from ``order`` to a local optimum.

    Args:
        dist: (n+1, n+1) symmetric, finite path lengths, index 0 the robot.
        order: a permutation of 1..n.
    Returns:
        (improved order, its length).
    """
    d = np.asarray(dist, dtype=np.float64)
    n = d.shape[0] - 1
    # Dummy node n+1 at distance 0 from all: the free end of the open path.
    de = np.zeros((n + 2, n + 2))
    de[: n + 1, : n + 1] = d
    s = np.concatenate([[0], np.asarray(order, dtype=np.int64), [n + 1]])
    eps = 1e-12 * (1.0 + float(np.sum(d[np.isfinite(d)])))
    while True:
        moved = False
        while _two_opt_best(de, s, eps):
            moved = True
        if _or_opt_best(de, s, eps):
            moved = True
        if not moved:
            break
    result = tuple(int(v) for v in s[1:-1])
    return result, open_path_length(d, result)


def plan_route(
    dist: np.ndarray, rng: np.random.Generator | None = None, *, random_starts: int = 8
) -> RouteResult:
    """Order the targets as an open path from the robot (see the module docstring).

    Args:
        dist: (n+1, n+1) float64 symmetric path lengths, metres; index 0 is the robot's position,
            1..n the targets; inf where there is no path. Diagonal ignored.
        rng: if given, ``random_starts`` extra random start orders are tried (deterministic for a
            seed); without it the result is deterministic from nearest neighbour and the input order.
        random_starts: number of random starts used with ``rng``, >= 0.
    Returns:
        The route over the reachable targets and the dropped ones with reasons.
    """
    d = _check_matrix(dist)
    if random_starts < 0:
        raise ValueError(f"random_starts must be >= 0, got {random_starts}")
    n = d.shape[0] - 1
    reachable = [i for i in range(1, n + 1) if np.isfinite(d[0, i])]
    dropped = tuple((i, UNREACHABLE_REASON) for i in range(1, n + 1) if not np.isfinite(d[0, i]))
    if not reachable:
        return RouteResult((), 0.0, dropped)
    keep = np.array([0, *reachable])
    sub = d[np.ix_(keep, keep)].copy()
    np.fill_diagonal(sub, 0.0)
    if not np.all(np.isfinite(sub)):
        i, j = np.argwhere(~np.isfinite(sub))[0]
        raise ValueError(
            f"targets {keep[i]} and {keep[j]} are both reachable from the robot but not from each other "
            "(not a path metric)"
        )
    m = len(reachable)
    starts = [nearest_neighbour_order(sub), tuple(range(1, m + 1))]
    if rng is not None:
        starts += [tuple(int(v) + 1 for v in rng.permutation(m)) for _ in range(random_starts)]
    best_order, best_len = None, np.inf
    seen: set[tuple[int, ...]] = set()
    for start in starts:
        if start in seen:
            continue
        seen.add(start)
        order, length = improve_open_path(sub, start)
        if length < best_len - 1e-12 * (1.0 + best_len if np.isfinite(best_len) else 1.0):
            best_order, best_len = order, length
    assert best_order is not None
    return RouteResult(tuple(int(keep[k]) for k in best_order), float(best_len), dropped)


def held_karp_open_path(dist: np.ndarray) -> tuple[tuple[int, ...], float]:
    """The exact shortest open path from index 0 through all of 1..n (Held-Karp DP), n <= 15.

    C[S, j] = shortest path from the robot through the target set S ending at j; layers of equal |S|
    are computed together with numpy. O(2^n n^2) time, O(2^n n) memory.

    Args:
        dist: (n+1, n+1) float64 path lengths (asymmetric allowed here), index 0 the start.
    Returns:
        (order of 1..n, length); ties resolved by the lowest index.
    """
    d = np.asarray(dist, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1] or d.shape[0] < 1:
        raise ValueError(f"dist must be a square (n+1, n+1) matrix, got shape {d.shape}")
    n = d.shape[0] - 1
    if n > 15:
        raise ValueError(f"held_karp_open_path handles n <= 15 targets, got n={n}")
    if n == 0:
        return (), 0.0
    t = d[1:, 1:]
    full = (1 << n) - 1
    cost = np.full((1 << n, n), np.inf)
    parent = np.full((1 << n, n), -1, dtype=np.int64)
    singles = 1 << np.arange(n)
    cost[singles, np.arange(n)] = d[0, 1:]
    subsets = np.arange(1 << n)
    popcount = np.zeros(1 << n, dtype=np.int64)
    for bit in range(n):
        popcount += (subsets >> bit) & 1
    for size in range(2, n + 1):
        layer = subsets[popcount == size]
        for j in range(n):
            with_j = layer[(layer >> j) & 1 == 1]
            prev = with_j ^ (1 << j)
            total = cost[prev] + t[:, j][None, :]
            arg = np.argmin(total, axis=1)
            cost[with_j, j] = total[np.arange(with_j.size), arg]
            parent[with_j, j] = arg
    end = int(np.argmin(cost[full]))
    length = float(cost[full, end])
    order = []
    subset, j = full, end
    while j >= 0:
        order.append(j + 1)
        subset, j = subset ^ (1 << j), int(parent[subset, j])
    return tuple(order[::-1]), length


def brute_force_open_path(dist: np.ndarray) -> tuple[tuple[int, ...], float]:
    """The exact shortest open path by trying every order (n <= 8), for tests.

    Args:
        dist: (n+1, n+1) float64 path lengths, index 0 the start.
    Returns:
        (order of 1..n, length); the first shortest order in lexicographic order.
    """
    d = np.asarray(dist, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1] or d.shape[0] < 1:
        raise ValueError(f"dist must be a square (n+1, n+1) matrix, got shape {d.shape}")
    n = d.shape[0] - 1
    if n > 8:
        raise ValueError(f"brute_force_open_path handles n <= 8 targets, got n={n}")
    if n == 0:
        return (), 0.0
    perms = np.array(list(itertools.permutations(range(1, n + 1))), dtype=np.int64)
    lengths = d[0, perms[:, 0]] + np.sum(d[perms[:, :-1], perms[:, 1:]], axis=1)
    k = int(np.argmin(lengths))
    return tuple(int(v) for v in perms[k]), float(lengths[k])
