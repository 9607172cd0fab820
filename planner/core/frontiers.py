"""Exploration targets: frontier clusters and the closest-frontier choice (paper Sec. III-A).

The paper takes Yamauchi's frontier-based exploration [5]: a frontier point is a free cell adjacent to
unknown space; frontier points are partitioned into clusters with a distance threshold th_d
(``frontier_cluster_distance_m``, 0.25 m); the centroid of every cluster with more than th_n points
(``frontier_min_cluster_size``, 13) is an exploration viewpoint candidate; the exploration viewpoint
V_e is the candidate closest to the robot (closest-frontier strategy).

Choices where the paper is silent (each documented at its function):

- "Adjacent" is 4-adjacency (a shared edge). Cells beyond the grid are not unknown space: the robot
  cannot map beyond its grid, so its edge is no frontier.
- "Partitioned with a distance threshold" is single linkage: two frontier cells whose centres are
  closer than th_d (strictly) are in one cluster, and clusters are the connected components of that
  relation (a KD-tree finds the pairs).
- A centroid usually lies on or beyond the frontier, inside the inflated band the robot's centre may
  not enter (:mod:`planner.core.traversability`), so the target is the nearest traversable cell
  within ``frontier_snap_distance_m`` of the centroid that the robot can reach and that free space
  joins to the frontier nearby (not a cell behind a wall; :func:`snap_frontier_target`).
- "Closest" is by path length on the traversable mask, not straight-line distance. Reachability is
  the robot's connected component; the path lengths come from one Dijkstra from the robot, which
  may stop at a few times the straight-line distance to the nearest target once that is enough to
  prove which target is closest (:func:`select_exploration_target`, ``all_lengths=False``).

A frontier that cannot be reached is set aside in a :class:`FrontierMemory` with its reason, and tried
again once the map that decided it has changed (a fingerprint of the cells in a window around the
cluster, or of the whole map when the reason is reachability, which depends on the whole map). So the
robot neither keeps choosing a target it cannot reach nor stops while a reachable frontier remains.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import cv2
import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from planner.core.paths import GridGraph
from planner.core.traversability import snap_to_traversable
from planner.grid import Cell, GridSpec, OccupancyGrid

_FOUR = ndimage.generate_binary_structure(2, 1)
_FOUR_U8 = _FOUR.astype(np.uint8)


def _readonly(array: np.ndarray) -> np.ndarray:
    out = np.array(array, copy=True)
    out.flags.writeable = False
    return out


def frontier_cells(grid: OccupancyGrid) -> np.ndarray:
    """Free cells that share an edge with an unknown cell (4-adjacency; the grid's edge is no frontier).

    Args:
        grid: the robot's map.
    Returns:
        (rows, cols) bool.
    """
    unknown = (grid.cells == Cell.UNKNOWN).view(np.uint8)
    # The 4-neighbourhood dilation by OpenCV (a tenth of ndimage's time); off the grid counts as 0.
    near_unknown = cv2.dilate(unknown, _FOUR_U8, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return (grid.cells == Cell.FREE) & near_unknown.view(bool)


@dataclass(frozen=True, eq=False)
class FrontierCluster:
    """One kept frontier cluster.

    Attributes:
        cells_rc: (C, 2) int64 ``(row, col)`` of its frontier cells, row-major order; read-only.
        centroid_xy_m: (2,) float64 mean of its cell centres (x, y), world frame, metres; read-only.
        centroid_rc: (2,) float64 the same centroid as fractional ``(row, col)``; read-only.
        target_rc: (2,) int64 the traversable cell :func:`snap_frontier_target` picks, or None if
            there is none or the cluster was not snapped yet (:func:`with_targets`); reachability from
            the robot is decided by :func:`select_exploration_target`.
        size: C, the number of frontier cells.
    """

    cells_rc: np.ndarray
    centroid_xy_m: np.ndarray
    centroid_rc: np.ndarray
    target_rc: np.ndarray | None
    size: int

    @cached_property
    def key(self) -> tuple[int, int, int]:
        """Identity of the cluster for :class:`FrontierMemory`: (centroid row, centroid col, size)."""
        r, c = np.floor(self.centroid_rc + 0.5).astype(int)
        return (int(r), int(c), self.size)


def cluster_frontiers(
    frontier_mask: np.ndarray,
    spec: GridSpec,
    cluster_distance_m: float,
    min_cluster_size: int,
) -> list[FrontierCluster]:
    """Partition frontier cells by single linkage and keep the clusters larger than th_n.

    Two cells are linked iff their centres are closer than ``cluster_distance_m`` (strictly; on the
    lattice, centres 5 cells apart at 0.05 m, exactly 0.25 m, are not linked). The clusters are the
    connected components of the links, which is single-linkage clustering cut at that distance.

    Args:
        frontier_mask: (rows, cols) bool, from :func:`frontier_cells`.
        spec: the grid's geometry.
        cluster_distance_m: th_d (``Params.frontier_cluster_distance_m``), > 0.
        min_cluster_size: th_n (``Params.frontier_min_cluster_size``); clusters with MORE cells are kept.
    Returns:
        Kept clusters with ``target_rc`` None (see :func:`with_targets`), ordered by their first cell
        in row-major order.
    """
    mask = np.asarray(frontier_mask)
    if mask.ndim != 2 or mask.dtype != np.bool_ or mask.shape != spec.shape:
        raise ValueError(
            f"frontier_mask must be {spec.shape} bool, got {mask.dtype} shape {mask.shape}"
        )
    if not (np.isfinite(cluster_distance_m) and cluster_distance_m > 0):
        raise ValueError(f"cluster_distance_m must be > 0, got {cluster_distance_m}")
    if int(min_cluster_size) != min_cluster_size or min_cluster_size < 0:
        raise ValueError(f"min_cluster_size must be a non-negative integer, got {min_cluster_size}")
    cells = np.argwhere(mask)
    if cells.shape[0] == 0:
        return []
    # Lattice distances are square roots of integers, so shaving 1e-6 cell off the radius turns
    # query_pairs' "<=" into "<" without letting float rounding of th_d / resolution decide.
    radius_cells = cluster_distance_m / spec.resolution_m - 1e-6
    pairs = (
        cKDTree(cells).query_pairs(r=radius_cells, output_type="ndarray")
        if radius_cells > 0
        else None
    )
    n = cells.shape[0]
    if pairs is None or pairs.size == 0:
        labels = np.arange(n)
    else:
        adjacency = coo_matrix(
            (np.ones(pairs.shape[0], dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n)
        )
        _, labels = connected_components(adjacency, directed=False)
    sizes = np.bincount(labels)
    clusters: list[FrontierCluster] = []
    # Labels from connected_components appear in order of their first (row-major) cell.
    for label in np.unique(labels):
        if sizes[label] <= min_cluster_size:
            continue
        members = cells[labels == label]
        centroid_rc = members.mean(axis=0)
        clusters.append(
            FrontierCluster(
                cells_rc=_readonly(members.astype(np.int64)),
                centroid_xy_m=_readonly(spec.cell_to_world(centroid_rc)),
                centroid_rc=_readonly(centroid_rc),
                target_rc=None,
                size=int(members.shape[0]),
            )
        )
    clusters.sort(key=lambda cl: (int(cl.cells_rc[0, 0]), int(cl.cells_rc[0, 1])))
    return clusters


def _snap_window(
    cluster: FrontierCluster, spec: GridSpec, snap_distance_m: float
) -> tuple[slice, slice]:
    """The cells :func:`snap_frontier_target` looks at: the cluster's box grown by the snap distance."""
    margin = math.ceil(snap_distance_m / spec.resolution_m) + 1
    rows, cols = spec.shape
    lo = np.maximum(cluster.cells_rc.min(axis=0) - margin, 0)
    hi = np.minimum(cluster.cells_rc.max(axis=0) + margin + 1, (rows, cols))
    return (slice(int(lo[0]), int(hi[0])), slice(int(lo[1]), int(hi[1])))


def snap_frontier_target(
    cluster: FrontierCluster, grid: OccupancyGrid, allowed: np.ndarray, snap_distance_m: float
) -> np.ndarray | None:
    """The cell to drive to for a frontier: nearest allowed cell to the centroid, on the frontier's side.

    Candidates are ``allowed`` cells within ``snap_distance_m`` of the centroid that lie in the same
    4-connected component of FREE cells as some cell of the cluster, within the window of the cluster's
    box grown by the snap distance. The component test keeps a target from snapping through a wall:
    a cell behind a wall may be near the centroid, but the robot could not see the frontier from there.

    Args:
        cluster: the frontier cluster.
        grid: the robot's map.
        allowed: (rows, cols) bool, e.g. traversable, or traversable and reachable from the robot.
        snap_distance_m: search radius around the centroid, metres.
    Returns:
        (2,) int64 ``(row, col)`` or None.
    """
    mask = np.asarray(allowed)
    if mask.shape != grid.spec.shape or mask.dtype != np.bool_:
        raise ValueError(
            f"allowed must be {grid.spec.shape} bool, got {mask.dtype} shape {mask.shape}"
        )
    if not (np.isfinite(snap_distance_m) and snap_distance_m >= 0):
        raise ValueError(f"snap_distance_m must be >= 0, got {snap_distance_m}")
    snap_cells = snap_distance_m / grid.spec.resolution_m
    window = _snap_window(cluster, grid.spec, snap_distance_m)
    labels, _ = ndimage.label(grid.cells[window] == Cell.FREE, structure=_FOUR)
    local = cluster.cells_rc - (window[0].start, window[1].start)
    touching = np.unique(labels[local[:, 0], local[:, 1]])
    touching = touching[touching > 0]
    near = np.zeros_like(mask)
    near[window] = np.isin(labels, touching) & mask[window]
    return snap_to_traversable(near, cluster.centroid_rc, snap_cells)


def with_targets(
    clusters: list[FrontierCluster],
    grid: OccupancyGrid,
    traversable: np.ndarray,
    snap_distance_m: float,
) -> list[FrontierCluster]:
    """The clusters with ``target_rc`` set by :func:`snap_frontier_target` on the traversable mask."""
    out = []
    for cl in clusters:
        target = snap_frontier_target(cl, grid, traversable, snap_distance_m)
        out.append(replace(cl, target_rc=None if target is None else _readonly(target)))
    return out


# --- memory of frontiers set aside ------------------------------------------------------------


def _window_fingerprint(grid: OccupancyGrid, window: tuple[int, int, int, int]) -> tuple[str, int]:
    r0, r1, c0, c1 = window
    patch = np.ascontiguousarray(grid.cells[r0:r1, c0:c1])
    digest = hashlib.blake2b(patch.tobytes(), digest_size=16)
    digest.update(np.array(patch.shape, dtype=np.int64).tobytes())
    return digest.hexdigest(), int(np.count_nonzero(patch != Cell.UNKNOWN))


@dataclass(frozen=True)
class SetAsideFrontier:
    """A frontier cluster the robot does not try now, and why.

    Attributes:
        key: the cluster's :attr:`FrontierCluster.key` (centroid cell and size).
        centroid_xy_m: (x, y) of the centroid, world frame, metres.
        reason: human-readable, with numbers (e.g. "unreachable from the robot at (1.20, 3.45)").
        window_rc: ``(row0, row1, col0, col1)`` half-open window of cells whose change releases it
            (the whole grid for reachability reasons).
        grid_shape: (rows, cols) of the map it was decided on (a different shape releases it).
        fingerprint: hash of the cell classes in the window when it was set aside.
        known_cells: how many cells in the window were known (free or occupied) then.
    """

    key: tuple[int, int, int]
    centroid_xy_m: tuple[float, float]
    reason: str
    window_rc: tuple[int, int, int, int]
    grid_shape: tuple[int, int]
    fingerprint: str
    known_cells: int

    def still_holds(self, grid: OccupancyGrid) -> bool:
        """Whether the map inside the window is unchanged (so the decision still stands)."""
        if grid.spec.shape != self.grid_shape:
            return False
        return _window_fingerprint(grid, self.window_rc)[0] == self.fingerprint


@dataclass(frozen=True)
class FrontierMemory:
    """Frontier clusters set aside, keyed by location. Immutable: every update returns a new memory."""

    entries: tuple[SetAsideFrontier, ...] = ()

    def lookup(self, cluster: FrontierCluster) -> SetAsideFrontier | None:
        """The entry for this cluster (same centroid cell and size), or None."""
        key = cluster.key
        for entry in self.entries:
            if entry.key == key:
                return entry
        return None

    def set_aside(
        self,
        cluster: FrontierCluster,
        reason: str,
        grid: OccupancyGrid,
        *,
        margin_m: float,
        whole_map: bool = False,
    ) -> FrontierMemory:
        """A memory with ``cluster`` set aside for ``reason`` until the map around it changes.

        Also for the caller's own failures (e.g. the robot reached the target and the frontier stayed).

        Args:
            cluster: the cluster.
            reason: why, in words, with numbers.
            grid: the robot's map the decision was made on.
            margin_m: the window is the cluster's bounding box grown by this much (>= 0).
            whole_map: watch the whole map instead (for decisions that depend on all of it).
        """
        return self._set_aside(cluster, reason, grid, margin_m, whole_map, {})

    def _set_aside(
        self,
        cluster: FrontierCluster,
        reason: str,
        grid: OccupancyGrid,
        margin_m: float,
        whole_map: bool,
        fingerprints: dict[tuple[int, int, int, int], tuple[str, int]],
    ) -> FrontierMemory:
        """:meth:`set_aside`, hashing each window of ``grid`` once per ``fingerprints`` cache."""
        if not (np.isfinite(margin_m) and margin_m >= 0):
            raise ValueError(f"margin_m must be >= 0, got {margin_m}")
        rows, cols = grid.spec.shape
        if whole_map:
            window = (0, rows, 0, cols)
        else:
            margin = math.ceil(margin_m / grid.spec.resolution_m) + 1
            lo = cluster.cells_rc.min(axis=0) - margin
            hi = cluster.cells_rc.max(axis=0) + margin + 1
            window = (
                max(0, int(lo[0])),
                min(rows, int(hi[0])),
                max(0, int(lo[1])),
                min(cols, int(hi[1])),
            )
        if window not in fingerprints:
            fingerprints[window] = _window_fingerprint(grid, window)
        fingerprint, known = fingerprints[window]
        entry = SetAsideFrontier(
            key=cluster.key,
            centroid_xy_m=(float(cluster.centroid_xy_m[0]), float(cluster.centroid_xy_m[1])),
            reason=reason,
            window_rc=window,
            grid_shape=grid.spec.shape,
            fingerprint=fingerprint,
            known_cells=known,
        )
        kept = tuple(e for e in self.entries if e.key != cluster.key)
        return FrontierMemory((*kept, entry))

    def refreshed(self, grid: OccupancyGrid) -> tuple[FrontierMemory, tuple[SetAsideFrontier, ...]]:
        """(memory without the entries whose window changed, the entries released for another try)."""
        # Entries share windows (every reachability entry watches the whole map): hash each once.
        current: dict[tuple[int, int, int, int], str] = {}
        holds = []
        for e in self.entries:
            if grid.spec.shape != e.grid_shape:
                holds.append(False)
                continue
            if e.window_rc not in current:
                current[e.window_rc] = _window_fingerprint(grid, e.window_rc)[0]
            holds.append(current[e.window_rc] == e.fingerprint)
        still = tuple(e for e, ok in zip(self.entries, holds, strict=True) if ok)
        released = tuple(e for e in self.entries if e not in still)
        return FrontierMemory(still), released


@dataclass(frozen=True, eq=False)
class ExplorationChoice:
    """The outcome of choosing the exploration viewpoint V_e.

    Attributes:
        cluster: the chosen cluster, or None if no frontier can be tried.
        target_rc: (2,) int64 the cell to drive to (traversable, reachable), or None.
        target_xy_m: (2,) float64 its centre (x, y), world frame, metres, or None.
        path_length_m: path length from the robot to the target (inf when there is none).
        clusters: every kept cluster that was considered.
        path_lengths_m: (K,) float64 path length to each cluster's target, inf if set aside.
        set_aside: entries for the clusters of ``clusters`` that are set aside now (with reasons).
        released: entries released by map changes since the last call (tried again this time).
        memory: the memory to pass to the next call.
        reason: why there is no target ('' when there is one).
        search_limit_m: how far (path length, metres) the search from the robot went: inf unless
            ``all_lengths=False`` found the closest target within a smaller limit, in which case
            ``path_lengths_m`` is inf for the targets beyond it (they are farther than the chosen one).
    """

    cluster: FrontierCluster | None
    target_rc: np.ndarray | None
    target_xy_m: np.ndarray | None
    path_length_m: float
    clusters: tuple[FrontierCluster, ...]
    path_lengths_m: np.ndarray
    set_aside: tuple[SetAsideFrontier, ...]
    released: tuple[SetAsideFrontier, ...]
    memory: FrontierMemory = field(default_factory=FrontierMemory)
    reason: str = ""
    search_limit_m: float = math.inf


def select_exploration_target(
    clusters: list[FrontierCluster] | tuple[FrontierCluster, ...],
    graph: GridGraph,
    grid: OccupancyGrid,
    robot_rc: np.ndarray,
    memory: FrontierMemory,
    *,
    snap_distance_m: float,
    robot_radius_m: float,
    all_lengths: bool = True,
) -> ExplorationChoice:
    """The closest frontier by path length (Yamauchi's closest-frontier strategy, III-A).

    Steps: release memory entries whose map changed; start from the traversable cell nearest the
    robot (within ``snap_distance_m``); the robot's connected component of the graph is what it can
    reach; each cluster not set aside gets as target the nearest *reachable* traversable cell within
    ``snap_distance_m`` of its centroid on the frontier's side (:func:`snap_frontier_target`). A
    cluster with no traversable cell there is set aside watching its box grown by snap distance +
    robot radius (the cells that decide it); one whose traversable cells there are all unreachable is
    set aside watching the whole map (reachability is global, and a change anywhere may open a way).
    A Dijkstra from the start gives the path length to every target; the smallest wins, ties go to the
    earlier cluster. The robot's own start cell is the nearest traversable cell to it (the robot may
    stand inside the inflated band after a close pass).

    With ``all_lengths=False`` the Dijkstra stops at a limit L, first 1.5 x the straight-line
    distance to the nearest target + 0.5 m (no path is shorter than that distance, and indoors the
    closest is rarely more than a few tenths longer), doubled until some target lies within L. The
    choice is the same as with every length: the limited search gives every node within L exactly
    the unlimited value (:meth:`GridGraph.path_cells`), so every target whose path length is <= L
    (in particular the closest one, and any tied with it, if some target was found) has its exact
    length, and every target not found is longer than L, so longer than the one found. Only
    ``path_lengths_m`` differs: inf beyond ``search_limit_m``. The searched disc grows
    geometrically, so the repeats cost at most a constant factor over the last search, which is
    usually over a few metres instead of the whole map.

    Args:
        clusters: from :func:`cluster_frontiers` on the same map (targets are recomputed here).
        graph: :class:`GridGraph` of the traversable mask of ``grid``.
        grid: the robot's map (for fingerprints).
        robot_rc: (2,) int ``(row, col)`` of the robot.
        memory: the previous call's ``choice.memory`` (``FrontierMemory()`` at first).
        snap_distance_m: ``Params.frontier_snap_distance_m``.
        robot_radius_m: ``Params.robot_radius_m`` (sizes the watched window).
        all_lengths: the exact path length to every target (True), or only as far as needed to find
            the closest (False; usually a search over a few metres instead of the whole map).
    Returns:
        The choice, with the updated memory.
    """
    return _select(
        tuple(clusters),
        graph,
        grid,
        robot_rc,
        memory,
        snap_distance_m=snap_distance_m,
        robot_radius_m=robot_radius_m,
        all_lengths=all_lengths,
        snapped=None,
    )


def _select(
    clusters: tuple[FrontierCluster, ...],
    graph: GridGraph,
    grid: OccupancyGrid,
    robot_rc: np.ndarray,
    memory: FrontierMemory,
    *,
    snap_distance_m: float,
    robot_radius_m: float,
    all_lengths: bool,
    snapped: list[np.ndarray | None] | None,
) -> ExplorationChoice:
    """:func:`select_exploration_target`; ``snapped`` may give each cluster's target on
    ``graph.traversable`` already computed with ``snap_distance_m`` (as :func:`with_targets` does)."""
    if graph.spec != grid.spec:
        raise ValueError(f"graph spec {graph.spec} does not match grid spec {grid.spec}")
    if not (np.isfinite(snap_distance_m) and snap_distance_m >= 0):
        raise ValueError(f"snap_distance_m must be >= 0, got {snap_distance_m}")
    spec = grid.spec
    memory, released = memory.refreshed(grid)
    lengths = np.full(len(clusters), np.inf)
    snap_cells = snap_distance_m / spec.resolution_m
    fingerprints: dict[tuple[int, int, int, int], tuple[str, int]] = {}

    def none(reason: str, mem: FrontierMemory) -> ExplorationChoice:
        aside = tuple(e for cl in clusters if (e := mem.lookup(cl)) is not None)
        return ExplorationChoice(
            None, None, None, math.inf, clusters, lengths, aside, released, mem, reason
        )

    robot = np.asarray(robot_rc, dtype=np.float64).reshape(2)
    rx, ry = spec.cell_to_world(robot)
    if not clusters:
        return none("no frontier cluster larger than the minimum size", memory)
    start = snap_to_traversable(graph.traversable, robot, snap_cells)
    if start is None:
        return none(
            f"the robot at ({rx:.2f}, {ry:.2f}) has no traversable cell within {snap_distance_m:.2f} m",
            memory,
        )
    # The start's connected component is exactly the set of cells a search from it reaches.
    labels = graph.component_labels
    reachable = labels == labels[start[0], start[1]]
    targets: list[np.ndarray | None] = [None] * len(clusters)
    for i, cluster in enumerate(clusters):
        if memory.lookup(cluster) is not None:
            continue
        cx, cy = cluster.centroid_xy_m
        on_traversable = (
            snapped[i]
            if snapped is not None
            else snap_frontier_target(cluster, grid, graph.traversable, snap_distance_m)
        )
        if on_traversable is None:
            memory = memory._set_aside(
                cluster,
                f"no traversable cell within {snap_distance_m:.2f} m of centroid ({cx:.2f}, {cy:.2f})",
                grid,
                snap_distance_m + robot_radius_m,
                False,
                fingerprints,
            )
            continue
        # The nearest traversable candidate, if reachable, is also the nearest reachable one (and the
        # smallest (row, col) among ties there, as it was among the larger set): no second snap. And
        # with no reachable cell in the snap window at all there is no reachable candidate either.
        if reachable[on_traversable[0], on_traversable[1]]:
            target = np.asarray(on_traversable, dtype=np.int64)
        elif not reachable[_snap_window(cluster, spec, snap_distance_m)].any():
            target = None
        else:
            target = snap_frontier_target(cluster, grid, reachable, snap_distance_m)
        if target is None:
            memory = memory._set_aside(
                cluster,
                f"centroid ({cx:.2f}, {cy:.2f}) is unreachable from the robot at ({rx:.2f}, {ry:.2f})",
                grid,
                0.0,
                True,
                fingerprints,
            )
            continue
        targets[i] = target
    found = [i for i, t in enumerate(targets) if t is not None]
    if not found:
        return none(f"all {len(clusters)} frontier clusters are set aside", memory)
    target_rc = np.array([targets[i] for i in found], dtype=np.int64)
    target_nodes = graph.node_of[target_rc[:, 0], target_rc[:, 1]]
    limit_m = math.inf
    if not all_lengths:
        straight_m = float(np.min(np.hypot(*(target_rc - start).T))) * spec.resolution_m
        limit_m = 1.5 * straight_m + 0.5
    while True:
        node_m = graph.node_distances_from(start[None, :], limit_m=limit_m)[0]
        lengths[found] = node_m[target_nodes]
        # Every target is reachable (same component as the start), so a large enough limit finds one.
        if np.any(np.isfinite(lengths)) or not np.isfinite(limit_m):
            break
        limit_m *= 2.0
    best = int(np.argmin(lengths))
    target = targets[best]
    assert target is not None
    aside = tuple(e for cl in clusters if (e := memory.lookup(cl)) is not None)
    return ExplorationChoice(
        cluster=clusters[best],
        target_rc=_readonly(target),
        target_xy_m=_readonly(spec.cell_to_world(target)),
        path_length_m=float(lengths[best]),
        clusters=clusters,
        path_lengths_m=_readonly(lengths),
        set_aside=aside,
        released=released,
        memory=memory,
        search_limit_m=limit_m,
    )


def choose_exploration_target(
    grid: OccupancyGrid,
    graph: GridGraph,
    robot_rc: np.ndarray,
    memory: FrontierMemory,
    *,
    cluster_distance_m: float,
    min_cluster_size: int,
    snap_distance_m: float,
    robot_radius_m: float,
    all_lengths: bool = True,
) -> ExplorationChoice:
    """Frontier cells, clusters and the closest reachable one in one call (III-A end to end).

    Args:
        grid: the robot's map.
        graph: :class:`GridGraph` of ``traversable_mask(grid, robot_radius_m)``.
        robot_rc: (2,) int ``(row, col)`` of the robot.
        memory: the previous choice's memory.
        cluster_distance_m, min_cluster_size: th_d and th_n.
        snap_distance_m, robot_radius_m, all_lengths: as in :func:`select_exploration_target`.
    """
    clusters = with_targets(
        cluster_frontiers(frontier_cells(grid), grid.spec, cluster_distance_m, min_cluster_size),
        grid,
        np.asarray(graph.traversable),
        snap_distance_m,
    )
    # with_targets snapped on graph.traversable with the same distance: the selection reuses that.
    return _select(
        tuple(clusters),
        graph,
        grid,
        robot_rc,
        memory,
        snap_distance_m=snap_distance_m,
        robot_radius_m=robot_radius_m,
        all_lengths=all_lengths,
        snapped=[cl.target_rc for cl in clusters],
    )
