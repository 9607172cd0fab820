"""Shortest paths on the traversable mask: the path distances of the route (paper Sec. III-B).

The paper orders the viewpoints by 2-opt on distances computed with A* (III-B). Here the search space
is the traversable mask of :mod:`planner.core.traversability` (the robot's map inflated by its radius,
unknown not traversable) as an 8-connected grid graph:

- axis steps cost ``resolution_m``, diagonal steps ``sqrt(2) * resolution_m``;
- a diagonal step is allowed only if both orthogonal cells it passes between are traversable (no
  cutting a corner between two blocked cells, or squeezing past one: the step's segment touches the
  shared corner of all four cells).

:class:`GridGraph` builds the graph once per mask as a symmetric CSR matrix over the traversable cells
and answers many-source queries with ``scipy.sparse.csgraph.dijkstra`` (C speed), which is what the
route needs: the (n+1) x (n+1) path-length matrix between the robot and n targets is n+1 Dijkstra runs
(:func:`pairwise_path_lengths`). :func:`astar_path` is the paper's A* (octile heuristic, admissible and
consistent for these costs) for a single pair; it finds the same lengths as Dijkstra (tested).

:func:`smooth_path` shortens a grid path for driving by line-of-sight shortcutting. Line of sight is
checked by exact cell traversal (:func:`segment_cells`): every cell whose closed square the segment
between two cell centres touches, corners included, must be traversable, which is the same rule the
graph applies to diagonal steps.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from planner.grid import GridSpec

SQRT2 = math.sqrt(2.0)

# The 8-neighbourhood as (d_row, d_col, cost in cells), in ascending flat-index order.
_OFFSETS = (
    (-1, -1, SQRT2),
    (-1, 0, 1.0),
    (-1, 1, SQRT2),
    (0, -1, 1.0),
    (0, 1, 1.0),
    (1, -1, SQRT2),
    (1, 0, 1.0),
    (1, 1, SQRT2),
)


def _check_mask(traversable: np.ndarray) -> np.ndarray:
    mask = np.asarray(traversable)
    if mask.ndim != 2 or mask.dtype != np.bool_:
        raise ValueError(
            f"traversable must be a 2-D bool array, got {mask.dtype} shape {mask.shape}"
        )
    return mask


def _check_cells(rc: np.ndarray, shape: tuple[int, int], name: str) -> np.ndarray:
    cells = np.asarray(rc)
    if cells.ndim == 1:
        cells = cells[None, :]
    if cells.ndim != 2 or cells.shape[1] != 2:
        raise ValueError(f"{name} must be (2,) or (N, 2) (row, col), got shape {np.shape(rc)}")
    if cells.size and not np.issubdtype(cells.dtype, np.integer):
        if not np.all(np.equal(np.mod(cells, 1), 0)):
            raise ValueError(f"{name} must hold integer (row, col) cells, got {cells.tolist()}")
    cells = cells.astype(np.int64)
    inside = (
        (cells[:, 0] >= 0)
        & (cells[:, 0] < shape[0])
        & (cells[:, 1] >= 0)
        & (cells[:, 1] < shape[1])
    )
    if not np.all(inside):
        raise ValueError(
            f"{name} {cells[~inside][0].tolist()} lies outside the {shape[0]}x{shape[1]} grid"
        )
    return cells


class GridGraph:
    """The 8-connected graph of a traversable mask, built once and queried many times.

    Attributes:
        traversable: (rows, cols) bool, read-only copy of the mask.
        spec: the grid's geometry (for metres and world coordinates).
        node_of: (rows, cols) int64, node index of each traversable cell, -1 elsewhere.
        cells_rc: (N, 2) int64 ``(row, col)`` of each node, row-major order.
        csr: (N, N) scipy CSR matrix of edge lengths in metres, symmetric.
    """

    def __init__(self, traversable: np.ndarray, spec: GridSpec) -> None:
        mask = _check_mask(traversable)
        if mask.shape != spec.shape:
            raise ValueError(f"traversable shape {mask.shape} does not match spec {spec.shape}")
        self.traversable = mask.copy()
        self.traversable.flags.writeable = False
        self.spec = spec
        node_of = np.full(mask.shape, -1, dtype=np.int64)
        rr, cc = np.nonzero(mask)
        node_of[rr, cc] = np.arange(rr.size)
        node_of.flags.writeable = False
        self.node_of = node_of
        self.cells_rc = np.stack([rr, cc], axis=1).astype(np.int64)
        self.cells_rc.flags.writeable = False

        # CSR built directly: for each node its up-to-8 neighbours in the fixed order of _OFFSETS, which
        # (node ids being row-major) is ascending, so no sort is needed.
        n = rr.size
        padded = np.pad(mask, 1, mode="constant", constant_values=False)
        pr, pc = rr + 1, cc + 1
        valid = np.zeros((n, len(_OFFSETS)), dtype=bool)
        for k, (dr, dc, _) in enumerate(_OFFSETS):
            ok = padded[pr + dr, pc + dc]
            if dr and dc:
                # Both orthogonal cells of a diagonal step must be traversable: no corner cutting.
                ok &= padded[pr + dr, pc] & padded[pr, pc + dc]
            valid[:, k] = ok
        node_pad = np.full(padded.shape, -1, dtype=np.int64)
        node_pad[pr, pc] = np.arange(n)
        neighbour = np.stack([node_pad[pr + dr, pc + dc] for dr, dc, _ in _OFFSETS], axis=1)
        cost = np.array([w for _, _, w in _OFFSETS]) * spec.resolution_m
        indptr = np.concatenate([[0], np.cumsum(valid.sum(axis=1))]).astype(np.int32)
        indices = neighbour[valid].astype(np.int32)
        data = np.broadcast_to(cost, valid.shape)[valid]
        self.csr = sparse.csr_matrix((data, indices, indptr), shape=(n, n))

    @property
    def n_nodes(self) -> int:
        return int(self.cells_rc.shape[0])

    def node_distances_from(self, sources_rc: np.ndarray) -> np.ndarray:
        """Path lengths from each source to every node.

        Args:
            sources_rc: (S, 2) or (2,) int ``(row, col)`` inside the grid. A source that is not
                traversable is not in the graph: its row is all inf.
        Returns:
            (S, N) float64 metres, inf where unreachable; columns follow :attr:`cells_rc`.
        """
        cells = _check_cells(sources_rc, self.spec.shape, "sources_rc")
        nodes = self.node_of[cells[:, 0], cells[:, 1]]
        out = np.full((cells.shape[0], self.n_nodes), np.inf)
        valid = nodes >= 0
        if np.any(valid) and self.n_nodes:
            out[valid] = csgraph.dijkstra(self.csr, directed=True, indices=nodes[valid])
        return out

    def distances_from(self, sources_rc: np.ndarray) -> np.ndarray:
        """Distance fields from each source over the whole grid.

        Args:
            sources_rc: (S, 2) int ``(row, col)`` inside the grid (non-traversable: all inf).
        Returns:
            (S, rows, cols) float64 metres, inf where unreachable and on non-traversable cells.
        """
        node_d = self.node_distances_from(sources_rc)
        out = np.full((node_d.shape[0], *self.spec.shape), np.inf)
        out[:, self.cells_rc[:, 0], self.cells_rc[:, 1]] = node_d
        return out

    def path_cells(self, source_rc: np.ndarray, target_rc: np.ndarray) -> np.ndarray | None:
        """A shortest path between two cells.

        Args:
            source_rc, target_rc: (2,) int ``(row, col)`` inside the grid.
        Returns:
            (P, 2) int64 ``(row, col)`` from source to target inclusive, or None if either cell is not
            traversable or the target cannot be reached.
        """
        src = _check_cells(source_rc, self.spec.shape, "source_rc")[0]
        dst = _check_cells(target_rc, self.spec.shape, "target_rc")[0]
        s = int(self.node_of[src[0], src[1]])
        t = int(self.node_of[dst[0], dst[1]])
        if s < 0 or t < 0:
            return None
        if s == t:
            return src[None, :].copy()
        dist, pred = csgraph.dijkstra(self.csr, directed=True, indices=s, return_predecessors=True)
        if not np.isfinite(dist[t]):
            return None
        chain = [t]
        while chain[-1] != s:
            chain.append(int(pred[chain[-1]]))
        return self.cells_rc[np.array(chain[::-1])].copy()

    def path(self, source_rc: np.ndarray, target_rc: np.ndarray) -> np.ndarray | None:
        """Like :meth:`path_cells`, as (P, 2) float64 (x, y) cell centres in the world frame, metres."""
        cells = self.path_cells(source_rc, target_rc)
        return None if cells is None else self.spec.cell_to_world(cells)


def distance_field(traversable: np.ndarray, source_rc: np.ndarray, spec: GridSpec) -> np.ndarray:
    """Path length from one cell to every cell (one Dijkstra; builds a throw-away :class:`GridGraph`).

    Args:
        traversable: (rows, cols) bool mask.
        source_rc: (2,) int ``(row, col)``.
        spec: the grid's geometry.
    Returns:
        (rows, cols) float64 metres, inf where unreachable (everywhere if the source is not traversable).
    """
    return GridGraph(traversable, spec).distances_from(np.asarray(source_rc)[None, :])[0]


def pairwise_path_lengths(graph: GridGraph, points_rc: np.ndarray) -> np.ndarray:
    """The symmetric matrix of path lengths between cells (one Dijkstra per point).

    Args:
        graph: the grid graph.
        points_rc: (n, 2) int ``(row, col)`` inside the grid.
    Returns:
        (n, n) float64 metres: 0 on the diagonal, inf between points with no path (a point that is not
        traversable has no path to anything else). Exactly symmetric.
    """
    cells = _check_cells(points_rc, graph.spec.shape, "points_rc")
    n = cells.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    node_d = graph.node_distances_from(cells)
    nodes = graph.node_of[cells[:, 0], cells[:, 1]]
    out = np.full((n, n), np.inf)
    valid = nodes >= 0
    out[:, valid] = node_d[:, nodes[valid]]
    # Both directions are the same shortest path; summation order may differ by an ulp.
    out = np.minimum(out, out.T)
    np.fill_diagonal(out, 0.0)
    return out


def path_length_m(xy_m: np.ndarray) -> float:
    """Length of a polyline: (P, 2) float (x, y) metres -> metres (0 for fewer than two points)."""
    pts = np.asarray(xy_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"xy_m must be (P, 2), got shape {pts.shape}")
    if pts.shape[0] < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))


def astar_path(
    traversable: np.ndarray, spec: GridSpec, source_rc: np.ndarray, target_rc: np.ndarray
) -> tuple[np.ndarray, float] | None:
    """The paper's A* for one pair on the same 8-connected graph (octile heuristic).

    Python-speed: for many pairs use :class:`GridGraph` (same lengths, C speed).

    Args:
        traversable: (rows, cols) bool mask.
        spec: the grid's geometry (``resolution_m`` scales the costs).
        source_rc, target_rc: (2,) int ``(row, col)`` inside the grid.
    Returns:
        ((P, 2) int64 ``(row, col)`` path from source to target inclusive, length in metres), or None
        if either end is not traversable or no path exists.
    """
    mask = _check_mask(traversable)
    if mask.shape != spec.shape:
        raise ValueError(f"traversable shape {mask.shape} does not match spec {spec.shape}")
    src = _check_cells(source_rc, mask.shape, "source_rc")[0]
    dst = _check_cells(target_rc, mask.shape, "target_rc")[0]
    if not (mask[src[0], src[1]] and mask[dst[0], dst[1]]):
        return None
    rows, cols = mask.shape
    free = mask.ravel().tolist()
    start = int(src[0] * cols + src[1])
    goal = int(dst[0] * cols + dst[1])
    gr, gc = int(dst[0]), int(dst[1])
    diag_extra = SQRT2 - 1.0

    def heuristic(r: int, c: int) -> float:
        dr = abs(r - gr)
        dc = abs(c - gc)
        return max(dr, dc) + diag_extra * min(dr, dc)

    g = {start: 0.0}
    parent = {start: -1}
    closed: set[int] = set()
    sr, sc = int(src[0]), int(src[1])
    heap = [(heuristic(sr, sc), 0.0, start)]
    while heap:
        _, g_here, node = heapq.heappop(heap)
        if node in closed:
            continue
        if node == goal:
            break
        closed.add(node)
        r, c = divmod(node, cols)
        for dr in (-1, 0, 1):
            nr = r + dr
            if nr < 0 or nr >= rows:
                continue
            for dc in (-1, 0, 1):
                if dr == 0 and dc == 0:
                    continue
                nc = c + dc
                if nc < 0 or nc >= cols:
                    continue
                nb = nr * cols + nc
                if not free[nb] or nb in closed:
                    continue
                if dr and dc:
                    if not (free[nr * cols + c] and free[r * cols + nc]):
                        continue
                    step = SQRT2
                else:
                    step = 1.0
                g_new = g_here + step
                if g_new < g.get(nb, math.inf):
                    g[nb] = g_new
                    parent[nb] = node
                    heapq.heappush(heap, (g_new + heuristic(nr, nc), g_new, nb))
    if goal not in g or (goal != start and goal not in parent):
        return None
    chain = [goal]
    while chain[-1] != start:
        chain.append(parent[chain[-1]])
    flat = np.array(chain[::-1], dtype=np.int64)
    cells = np.stack([flat // cols, flat % cols], axis=1)
    return cells, g[goal] * spec.resolution_m


def segment_cells(a_rc: np.ndarray, b_rc: np.ndarray) -> np.ndarray:
    """Every cell whose closed square the segment between two cell centres touches (exact).

    Cell ``(r, c)`` is the square ``[r - 1/2, r + 1/2] x [c - 1/2, c + 1/2]`` in cell units. Where the
    segment passes exactly through a grid corner, all four cells around the corner are included. The
    crossings are compared in integer arithmetic, so there is no rounding: crossing the j-th column
    boundary happens at t = (2j - 1) / (2 |dc|), the i-th row boundary at t = (2i - 1) / (2 |dr|), and
    scaled by 2 |dr| |dc| both are integers.

    Args:
        a_rc, b_rc: (2,) int ``(row, col)``.
    Returns:
        (K, 2) int64 ``(row, col)``, ordered from a to b (corner extras next to their corner), no repeats.
    """
    r0, c0 = (int(v) for v in np.asarray(a_rc).reshape(2))
    r1, c1 = (int(v) for v in np.asarray(b_rc).reshape(2))
    dr, dc = r1 - r0, c1 - c0
    sr, sc = (1 if dr > 0 else -1), (1 if dc > 0 else -1)
    if dr == 0 or dc == 0:
        n = max(abs(dr), abs(dc))
        steps = np.arange(n + 1, dtype=np.int64)
        return np.stack([r0 + (sr if dr else 0) * steps, c0 + (sc if dc else 0) * steps], axis=1)
    adr, adc = abs(dr), abs(dc)
    t_col = (2 * np.arange(1, adc + 1, dtype=np.int64) - 1) * adr  # column-boundary crossings
    t_row = (2 * np.arange(1, adr + 1, dtype=np.int64) - 1) * adc  # row-boundary crossings
    events = np.union1d(t_col, t_row)
    n_col = np.searchsorted(t_col, events, side="right")
    n_row = np.searchsorted(t_row, events, side="right")
    after = np.stack([r0 + sr * n_row, c0 + sc * n_col], axis=1)
    corner = np.isin(events, t_col) & np.isin(events, t_row)
    parts = [np.array([[r0, c0]], dtype=np.int64)]
    prev = np.vstack([parts[0], after[:-1]])
    for k in range(events.size):
        if corner[k]:
            # Passing through the corner touches the two side cells of the diagonal step as well.
            pr, pc = prev[k]
            parts.append(np.array([[pr + sr, pc], [pr, pc + sc]], dtype=np.int64))
        parts.append(after[k : k + 1])
    return np.vstack(parts)


def line_of_sight(traversable: np.ndarray, a_rc: np.ndarray, b_rc: np.ndarray) -> bool:
    """Whether every cell :func:`segment_cells` returns for a-b is inside the grid and traversable."""
    mask = _check_mask(traversable)
    cells = segment_cells(a_rc, b_rc)
    inside = (
        (cells[:, 0] >= 0)
        & (cells[:, 0] < mask.shape[0])
        & (cells[:, 1] >= 0)
        & (cells[:, 1] < mask.shape[1])
    )
    if not np.all(inside):
        return False
    return bool(np.all(mask[cells[:, 0], cells[:, 1]]))


def smooth_path(traversable: np.ndarray, cells_rc: np.ndarray) -> np.ndarray:
    """Line-of-sight shortcutting ("string pulling") of a grid path, for driving.

    From each kept vertex, skip ahead to the farthest later path cell reached by an unbroken run of
    line-of-sight checks, and keep that one. Every segment of the result passes only through
    traversable cells (exact traversal, :func:`line_of_sight`), and the result is never longer than the
    input (each shortcut replaces a sub-path by a straight segment between its ends).

    Args:
        traversable: (rows, cols) bool mask the input path lies on.
        cells_rc: (P, 2) int ``(row, col)`` path, consecutive cells 8-adjacent.
    Returns:
        (Q, 2) int64 ``(row, col)``, a subsequence of the input with the same first and last cell.
    """
    mask = _check_mask(traversable)
    path = _check_cells(cells_rc, mask.shape, "cells_rc")
    if path.shape[0] <= 2:
        return path.copy()
    if not np.all(mask[path[:, 0], path[:, 1]]):
        raise ValueError("cells_rc leaves the traversable mask")
    keep = [0]
    anchor = 0
    last = path.shape[0] - 1
    while anchor < last:
        j = anchor + 1
        while j < last and line_of_sight(mask, path[anchor], path[j + 1]):
            j += 1
        keep.append(j)
        anchor = j
    return path[np.array(keep)].copy()
