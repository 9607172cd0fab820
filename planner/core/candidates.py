"""Observation viewpoint candidates from skeleton junctions, in rounds (paper Sec. II-C-1, Fig. 5).

The paper takes the junctions of the free space's skeleton (room centres, corridor crossings) as the
candidates ``V'_o-can``; "if the current set of detected junctions does not cover the entire informative
region, the skeletonization and template matching process are applied on the uncovered free space
iteratively until the coverage area of the informative region by detected junctions is larger than a
threshold th_c". Round by round:

1. Skeletonise the round's free space (:func:`planner.core.skeleton.skeletonize_free_space`) and find
   its junctions (:func:`planner.core.junctions.detect_junctions`, clusters merged within
   ``merge_distance_m``). Round 1 uses all FREE cells of the map.
2. **End points and centres.** Pruning (:mod:`planner.core.skeleton`, step 4) turns the star at a
   room's centre into the end of the branch that enters the room, and leaves a branch end half a
   corridor width before a dead end; both are places from which a robot sees a room or a corridor's
   end, so such skeleton *end points* are candidates too: ends in open space, whose clearance is the
   highest of the skeleton within 3 cells (within 0.5 cell), on a traversable cell. Not the tip of a
   spur fading into a corner (its clearance falls towards the tip) nor an end in a gap under a desk
   (no room for the robot). The template bank also cannot see every room: a loop round a table has
   neither branch point nor end. These rules apply only to connected components (8-connected) of the
   round's free space that hold at least ``min_component_targets`` still-uncovered target cells:
   there, every such end point is a candidate, and a component with neither junction nor candidate
   end gets one at its *centre*: the skeleton pixel of greatest clearance (ties to the one nearest
   the skeleton's centroid), or, when it has no skeleton, its free cell of greatest clearance. So
   every room that still needs looking at gets a candidate.
3. **Snap.** Each point moves to the nearest ``traversable`` cell (the caller's free space inflated by
   the robot radius); a point with none within ``snap_distance_m`` is dropped, and a cell already a
   candidate is not added twice.
4. **Coverage.** The new candidates' coverage (the ``cover`` function) is added to the covered set.
   Stop when the covered share of the target cells reaches ``coverage_threshold``, when a round adds
   no candidate, or after ``max_rounds`` rounds; :attr:`CandidateResult.stop_reason` says which.
5. **Uncovered free space** for the next round: the FREE cells whose nearest target cell (Euclidean,
   between cell centres, through walls) is not yet covered. This is the part of the free space that
   "belongs" to the uncovered stretches of wall, split off from the rest: a room none of whose walls
   were seen becomes a component of its own, a shadowed corner becomes a wedge in front of it, and
   their skeletons give new junctions, ends or centres exactly there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from planner.core.junctions import detect_junctions
from planner.core.skeleton import (
    free_space_clearance_px,
    neighbour_code,
    neighbourhood_tables,
    skeletonize_free_space,
)
from planner.grid import OccupancyGrid

CoverFunction = Callable[[np.ndarray], list[np.ndarray]]

_EIGHT = np.ones((3, 3), dtype=bool)

#: An end point is a candidate only if no skeleton pixel within this many cells has a clearance more
#: than _END_CLEARANCE_SLACK_PX above its own (module docstring, step 2).
_END_WINDOW_PX = 3
_END_CLEARANCE_SLACK_PX = 0.5


@dataclass(frozen=True)
class CandidateResult:
    """Viewpoint candidates ``V'_o-can`` and how they were found.

    Attributes:
        candidates_rc: (N, 2) int64 ``(row, col)`` of traversable cells, in the order found.
        candidates_xy_m: (N, 2) float64 their cell centres (x, y), world frame, metres.
        kinds: (N,) "junction" (a template match), "end" (a skeleton end point) or "centre" (the
            centre of a component with neither).
        found_in_round: (N,) int64 round (1-based) that found each candidate.
        skeleton: (rows, cols) bool, union of the rounds' skeletons.
        rounds: rounds run.
        covered_fraction: share of the target cells the candidates cover (1.0 with no target cell).
        stop_reason: why the rounds stopped, with numbers.
    """

    candidates_rc: np.ndarray
    candidates_xy_m: np.ndarray
    kinds: tuple[str, ...]
    found_in_round: np.ndarray
    skeleton: np.ndarray
    rounds: int
    covered_fraction: float
    stop_reason: str


def observation_candidates(
    grid: OccupancyGrid,
    target_mask: np.ndarray,
    cover: CoverFunction,
    coverage_threshold: float,
    max_rounds: int,
    traversable: np.ndarray,
    *,
    snap_distance_m: float = 1.0,
    merge_distance_m: float = 0.25,
    min_component_targets: int = 20,
) -> CandidateResult:
    """Junction candidates, iterated on the uncovered free space (module docstring).

    Args:
        grid: the robot's map.
        target_mask: (rows, cols) bool, the cells to cover (the unobserved informative region).
        cover: maps (P, 2) viewpoints (x, y) world frame, metres, to P int arrays of the flat
            (row-major) cell indices each sees, e.g. ``CoverageModel.covered_many``.
        coverage_threshold: th_c (``Params.coverage_threshold``), in (0, 1].
        max_rounds: cap on rounds (``Params.junction_max_rounds``), >= 1.
        traversable: (rows, cols) bool, where the robot's centre may be.
        snap_distance_m: farthest a junction may move to reach a traversable cell, metres.
        merge_distance_m: junction detections this close are one junction, metres.
        min_component_targets: uncovered target cells a free-space component needs to get a centre.
    Returns:
        The :class:`CandidateResult`.
    Raises:
        ValueError: a mask of the wrong shape or dtype, or a parameter out of range.
    """
    spec = grid.spec
    target_mask = _mask(target_mask, spec.shape, "target_mask")
    traversable = _mask(traversable, spec.shape, "traversable")
    if not (0.0 < coverage_threshold <= 1.0):
        raise ValueError(f"coverage_threshold must be in (0, 1], got {coverage_threshold}")
    if int(max_rounds) != max_rounds or max_rounds < 1:
        raise ValueError(f"max_rounds must be an integer >= 1, got {max_rounds}")
    for name, value in (
        ("snap_distance_m", snap_distance_m),
        ("merge_distance_m", merge_distance_m),
    ):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value}")
    if min_component_targets < 1:
        raise ValueError(f"min_component_targets must be >= 1, got {min_component_targets}")

    free = grid.free
    skeleton_union = np.zeros(spec.shape, dtype=bool)
    n_target = int(np.count_nonzero(target_mask))
    no_candidates = np.zeros((0, 2), dtype=np.int64)
    if n_target == 0:
        return CandidateResult(
            no_candidates, np.zeros((0, 2)), (), no_candidates[:, 0], skeleton_union, 0, 1.0,
            "nothing to cover: no target cells",
        )  # fmt: skip

    res = spec.resolution_m
    snap_px = snap_distance_m / res
    # Nearest traversable cell of every cell, once: the snap of step 3.
    if traversable.any():
        snap_dist, snap_idx = ndimage.distance_transform_edt(~traversable, return_indices=True)
    else:
        snap_dist, snap_idx = (
            np.full(spec.shape, np.inf),
            np.zeros((2, *spec.shape), dtype=np.int64),
        )
    # Nearest target cell of every cell, once: the partition of step 5.
    _, nearest_target = ndimage.distance_transform_edt(~target_mask, return_indices=True)
    nearest_target_flat = nearest_target[0] * spec.cols + nearest_target[1]

    covered = np.zeros(spec.rows * spec.cols, dtype=bool)
    target_flat = target_mask.ravel()
    found_rc: list[np.ndarray] = []
    kinds: list[str] = []
    rounds_of: list[int] = []
    taken = np.zeros(spec.shape, dtype=bool)
    space = free
    fraction = 0.0
    reason = ""
    rounds = 0
    for round_no in range(1, int(max_rounds) + 1):
        rounds = round_no
        skeleton = skeletonize_free_space(space)
        skeleton_union |= skeleton
        junctions = detect_junctions(skeleton, merge_distance_px=merge_distance_m / res)
        uncovered_target = target_mask & ~covered.reshape(spec.shape)
        ends, centres = _ends_and_centres(
            space, skeleton, junctions, uncovered_target, traversable, min_component_targets
        )
        points = np.concatenate([junctions, ends, centres]).astype(np.int64)
        point_kind = ["junction"] * len(junctions) + ["end"] * len(ends) + ["centre"] * len(centres)

        new_rc, new_kind = [], []
        for (r, c), kind in zip(points, point_kind, strict=True):
            if snap_dist[r, c] > snap_px + 1e-9:
                continue
            sr, sc = int(snap_idx[0, r, c]), int(snap_idx[1, r, c])
            if taken[sr, sc]:
                continue
            taken[sr, sc] = True
            new_rc.append((sr, sc))
            new_kind.append(kind)
        if new_rc:
            rc = np.array(new_rc, dtype=np.int64)
            for cells in cover(spec.cell_to_world(rc)):
                cells = np.asarray(cells, dtype=np.int64)
                covered[cells[target_flat[cells]]] = True
            found_rc.append(rc)
            kinds += new_kind
            rounds_of += [round_no] * len(new_rc)
        fraction = float(np.count_nonzero(covered)) / n_target
        if fraction >= coverage_threshold:
            reason = f"covered {fraction:.2f} >= {coverage_threshold:.2f} after {_rounds(round_no)}"
            break
        if not new_rc:
            reason = f"no new candidates in round {round_no}; covered {fraction:.2f} < {coverage_threshold:.2f}"
            break
        if round_no == max_rounds:
            reason = f"round cap {int(max_rounds)} reached; covered {fraction:.2f} < {coverage_threshold:.2f}"
            break
        space = free & ~covered[nearest_target_flat]

    rc_all = np.concatenate(found_rc) if found_rc else no_candidates
    return CandidateResult(
        candidates_rc=rc_all,
        candidates_xy_m=spec.cell_to_world(rc_all),
        kinds=tuple(kinds),
        found_in_round=np.array(rounds_of, dtype=np.int64),
        skeleton=skeleton_union,
        rounds=rounds,
        covered_fraction=fraction,
        stop_reason=reason,
    )


def _ends_and_centres(
    space: np.ndarray,
    skeleton: np.ndarray,
    junctions: np.ndarray,
    uncovered_target: np.ndarray,
    traversable: np.ndarray,
    min_targets: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(E, 2) end points and (C, 2) centres, int64 ``(row, col)``, of the components in need (step 2)."""
    none = np.zeros((0, 2), dtype=np.int64)
    labels, n = ndimage.label(space, structure=_EIGHT)
    if n == 0:
        return none, none
    need = np.bincount(labels[uncovered_target], minlength=n + 1) >= min_targets
    need[0] = False
    _, _, count = neighbourhood_tables()
    clearance = free_space_clearance_px(space)
    # An end in open space has the highest clearance of the skeleton around it; a spur tip fading
    # into a corner does not.
    around = ndimage.maximum_filter(np.where(skeleton, clearance, 0.0), size=2 * _END_WINDOW_PX + 1)
    is_end = skeleton & (count[neighbour_code(skeleton)] == 1) & need[labels]
    is_end &= traversable & (clearance >= around - _END_CLEARANCE_SLACK_PX)
    ends = np.argwhere(is_end).astype(np.int64)
    need[labels[is_end]] = False
    if junctions.size:
        need[labels[junctions[:, 0], junctions[:, 1]]] = False
    wanted = np.flatnonzero(need)
    if wanted.size == 0:
        return ends, none
    boxes = ndimage.find_objects(labels)
    centres = []
    for lab in wanted:
        box = boxes[lab - 1]
        inside = labels[box] == lab
        on_skeleton = skeleton[box] & inside
        pts = np.argwhere(on_skeleton if on_skeleton.any() else inside)
        value = clearance[box][pts[:, 0], pts[:, 1]]
        best = pts[value >= value.max() - 1e-6]
        centre = best[np.argmin(np.sum((best - pts.mean(axis=0)) ** 2, axis=1))]
        centres.append(centre + np.array([box[0].start, box[1].start]))
    return ends, np.array(centres, dtype=np.int64)


def _rounds(n: int) -> str:
    return f"{n} round" if n == 1 else f"{n} rounds"


def _mask(mask: np.ndarray, shape: tuple[int, int], name: str) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.shape != shape or mask.dtype != np.bool_:
        raise ValueError(
            f"{name} must be a bool array of the grid's shape {shape}, got {mask.shape} {mask.dtype}"
        )
    return mask
