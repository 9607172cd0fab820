"""What one step of a mission looks like from outside: an immutable snapshot.

The :class:`planner.mission.session.Session` produces a :class:`Snapshot` after every step. Exporters,
the CLI's progress line, the browser scene and the HTTP API only read snapshots; nothing writes back.
Arrays inside are made read-only (``flags.writeable = False``) by :func:`frozen`.

Frames and units: every ``*_xy_m`` array is (N, 2) float64 (x, y) in the world frame, metres; every
grid-shaped layer is (rows, cols) on ``grid.spec`` (row grows with +y, see ``planner.grid``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from planner.grid import OccupancyGrid
from planner.params import Params
from planner.sim.world import Pose2D

if TYPE_CHECKING:
    from planner.mapping.cloud_integrator import CloudView

Status = Literal["running", "complete", "stuck", "timeout"]
TargetKind = Literal["observation", "exploration"]


def frozen(array: np.ndarray) -> np.ndarray:
    """A read-only view of ``array`` (a copy is not made; the caller must not keep writing to it)."""
    view = np.asarray(array).view()
    view.flags.writeable = False
    return view


EMPTY_XY = frozen(np.zeros((0, 2)))


@dataclass(frozen=True)
class CloudChunk:
    """Points the 3D cloud gained from one RGB-D image: appended once, never changed afterwards.

    Attributes:
        index: 0, 1, 2, ... in the order they were added.
        points_xyz_m: (N, 3) float32 voxel centres in the world frame, metres.
        colors_rgb: (N, 3) uint8.
    """

    index: int
    points_xyz_m: np.ndarray
    colors_rgb: np.ndarray


@dataclass(frozen=True)
class Layers:
    """The planner's intermediate results at this step (the paper's Figs. 4-11), all on the robot's map.

    Attributes:
        informative: (rows, cols) bool, the informative region (Sec. II-B, Fig. 4).
        observed: (rows, cols) bool, informative cells already covered by visited viewpoints.
        skeleton: (rows, cols) bool, the skeleton of the free space (Fig. 5).
        junctions_xy_m: (J, 2) detected junctions, the candidates V'_o-can (Fig. 5).
        aux_candidates_xy_m: (A, 2) auxiliary candidates V'_o-aux of GHEC's last iteration (Fig. 7).
        coverage_count: (rows, cols) uint16, how many candidates see each informative cell (Fig. 8).
        viewpoints_xy_m: (K, 2) the optimal observation viewpoints V_o still to visit (Fig. 9).
        visited_viewpoints_xy_m: (M, 2) observation viewpoints already visited (Fig. 10, blue).
        frontier_clusters_xy_m: one (Ci, 2) array of frontier cell centres per kept cluster.
        exploration_target_xy_m: (2,) the exploration viewpoint V_e, or None.
        route_xy_m: (R, 2) targets in visiting order (Fig. 11); route_kinds[i] says which kind.
        path_xy_m: (P, 2) the path the robot is driving now, from its position.
        lidar_endpoints_xy_m: (B, 2) where the last LIDAR scan's beams ended (the sensor footprint).
    """

    informative: np.ndarray
    observed: np.ndarray
    skeleton: np.ndarray
    junctions_xy_m: np.ndarray
    aux_candidates_xy_m: np.ndarray
    coverage_count: np.ndarray
    viewpoints_xy_m: np.ndarray
    visited_viewpoints_xy_m: np.ndarray
    frontier_clusters_xy_m: tuple[np.ndarray, ...]
    exploration_target_xy_m: np.ndarray | None
    route_xy_m: np.ndarray
    route_kinds: tuple[TargetKind, ...]
    path_xy_m: np.ndarray
    lidar_endpoints_xy_m: np.ndarray


@dataclass(frozen=True)
class Metrics:
    """The mission's figures so far (the paper's Table I and more). Times are simulated unless named wall.

    ``t_s`` is the sum of ``driving_time_s``, ``turning_time_s`` (in place, to each path segment's
    heading) and ``observing_time_s`` (taking images).
    """

    t_s: float
    travelled_distance_m: float
    observation_viewpoints_visited: int
    explored_free_area_m2: float
    informative_coverage: float
    cloud: CloudView = field(repr=False, compare=False)
    replans: int
    wall_time_s: float
    driving_time_s: float = 0.0
    turning_time_s: float = 0.0
    observing_time_s: float = 0.0

    @property
    def cloud_points(self) -> int:
        """Points in the 3D cloud after this step's observations (waits until the background
        integrator has added them; see :mod:`planner.mapping.cloud_integrator`)."""
        return self.cloud.points()


@dataclass(frozen=True)
class HistorySample:
    """One point of the live plots: values at simulated time ``t_s``."""

    t_s: float
    explored_free_area_m2: float
    informative_coverage: float
    travelled_distance_m: float


@dataclass(frozen=True)
class TimelineEvent:
    """Something worth showing on the timeline: a replan, a target reached, a parameter change."""

    t_s: float
    step: int
    kind: str
    text: str


@dataclass(frozen=True)
class Snapshot:
    """The state of a mission after one step. Read it; never write it.

    Attributes:
        step: 0 after reset, then 1, 2, ... per step.
        event: what this step did: "reset", "replan", "explore" (V_e re-chosen on the way),
            "target_reached", "observation", "end".
        status: "running" until the mission ends; status_reason says why it ended, in words.
        pose: the robot's true pose (the sim's; localisation is not simulated).
        trail_xy_m: (T, 2) every pose the robot has been at, in order.
        grid: the robot's own classified occupancy grid.
        cloud: the 3D cloud after this step's observations; :attr:`cloud_chunks` reads it.
        compute_time_s: planner compute time so far, by stage name (wall clock). ``camera`` is the
            planner's own time in observations (queuing the images; at the end, waiting for the
            cloud); ``cloud`` is the background integrator's (waiting for images and adding them),
            which overlaps the other stages.
    """

    world_name: str
    strategy: str
    seed: int
    step: int
    event: str
    status: Status
    status_reason: str
    pose: Pose2D
    trail_xy_m: np.ndarray
    grid: OccupancyGrid
    layers: Layers
    metrics: Metrics
    cloud: CloudView = field(repr=False, compare=False)
    history: tuple[HistorySample, ...]
    timeline: tuple[TimelineEvent, ...]
    params: Params
    compute_time_s: dict[str, float] = field(default_factory=dict)

    @property
    def cloud_chunks(self) -> tuple[CloudChunk, ...]:
        """Every chunk of the 3D cloud after this step, oldest first; a UI sends only the new ones.
        Waits until the background integrator has added this step's images (``cloud.ready`` says
        whether it would)."""
        return self.cloud.chunks()

    @property
    def done(self) -> bool:
        return self.status != "running"
