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

A whole-map Dijkstra costs tens of milliseconds at 400 x 400, so searches that need only what is near
stop early: every query takes ``limit_m`` (nodes beyond it come back inf, those within it get exactly
the unlimited values), :meth:`GridGraph.path_to` grows a limit from the octile distance until it reaches
its target, and :attr:`GridGraph.component_labels` says up front whether a path exists at all. For the
route's ordering, :func:`coarse_pairwise_path_lengths` searches a lattice ``factor`` times coarser
whose every path is a real fine path (lengths a little too long, never too short).

:func:`smooth_path` shortens a grid path for driving by line-of-sight shortcutting. Line of sight is
checked by exact cell traversal (:func:`segment_cells`): every cell whose closed square the segment
between two cell centres touches, corners included, must be traversable, which is the same rule the
graph applies to diagonal steps.
"""

from __future__ import annotations

import heapq
import math
from functools import cached_property

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from planner.grid import GridSpec

SQRT2 = math.sqrt(2.0)
_FOUR = ndimage.generate_binary_structure(2, 1)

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


def _check_limit(limit_m: float) -> float:
    limit = float(limit_m)
    if not limit >= 0.0:  # also refuses NaN
        raise ValueError(f"limit_m must be >= 0 metres (inf for no limit), got {limit_m}")
    return limit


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


def _lattice_csr(mask: np.ndarray, step: int, resolution_m: float) -> sparse.csr_matrix:
    """The graph of the mask's cells ``(step * R, step * C)``: 8 moves of ``step`` fine cells each.

    Node (R, C) exists iff fine cell ``(step * R, step * C)`` is traversable; nodes are numbered in
    row-major order. A move is an edge iff the straight run of ``step`` fine steps is a path of the fine
    graph (every cell on it traversable, and for a diagonal run both orthogonal cells of each fine
    diagonal step): so every lattice path is a real fine path of the same length. ``step`` 1 is the
    fine graph itself.

    Args:
        mask: (rows, cols) bool fine traversable mask.
        step: lattice spacing in fine cells, >= 1.
        resolution_m: fine cell size, metres.
    Returns:
        (N, N) CSR of edge lengths in metres, N the number of lattice nodes, symmetric.
    """
    rows, cols = mask.shape
    lat_rows, lat_cols = -(-rows // step), -(-cols // step)
    pad = step
    padded = np.zeros((lat_rows * step + 2 * pad, lat_cols * step + 2 * pad), dtype=bool)
    padded[pad : pad + rows, pad : pad + cols] = mask

    def fine(dr: int, dc: int) -> np.ndarray:
        """(lat_rows, lat_cols) view: fine cell (step R + dr, step C + dc) of every lattice node."""
        r0, c0 = pad + dr, pad + dc
        return padded[r0 : r0 + lat_rows * step : step, c0 : c0 + lat_cols * step : step]

    nodes = fine(0, 0)
    n = int(np.count_nonzero(nodes))
    node_pad = np.full((lat_rows + 2, lat_cols + 2), -1, dtype=np.int32)
    node_pad[1:-1, 1:-1][nodes] = np.arange(n, dtype=np.int32)
    # For each node its up-to-8 neighbours in the fixed order of _OFFSETS, which (node ids being
    # row-major) is ascending, so the CSR needs no sort. Shifted views read with the node mask give
    # each column in node order without index arrays.
    valid = np.empty((n, len(_OFFSETS)), dtype=bool)
    neighbour = np.empty((n, len(_OFFSETS)), dtype=np.int32)
    for k, (dr, dc, _) in enumerate(_OFFSETS):
        ok = fine(step * dr, step * dc)
        for s in range(step):
            if s:
                ok = ok & fine(s * dr, s * dc)
            if dr and dc:
                # Both orthogonal cells of a diagonal step must be traversable: no corner cutting.
                ok = ok & fine((s + 1) * dr, s * dc) & fine(s * dr, (s + 1) * dc)
        valid[:, k] = ok[nodes]
        neighbour[:, k] = node_pad[1 + dr : 1 + dr + lat_rows, 1 + dc : 1 + dc + lat_cols][nodes]
    cost = np.array([w for _, _, w in _OFFSETS]) * (step * resolution_m)
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.count_nonzero(valid, axis=1), out=indptr[1:])
    indices = neighbour[valid]
    data = np.broadcast_to(cost, valid.shape)[valid]
    return sparse.csr_matrix((data, indices, indptr), shape=(n, n))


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
        n = rr.size
        node_of[rr, cc] = np.arange(n)
        node_of.flags.writeable = False
        self.node_of = node_of
        self.cells_rc = np.stack([rr, cc], axis=1).astype(np.int64)
        self.cells_rc.flags.writeable = False

        self.csr = _lattice_csr(mask, 1, spec.resolution_m)

    @property
    def n_nodes(self) -> int:
        return int(self.cells_rc.shape[0])

    @cached_property
    def component_labels(self) -> np.ndarray:
        """(rows, cols) int32 read-only: the connected component of each traversable cell (> 0), 0 elsewhere.

        The graph's components are exactly the 4-connected components of the mask: a diagonal edge
        needs both orthogonal cells traversable, so its two ends are also joined by two axis steps.
        One labelling (~1 ms at 400 x 400) answers "is there a path at all?" for any pair, which a
        Dijkstra only answers by exhausting the source's whole component.
        """
        labels, _ = ndimage.label(self.traversable, structure=_FOUR)
        labels = labels.astype(np.int32, copy=False)
        labels.flags.writeable = False
        return labels

    @cached_property
    def _component_sizes(self) -> np.ndarray:
        return np.bincount(self.component_labels.ravel())

    def node_distances_from(self, sources_rc: np.ndarray, *, limit_m: float = np.inf) -> np.ndarray:
        """Path lengths from each source to every node.

        Args:
            sources_rc: (S, 2) or (2,) int ``(row, col)`` inside the grid. A source that is not
                traversable is not in the graph: its row is all inf.
            limit_m: stop each search at this path length, metres (>= 0): nodes farther away come back
                inf. Nodes within it get exactly the unlimited search's value (see :meth:`path_cells`).
        Returns:
            (S, N) float64 metres, inf where unreachable (or beyond ``limit_m``); columns follow
            :attr:`cells_rc`.
        """
        limit = _check_limit(limit_m)
        cells = _check_cells(sources_rc, self.spec.shape, "sources_rc")
        nodes = self.node_of[cells[:, 0], cells[:, 1]]
        out = np.full((cells.shape[0], self.n_nodes), np.inf)
        valid = nodes >= 0
        if np.any(valid) and self.n_nodes:
            out[valid] = csgraph.dijkstra(
                self.csr, directed=True, indices=nodes[valid], limit=limit
            )
        return out

    def distances_from(self, sources_rc: np.ndarray, *, limit_m: float = np.inf) -> np.ndarray:
        """Distance fields from each source over the whole grid.

        Args:
            sources_rc: (S, 2) int ``(row, col)`` inside the grid (non-traversable: all inf).
            limit_m: as in :meth:`node_distances_from` (cells beyond it are inf).
        Returns:
            (S, rows, cols) float64 metres, inf where unreachable (or beyond ``limit_m``) and on
            non-traversable cells.
        """
        node_d = self.node_distances_from(sources_rc, limit_m=limit_m)
        out = np.full((node_d.shape[0], *self.spec.shape), np.inf)
        out[:, self.cells_rc[:, 0], self.cells_rc[:, 1]] = node_d
        return out

    def _end_nodes(
        self, source_rc: np.ndarray, target_rc: np.ndarray
    ) -> tuple[np.ndarray, int, int]:
        src = _check_cells(source_rc, self.spec.shape, "source_rc")[0]
        dst = _check_cells(target_rc, self.spec.shape, "target_rc")[0]
        return src, int(self.node_of[src[0], src[1]]), int(self.node_of[dst[0], dst[1]])

    def _chain(self, pred: np.ndarray, s: int, t: int) -> np.ndarray:
        chain = [t]
        while chain[-1] != s:
            chain.append(int(pred[chain[-1]]))
        return self.cells_rc[np.array(chain[::-1])].copy()

    def path_cells(
        self, source_rc: np.ndarray, target_rc: np.ndarray, *, limit_m: float = np.inf
    ) -> np.ndarray | None:
        """A shortest path between two cells.

        With a finite ``limit_m`` the search stops there. The distances it settles are exactly the
        unlimited search's: Dijkstra gives each node the minimum over its settled neighbours u of
        ``d(u) + w``, every neighbour on a shortest way to a node within the limit is itself within it,
        and the floating-point sums are the same. The path may still be a different one of several
        equally long paths (ties leave the priority queue in another order when fewer nodes are in it).

        Args:
            source_rc, target_rc: (2,) int ``(row, col)`` inside the grid.
            limit_m: search no farther than this path length, metres (>= 0).
        Returns:
            (P, 2) int64 ``(row, col)`` from source to target inclusive, or None if either cell is not
            traversable or the target cannot be reached (within ``limit_m``).
        """
        limit = _check_limit(limit_m)
        src, s, t = self._end_nodes(source_rc, target_rc)
        if s < 0 or t < 0:
            return None
        if s == t:
            return src[None, :].copy()
        dist, pred = csgraph.dijkstra(
            self.csr, directed=True, indices=s, return_predecessors=True, limit=limit
        )
        if not np.isfinite(dist[t]):
            return None
        return self._chain(pred, s, t)

    def path(
        self, source_rc: np.ndarray, target_rc: np.ndarray, *, limit_m: float = np.inf
    ) -> np.ndarray | None:
        """Like :meth:`path_cells`, as (P, 2) float64 (x, y) cell centres in the world frame, metres."""
        cells = self.path_cells(source_rc, target_rc, limit_m=limit_m)
        return None if cells is None else self.spec.cell_to_world(cells)

    def path_to(self, source_rc: np.ndarray, target_rc: np.ndarray) -> np.ndarray | None:
        """A shortest path between two cells, searching only as far as the target needs.

        Same contract and same path length as :meth:`path_cells` (the cells may differ among equally
        long paths). A target in another component (:attr:`component_labels`) is None at once, with no
        search. Otherwise Dijkstra runs with a limit of 1.5 x the octile distance + 1 m (the octile
        distance is the exact path length in open space, so an unobstructed target is found in one
        search over a disc about that size) and doubles the limit until the target is settled; the
        searched area grows geometrically, so the repeats cost at most a constant factor over the last
        one. Scipy has no bidirectional or goal-directed search; the limit is what keeps the search
        from sweeping the whole map for a near target.

        Args:
            source_rc, target_rc: (2,) int ``(row, col)`` inside the grid.
        Returns:
            (P, 2) int64 ``(row, col)`` from source to target inclusive, or None if either cell is not
            traversable or there is no path.
        """
        src, s, t = self._end_nodes(source_rc, target_rc)
        if s < 0 or t < 0:
            return None
        if s == t:
            return src[None, :].copy()
        labels = self.component_labels
        dst = self.cells_rc[t]
        label = labels[src[0], src[1]]
        if label != labels[dst[0], dst[1]]:
            return None
        res = self.spec.resolution_m
        dr, dc = abs(int(dst[0] - src[0])), abs(int(dst[1] - src[1]))
        octile_m = (max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)) * res
        # No path in a component of K cells is longer than K diagonal steps.
        longest_m = float(self._component_sizes[label]) * SQRT2 * res
        limit = 1.5 * octile_m + 1.0
        while True:
            if limit >= longest_m:
                limit = np.inf
            dist, pred, _ = csgraph.dijkstra(
                self.csr,
                directed=True,
                indices=s,
                return_predecessors=True,
                limit=limit,
                min_only=True,
            )
            if np.isfinite(dist[t]):
                return self._chain(pred, s, t)
            if not np.isfinite(limit):
                return None
            limit *= 2.0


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


def _window_distances(
    mask: np.ndarray, centres_rc: np.ndarray, half: int, resolution_m: float
) -> np.ndarray:
    """Exact path lengths on the fine graph restricted to a window around each centre.

    Bellman-Ford on all windows at once (numpy over the stack, a handful of sweeps for windows this
    small) instead of one Dijkstra per window. It reaches the same values bit for bit: with positive
    edge lengths the equations ``d(v) = min_u fl(d(u) + w(u, v))``, ``d(centre) = 0`` have one solution,
    which is what Dijkstra computes too.

    Args:
        mask: (rows, cols) bool fine traversable mask.
        centres_rc: (S, 2) int64 ``(row, col)`` traversable cells inside the grid.
        half: the window is ``2 * half + 1`` cells square, centred on the point; cells off the grid
            are not traversable.
        resolution_m: cell size, metres.
    Returns:
        (S, 2 half + 1, 2 half + 1) float64 metres; window cell (a, b) of centre (r, c) is fine cell
        ``(r - half + a, c - half + b)``; inf where not reachable inside the window.
    """
    rows, cols = mask.shape
    size = 2 * half + 1
    padded = np.zeros((rows + 2 * half, cols + 2 * half), dtype=bool)
    padded[half : half + rows, half : half + cols] = mask
    span = np.arange(size)
    win = padded[
        (centres_rc[:, 0, None] + span)[:, :, None], (centres_rc[:, 1, None] + span)[:, None, :]
    ]
    dist = np.full(win.shape, np.inf)
    dist[:, half, half] = 0.0
    # The same edge lengths as the CSR of _lattice_csr (bit for bit).
    cost = np.array([w for _, _, w in _OFFSETS]) * (1 * resolution_m)
    moves = []
    for k, (dr, dc, _) in enumerate(_OFFSETS):
        # Edges from s = (y, x) to t = (y + dr, x + dc), as slices of the window.
        t_r, t_c = slice(max(dr, 0), size + min(dr, 0)), slice(max(dc, 0), size + min(dc, 0))
        s_r, s_c = slice(max(-dr, 0), size + min(-dr, 0)), slice(max(-dc, 0), size + min(-dc, 0))
        ok = win[:, t_r, t_c] & win[:, s_r, s_c]
        if dr and dc:
            ok &= win[:, t_r, s_c] & win[:, s_r, t_c]  # no corner cutting
        moves.append((t_r, t_c, s_r, s_c, ~ok, cost[k]))
    while True:
        before = dist.copy()
        for t_r, t_c, s_r, s_c, blocked, w in moves:
            step = dist[:, s_r, s_c] + w
            step[blocked] = np.inf
            np.minimum(dist[:, t_r, t_c], step, out=dist[:, t_r, t_c])
        if np.array_equal(dist, before):
            return dist


def coarse_pairwise_path_lengths(
    traversable: np.ndarray,
    spec: GridSpec,
    points_rc: np.ndarray,
    factor: int = 2,
    *,
    fine_graph: GridGraph | None = None,
) -> np.ndarray:
    """Approximate :func:`pairwise_path_lengths` on a graph ``factor`` times coarser, for route order.

    The route's 2-opt only needs the path lengths to compare orders (III-B); searching a graph with
    ``factor**2`` times fewer nodes makes each of the n Dijkstra runs about that much cheaper.

    Construction (every edge is a real fine path, so no length comes out too short):

    - The lattice of fine cells ``(factor * R, factor * C)`` that are traversable, with the 8 moves of
      ``factor`` fine steps (``factor * resolution_m`` axis, ``factor * sqrt(2) * resolution_m``
      diagonal), each an edge only if its straight run of fine steps is a path of the fine graph
      (:func:`_lattice_csr`). Unlike blocks that need all their cells traversable, the lattice keeps
      the runs along walls and through doors that the fine paths use.
    - Each point becomes an extra node joined to every lattice node within ``2 * factor`` fine cells
      of it (Chebyshev), and to every other point there, with the exact fine path length inside that
      window; a point that reaches no lattice node there tries windows twice as wide, up to
      ``16 * factor``.

    - The lattice can miss what the fine graph has: a passage narrower than ``factor`` fine cells of
      traversable space, or a point in such a sliver (on a robot's partial map, frontier targets
      often are). The fine graph's connected components (one labelling) show every pair of points
      that is joined but came out inf; for each component with such a pair one exact fine Dijkstra
      from one of its points (the one in most such pairs) fixes them all, through that point.
    - Finally the matrix is closed under the triangle inequality through the points
      (Floyd-Warshall on n x n), which only shortens entries to other real path lengths.

    So every result is the length of a real fine path: never shorter than the exact length (up to
    rounding), and inf exactly where :func:`pairwise_path_lengths` is inf; exact for points close
    together, and exact everywhere at ``factor=1``.

    Error: in open space lattice paths are exactly octile, and the ends join the lattice by exact
    fine paths; the excess comes from paths that hug a wall or pass a door off the lattice lines (up
    to ``factor - 1`` cells aside). Measured on 200 random maps of rooms with doors 0.9-1.3 m wide
    (robot radius 0.25 m, 0.05 m cells, 12 points each): at most 0.17 m per leg at factor 2, 0.35 m at
    factor 3; on env_a's ground truth (15 points) 0.14 m at factor 2. The tests bound it by
    5% + 0.2 m. A pair fixed through a far point may be longer (a real detour), which only happens
    where the lattice has no way at all.

    Cost: the lattice Dijkstras (``factor**2`` times fewer nodes than the fine graph), plus, only when
    the lattice misses a connection, one fine Dijkstra per affected component (and building the fine
    graph's CSR unless ``fine_graph`` is given).

    Args:
        traversable: (rows, cols) bool fine mask.
        spec: the fine grid's geometry (``resolution_m`` scales the lengths).
        points_rc: (n, 2) int fine ``(row, col)`` inside the grid.
        factor: lattice spacing in fine cells, >= 1.
        fine_graph: the :class:`GridGraph` of this very mask, if the caller has it: its components
            and CSR are reused instead of computed here.
    Returns:
        (n, n) float64 metres, exactly symmetric, 0 on the diagonal, inf between points with no
        path; a point that is not traversable has no path to anything else.
    """
    mask = _check_mask(traversable)
    if mask.shape != spec.shape:
        raise ValueError(f"traversable shape {mask.shape} does not match spec {spec.shape}")
    if fine_graph is not None and (
        fine_graph.spec != spec or not np.array_equal(fine_graph.traversable, mask)
    ):
        raise ValueError("fine_graph must be the GridGraph of this traversable mask and spec")
    if int(factor) != factor or factor < 1:
        raise ValueError(f"factor must be an integer >= 1, got {factor}")
    f = int(factor)
    cells = _check_cells(points_rc, mask.shape, "points_rc")
    n = cells.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    rows, cols = mask.shape
    lattice = mask[::f, ::f]
    lattice_csr = _lattice_csr(mask, f, spec.resolution_m)
    n_coarse = lattice_csr.shape[0]
    lattice_node = np.full(lattice.shape, -1, dtype=np.int64)
    lattice_node[lattice] = np.arange(n_coarse)

    # Links of each point to the lattice and to nearby points: exact fine path lengths inside a
    # window of 2 * factor cells around the point. A point whose window holds no lattice node it can
    # reach (a target in a sliver of traversable space) tries windows twice as wide, up to 16 factor.
    on_mask = mask[cells[:, 0], cells[:, 1]]
    src = np.flatnonzero(on_mask)
    link_from: list[np.ndarray] = []
    link_to: list[np.ndarray] = []
    link_m: list[np.ndarray] = []
    pair_m = np.full((n, n), np.inf)
    todo, half = src, 2 * f
    while todo.size and half <= 16 * f:
        local = _window_distances(mask, cells[todo], half, spec.resolution_m)
        offsets = np.arange(-half, half + 1)
        fine_r = cells[todo, 0, None] + offsets  # (S, W) fine row of each window row
        fine_c = cells[todo, 1, None] + offsets
        lattice_r = (fine_r % f == 0) & (fine_r >= 0) & (fine_r < rows)
        lattice_c = (fine_c % f == 0) & (fine_c >= 0) & (fine_c < cols)
        # A finite window distance means a traversable cell, so each selected cell is a lattice node.
        s_idx, wr, wc = np.nonzero(
            lattice_r[:, :, None] & lattice_c[:, None, :] & np.isfinite(local)
        )
        link_from.append(n_coarse + todo[s_idx])
        link_to.append(lattice_node[fine_r[s_idx, wr] // f, fine_c[s_idx, wc] // f])
        link_m.append(local[s_idx, wr, wc])
        # Point to point: j inside i's window.
        delta = cells[src][None, :, :] - cells[todo][:, None, :]  # (T, S, 2): j - i
        ii, jj = np.nonzero(np.all(np.abs(delta) <= half, axis=2))
        d = local[ii, half + delta[ii, jj, 0], half + delta[ii, jj, 1]]
        np.minimum.at(pair_m, (todo[ii], src[jj]), d)
        todo = np.setdiff1d(todo, todo[s_idx])
        half *= 2
    # Both directions are the same path (min against rounding); each pair once.
    pair_m = np.minimum(pair_m, pair_m.T)
    ii, jj = np.nonzero(np.triu(np.isfinite(pair_m), k=1))
    link_from.append(n_coarse + ii)
    link_to.append(n_coarse + jj)
    link_m.append(pair_m[ii, jj])
    link_from = np.concatenate(link_from)
    link_to = np.concatenate(link_to)
    link_m = np.concatenate(link_m)

    size = n_coarse + n
    coo = lattice_csr.tocoo()
    # Each link once per direction, no duplicates (a COO -> CSR conversion would add them up); explicit
    # zero lengths (two points on one cell) stay edges for csgraph.
    graph = sparse.csr_matrix(
        (
            np.concatenate([coo.data, link_m, link_m]),
            (
                np.concatenate([coo.row, link_from, link_to]).astype(np.int64),
                np.concatenate([coo.col, link_to, link_from]).astype(np.int64),
            ),
        ),
        shape=(size, size),
    )
    out = np.full((n, n), np.inf)
    sources = np.flatnonzero(on_mask)
    if sources.size:
        dist = csgraph.dijkstra(graph, directed=True, indices=n_coarse + sources)
        out[sources] = dist[:, n_coarse:]
    out = np.minimum(out, out.T)
    np.fill_diagonal(out, 0.0)

    # The lattice can miss a passage, or a point in a sliver, that the fine graph has. The fine
    # components say which pairs are joined. A point with no link at all gets its exact fine row; then
    # for each component still holding a joined pair that came out inf, one exact fine Dijkstra from
    # its point in most such pairs joins them all, through that point.
    labels = (
        fine_graph.component_labels
        if fine_graph is not None
        else ndimage.label(mask, structure=_FOUR)[0]
    )
    point_label = np.where(on_mask, labels[cells[:, 0], cells[:, 1]], 0)
    fine = {} if fine_graph is None else {"csr": fine_graph.csr, "node": fine_graph.node_of}

    def exact_rows(points: np.ndarray) -> None:
        if "csr" not in fine:
            fine["csr"] = _lattice_csr(mask, 1, spec.resolution_m)
            fine["node"] = np.full(mask.shape, -1, dtype=np.int64)
            fine["node"][mask] = np.arange(fine["csr"].shape[0])
        node = fine["node"]
        rows_m = csgraph.dijkstra(
            fine["csr"], directed=True, indices=node[cells[points, 0], cells[points, 1]]
        )
        exact = np.where(on_mask[None, :], rows_m[:, node[cells[:, 0], cells[:, 1]]], np.inf)
        out[points, :] = np.minimum(out[points, :], exact)
        out[:, points] = np.minimum(out[:, points], out[points, :].T)
        out[points, :] = out[:, points].T
        out[points, points] = 0.0

    linked = np.zeros(n, dtype=bool)
    linked[link_from - n_coarse] = True
    linked[link_to[link_to >= n_coarse] - n_coarse] = True
    # (Only where its component holds another point: alone, inf is already exact.)
    shared = np.bincount(point_label, minlength=int(point_label.max()) + 1)[point_label] > 1
    lonely = np.flatnonzero(on_mask & ~linked & shared)
    if lonely.size:
        exact_rows(lonely)
    while True:
        missed = (
            (point_label[:, None] == point_label[None, :])
            & (point_label[:, None] > 0)
            & np.isinf(out)
        )
        if not missed.any():
            break
        p = int(np.argmax(missed.sum(axis=1)))
        exact_rows(np.array([p]))
        np.minimum(out, out[:, p : p + 1] + out[p : p + 1, :], out=out)
    # Closed under the triangle inequality through the points: each entry a concatenation of real
    # paths, so still never shorter than exact, and a metric as the route's 2-opt expects.
    for k in range(n):
        np.minimum(out, out[:, k : k + 1] + out[k : k + 1, :], out=out)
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


def _sight_from(mask: np.ndarray, a_rc: np.ndarray, b_rc: np.ndarray) -> np.ndarray:
    """:func:`line_of_sight` from one cell to many at once, for segments inside the grid.

    The closed square of cell (r, c) meets the segment from a to b (cell centres) iff (r, c) lies in the
    segment's bounding box and ``2 |dr (c - c_a) - dc (r - r_a)| <= |dr| + |dc|`` (the square's
    half-extent along the line's normal); inside the box the segment and the infinite line meet the
    same squares. So along the longer axis each step touches an interval of at most three cells of
    the other axis, computed in integers; this is exactly the set :func:`segment_cells` returns.

    Args:
        mask: (rows, cols) bool.
        a_rc: (2,) int64 ``(row, col)`` inside the grid.
        b_rc: (K, 2) int64 ``(row, col)`` inside the grid.
    Returns:
        (K,) bool: every cell the segment a-b touches is True in ``mask``.
    """
    k = b_rc.shape[0]
    d = b_rc - a_rc
    col_major = np.abs(d[:, 1]) >= np.abs(d[:, 0])
    # (major, minor) coordinates, oriented so the major axis increases from the start.
    d_major = np.where(col_major, d[:, 1], d[:, 0])
    d_minor = np.where(col_major, d[:, 0], d[:, 1])
    major0 = np.where(col_major, a_rc[1], a_rc[0])
    minor0 = np.where(col_major, a_rc[0], a_rc[1])
    flip = d_major < 0
    major0 = np.where(flip, major0 + d_major, major0)
    minor0 = np.where(flip, minor0 + d_minor, minor0)
    d_minor = np.where(flip, -d_minor, d_minor)
    d_major = np.abs(d_major)
    counts = d_major + 1
    seg = np.repeat(np.arange(k), counts)
    u = np.arange(seg.size) - np.repeat(np.cumsum(counts) - counts, counts)
    m = d_minor[seg]
    h = (d_major + np.abs(d_minor))[seg]
    den = 2 * np.maximum(d_major, 1)[seg]  # a == b: u = 0, h = 0, so v = 0 whatever den is
    lo = -((h - 2 * m * u) // den)  # ceil((2 m u - h) / den)
    hi = (2 * m * u + h) // den
    lo = np.maximum(lo, np.minimum(m, 0))
    hi = np.minimum(hi, np.maximum(m, 0))
    major = (major0[seg] + u)[:, None]
    minor = (minor0[seg] + lo)[:, None] + np.arange(3)
    inside = minor <= (minor0[seg] + hi)[:, None]
    major = np.broadcast_to(major, minor.shape)
    cm = col_major[seg][:, None]
    rr = np.where(cm, minor, major)[inside]
    cc = np.where(cm, major, minor)[inside]
    blocked = ~mask[rr, cc]
    seg_of = np.broadcast_to(seg[:, None], minor.shape)[inside]
    return np.bincount(seg_of[blocked], minlength=k) == 0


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
        # j advances while path[j + 1] is in sight of the anchor; the sight checks go in batches
        # (growing, since long runs in sight are common) and j stops before the first one that fails.
        j = anchor + 1
        batch = 16
        while j < last:
            ahead = np.arange(j + 1, min(j + batch, last) + 1)
            seen = _sight_from(mask, path[anchor], path[ahead])
            if not seen.all():
                j = int(ahead[np.argmin(seen)]) - 1
                break
            j = int(ahead[-1])
            batch *= 2
        keep.append(j)
        anchor = j
    return path[np.array(keep)].copy()
