"""The robot's side of a mission: what it knows, what it plans, and the event loop of Sec. III.

:class:`MissionPlanner` holds only what the robot itself has built from its sensors: the log-odds
occupancy map (from LIDAR scans), the voxel cloud (from RGB-D images), the informative cells already
observed, and its plans (observation viewpoints V_o, exploration viewpoint V_e, the route V). It acts
through a :class:`planner.sim.simulator.RobotBody`, which exposes sensors and motion and nothing of
the ground truth.

One :meth:`MissionPlanner.advance` runs the loop of Sec. III until the next planner event:

1. classify the map; the traversable mask is the free space inflated by the robot's radius (III-B);
2. choose V_e, the closest reachable frontier cluster (III-A);
3. ask the strategy whether to generate viewpoints now (th_f, or the map is complete; III-B);
   generation covers only informative cells not yet observed;
4. re-route V = V_e ∪ V_o (2-opt + Or-opt over A*/Dijkstra path lengths) when new V_o appeared or V_e
   moved more than th_t; otherwise V_e is updated in place;
5. drive to the route's first target, scanning every ``lidar_scan_spacing_m``; while heading for V_e,
   stop every ``exploration_recheck_distance_m`` to re-choose V_e; at an observation viewpoint take
   ``camera_pan_positions`` RGB-D images, add them to the cloud (on a worker thread, see
   :mod:`planner.mapping.cloud_integrator`) and mark what they covered.

Events: "replan" (viewpoints generated or route re-planned), "explore" (V_e re-chosen on the way),
"target_reached" (V_e reached), "observation", "end".
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from planner.core.coverage import CoverageModel, SensorModel
from planner.core.frontiers import (
    ExplorationChoice,
    FrontierMemory,
    choose_exploration_target,
    cluster_frontiers,
    frontier_cells,
)
from planner.core.informative import (
    InformativeRegion,
    informative_mask,
    informative_region,
    without_observed,
)
from planner.core.paths import GridGraph, coarse_pairwise_path_lengths, smooth_path
from planner.core.rooms import closed_rooms, room_neighbours, segment_rooms
from planner.core.tour import plan_route
from planner.core.traversability import reachable_mask, snap_to_traversable, traversable_mask
from planner.core.viewpoints import ViewpointPlan, plan_observation_viewpoints
from planner.grid import GridSpec, OccupancyGrid
from planner.mapping.cloud import VoxelCloud
from planner.mapping.cloud_integrator import CloudIntegrator
from planner.mapping.occupancy import LogOddsMap
from planner.mapping.raycast import traverse_grid
from planner.mission.snapshot import (
    EMPTY_XY,
    HistorySample,
    Layers,
    Metrics,
    Snapshot,
    TimelineEvent,
    frozen,
)
from planner.mission.strategies import GenerationState, IntegratedStrategy, SeparateStrategy
from planner.params import Params
from planner.sim.lidar import LidarScan

#: A target closer than this to the robot counts as reached, metres.
REACHED_TOLERANCE_M = 0.15
#: Guard against a loop that neither drives nor returns (each iteration either drives or returns).
MAX_ITERATIONS_PER_STEP = 200
#: Planner events in a row without simulated time passing that end a mission as stuck.
MAX_IDLE_STEPS = 50
#: Generations beyond this on a complete map end the mission (a safety net; never reached in tests).
MAX_TOPUP_GENERATIONS = 20


@dataclass(frozen=True)
class Target:
    """One entry of the route V: an observation viewpoint or the exploration viewpoint."""

    kind: str  # "observation" | "exploration"
    xy_m: tuple[float, float]


class MissionPlanner:
    """The robot's knowledge and plans; see the module docstring for the loop."""

    def __init__(
        self,
        spec: GridSpec,
        params: Params,
        strategy: IntegratedStrategy | SeparateStrategy,
        rng: np.random.Generator,
        *,
        background_cloud: bool = True,
    ) -> None:
        self.spec = spec
        self.params = params
        self._pending_params: Params | None = None
        self.strategy = strategy
        self.rng = rng
        self.map = LogOddsMap.from_params(spec, params)
        # The 3D map, built on a worker thread from each observation's images (the planner never
        # reads it: what an observation covered comes from the coverage model).
        self.cloud_integrator = CloudIntegrator(
            VoxelCloud(params.cloud_voxel_size_m), background=background_cloud
        )
        self._cloud_view = self.cloud_integrator.view()
        self.observed = np.zeros(spec.shape, dtype=bool)
        self.route: list[Target] = []
        self.visited: list[tuple[float, float]] = []
        self.reached: list[dict] = []
        self.memory = FrontierMemory()
        self.choice: ExplorationChoice | None = None
        self.exploration_done = False
        self.frontier_check_due = True
        self.route_target_ve: np.ndarray | None = None  # V_e when the route was last planned
        self.route_dirty = False
        self.generations = 0
        self.topups = 0
        self.free_at_generation_m2 = 0.0
        self.generated_on_complete_map = False
        self.plan: ViewpointPlan | None = None
        self.path_xy_m = EMPTY_XY
        self.last_scan: LidarScan | None = None
        self.replans = 0
        self.status = "running"
        self.status_reason = ""
        self.history: list[HistorySample] = []
        self.timeline: list[TimelineEvent] = []
        self.compute_s: dict[str, float] = defaultdict(float)
        self.step_index = 0
        self._idle_steps = 0
        self.last_progress_t_s = 0.0
        self._progress_key = (-1, -1)
        self._map_version = 0
        self._cache_version = -1
        self._grid: OccupancyGrid | None = None
        self._traversable: np.ndarray | None = None
        self._graph: GridGraph | None = None
        self._region_version = -1
        self._region_mask: np.ndarray | None = None
        self._model_key: tuple[int, int] | None = None
        self._model: CoverageModel | None = None
        self._credited_version = -1
        self._full_region_version = -1
        self._full_region: InformativeRegion | None = None
        self._rooms_version = -1
        self._closed_rooms: np.ndarray | None = None
        self._rooms_memory: FrontierMemory | None = None
        self._planned = np.zeros(spec.shape, dtype=bool)  # cells a rooms-only generation planned

    # --- parameters and notes --------------------------------------------------------------------
    def set_params(self, params: Params) -> None:
        """Queue new parameters; they take effect at the next replan (Sec. III-B re-planning)."""
        self._pending_params = params

    def note(self, kind: str, text: str, t_s: float | None = None) -> None:
        t = self.history[-1].t_s if t_s is None and self.history else (t_s or 0.0)
        self.timeline.append(TimelineEvent(float(t), self.step_index, kind, text))

    # --- the loop --------------------------------------------------------------------------------
    def begin(self, body) -> None:
        """Take the first scan where the robot stands."""
        self._integrate(body.scan())
        self._record(body)
        self.note(
            "start",
            f"{self.strategy.name} mission from ({body.pose.x_m:.2f}, {body.pose.y_m:.2f})",
            0.0,
        )

    def advance(self, body) -> str:
        """Run the loop until the next planner event; returns the event's name."""
        self.step_index += 1
        t_before = body.t_s
        event = self._advance(body)
        self._idle_steps = self._idle_steps + 1 if body.t_s == t_before and event != "end" else 0
        if self._idle_steps >= MAX_IDLE_STEPS:
            event = self._end(
                "stuck", f"{MAX_IDLE_STEPS} planner events in a row without the robot moving", body
            )
        self._record(body)
        return event

    def _advance(self, body) -> str:
        p = self.params
        for _ in range(MAX_ITERATIONS_PER_STEP):
            if body.t_s >= p.mission_time_limit_s:
                return self._end(
                    "timeout",
                    f"simulated time {body.t_s:.0f} s reached the cap of {p.mission_time_limit_s:.0f} s",
                    body,
                )
            if body.t_s - self.last_progress_t_s > p.stuck_time_s:
                return self._end(
                    "stuck",
                    f"no new map cells or observed cells for {body.t_s - self.last_progress_t_s:.0f} s "
                    f"(cap {p.stuck_time_s:.0f} s)",
                    body,
                )
            grid, traversable, graph = self._maps()
            robot_rc = self._robot_cell(body, traversable)

            if self.frontier_check_due:
                self._choose_exploration(grid, graph, body)
            replanned = self._maybe_generate(grid, traversable, body)
            replanned |= self._maybe_reroute(graph, robot_rc, body)
            if replanned:
                self.replans += 1
                return "replan"

            if not self.route:
                if not self.exploration_done:
                    # V_e exists but is not in the route: the re-route above puts it there.
                    self.route_dirty = True
                    continue
                return self._finish_or_top_up(grid, traversable, body)

            target = self.route[0]
            if target.kind == "observation" and not self._worth_visiting(target, grid):
                self.route.pop(0)
                self.note(
                    "drop",
                    f"viewpoint ({target.xy_m[0]:.2f}, {target.xy_m[1]:.2f}) would add too little now",
                )
                continue
            target_rc = self.spec.world_to_cell(np.array(target.xy_m))
            if robot_rc is None:
                return self._end(
                    "stuck",
                    f"the robot at ({body.pose.x_m:.2f}, {body.pose.y_m:.2f}) has no traversable cell nearby",
                    body,
                )
            t0 = time.perf_counter()
            cells = graph.path_to(robot_rc, target_rc) if traversable[tuple(target_rc)] else None
            path = (
                None if cells is None else self.spec.cell_to_world(smooth_path(traversable, cells))
            )
            self.compute_s["route"] += time.perf_counter() - t0
            if path is None:
                self.route.pop(0)
                self.note(
                    "drop",
                    f"{target.kind} target ({target.xy_m[0]:.2f}, {target.xy_m[1]:.2f}): no path from the robot",
                )
                if target.kind == "exploration":
                    self.frontier_check_due = True
                continue
            path = path_from_robot(
                self.spec, np.array([body.pose.x_m, body.pose.y_m]), path, traversable
            )
            self.path_xy_m = frozen(path)
            limit = p.exploration_recheck_distance_m if target.kind == "exploration" else np.inf
            result = body.drive(
                path,
                max_distance_m=limit,
                # Past the time cap the drive stops at the next scan, so a mission ends "timeout"
                # within one scan spacing of its cap instead of finishing a long leg first.
                on_scan=lambda scan, path=path: (
                    self._on_scan(scan, path) and body.t_s < p.mission_time_limit_s
                ),
            )
            if not result.reached:
                if target.kind == "exploration":
                    grid, _, graph = self._maps()
                    self._choose_exploration(grid, graph, body)
                    return "explore"
                continue  # the path was blocked by something new: plan it again
            self.route.pop(0)
            self.path_xy_m = EMPTY_XY
            if target.kind == "observation":
                self._observe(body, target)
                self.frontier_check_due = True
                return "observation"
            self.reached.append(
                {"kind": "exploration", "x_m": body.pose.x_m, "y_m": body.pose.y_m, "t_s": body.t_s}
            )
            self.frontier_check_due = True
            return "target_reached"
        return self._end(
            "stuck", f"no event after {MAX_ITERATIONS_PER_STEP} planning iterations", body
        )

    # --- pieces of the loop ----------------------------------------------------------------------
    def _maps(self) -> tuple[OccupancyGrid, np.ndarray, GridGraph]:
        if self._cache_version != self._map_version:
            t0 = time.perf_counter()
            p = self.params
            self._grid = self.map.classify(p.map_occupied_probability, p.map_free_probability)
            traversable = traversable_mask(self._grid, p.robot_radius_m)
            # Scans of known space often leave the inflated mask as it was (about 40 % of the
            # rebuilds on env_a): the graph of an equal mask is the same graph.
            if self._graph is None or not np.array_equal(traversable, self._traversable):
                self._traversable = traversable
                self._graph = GridGraph(traversable, self.spec)
            self._cache_version = self._map_version
            self.compute_s["mapping"] += time.perf_counter() - t0
        assert self._grid is not None and self._traversable is not None and self._graph is not None
        return self._grid, self._traversable, self._graph

    def _robot_cell(self, body, traversable: np.ndarray) -> np.ndarray | None:
        rc = self.spec.world_to_cell(np.array([body.pose.x_m, body.pose.y_m]))
        snap_cells = self.params.frontier_snap_distance_m / self.spec.resolution_m
        return snap_to_traversable(traversable, rc, snap_cells)

    def _choose_exploration(self, grid: OccupancyGrid, graph: GridGraph, body) -> None:
        p = self.params
        t0 = time.perf_counter()
        robot_rc = self.spec.world_to_cell(np.array([body.pose.x_m, body.pose.y_m]))
        rc = robot_rc
        from_robot = True
        observations = [t for t in self.route if t.kind == "observation"]
        if p.route_exploration_last and observations:
            # The route ends at V_e: exploration resumes where the observations end, so V_e is the
            # frontier closest to the last observation viewpoint, not to where the robot happens to
            # be on its way there. Chosen from the robot, V_e would jump between frontiers as the
            # robot moves, and every jump beyond th_t re-orders the route to end somewhere else.
            rc = self.spec.world_to_cell(np.array(observations[-1].xy_m))
            from_robot = False
        memory = self.memory
        for _ in range(MAX_ITERATIONS_PER_STEP):
            choice = choose_exploration_target(
                grid,
                graph,
                rc,
                memory,
                cluster_distance_m=p.frontier_cluster_distance_m,
                min_cluster_size=p.frontier_min_cluster_size,
                snap_distance_m=p.frontier_snap_distance_m,
                robot_radius_m=p.robot_radius_m,
                all_lengths=False,
            )
            if not from_robot and choice.target_xy_m is None:
                # Nothing to explore from the last observation viewpoint (its cell no longer
                # traversable on the grown map, say): that says nothing about the frontiers the robot
                # can reach, so ask again from the robot, with the memory as it was.
                rc, from_robot, memory = robot_rc, True, self.memory
                continue
            if (
                not from_robot
                or choice.cluster is None
                or choice.path_length_m > REACHED_TOLERANCE_M
            ):
                break
            # The robot stands on this frontier's target and the frontier is still there: the unknown
            # cells behind it cannot be seen from here. Set it aside until the map around it changes,
            # so the robot neither spins on it nor stops while other frontiers remain (III-A).
            cx, cy = choice.cluster.centroid_xy_m
            memory = choice.memory.set_aside(
                choice.cluster,
                f"reached its target but the frontier at ({cx:.2f}, {cy:.2f}) remains",
                grid,
                margin_m=p.frontier_snap_distance_m + p.robot_radius_m,
            )
        self.compute_s["frontiers"] += time.perf_counter() - t0
        before = set(id(e) for e in self.memory.entries)
        for entry in choice.memory.entries:
            if id(entry) not in before:
                self.note("frontier", f"set aside: {entry.reason}", body.t_s)
        for entry in choice.released:
            self.note("frontier", f"tried again (map changed): {entry.reason}", body.t_s)
        self.memory = choice.memory
        self.choice = choice
        self.frontier_check_due = False
        was_done = self.exploration_done
        self.exploration_done = choice.target_xy_m is None
        if self.exploration_done and not was_done:
            self.note("explored", f"no reachable frontier left: {choice.reason}", body.t_s)
        ve = [t for t in self.route if t.kind == "exploration"]
        if self.exploration_done:
            self.route = [t for t in self.route if t.kind != "exploration"]
            return
        new = Target("exploration", (float(choice.target_xy_m[0]), float(choice.target_xy_m[1])))
        moved_far = self.route_target_ve is None or (
            np.hypot(*(np.asarray(new.xy_m) - self.route_target_ve)) > p.replan_target_shift_m
        )
        if not ve:
            # V_e was reached (or dropped): the new one takes its place at the front, unless it moved
            # more than th_t from the V_e the route was planned with (III-B).
            self.route.insert(0, new)
            self.route_dirty |= moved_far
        elif self.route_target_ve is None or (
            np.hypot(*(np.asarray(new.xy_m) - self.route_target_ve)) > p.replan_target_shift_m
        ):
            self.route_dirty = True
            self.route = [new if t.kind == "exploration" else t for t in self.route]
        else:
            self.route = [new if t.kind == "exploration" else t for t in self.route]

    def _closed_room_cells(self, grid: OccupancyGrid) -> np.ndarray:
        """(rows, cols) bool: the free cells of rooms (:mod:`planner.core.rooms`) that hold no
        frontier the exploration still pursues (a kept cluster not set aside in the memory) and
        that join at most one other room.

        Frontiers set aside (behind furniture, out of reach) and clusters of at most th_n cells do
        not keep a room open: the robot will not map them, so the room is as finished as it gets.
        """
        # The memory is immutable (each update is a new object), so identity says it changed.
        if self._rooms_version != self._map_version or self._rooms_memory is not self.memory:
            p = self.params
            t0 = time.perf_counter()
            labels, count = segment_rooms(grid, p.room_door_width_m, p.room_min_core_area_m2)
            frontier = np.zeros(self.spec.shape, dtype=bool)
            for cluster in cluster_frontiers(
                frontier_cells(grid),
                self.spec,
                p.frontier_cluster_distance_m,
                p.frontier_min_cluster_size,
            ):
                if self.memory.lookup(cluster) is None:
                    frontier[cluster.cells_rc[:, 0], cluster.cells_rc[:, 1]] = True
            # A room that joins two or more others (a corridor) waits for the complete map: its walls
            # are best seen from the doorways of the rooms along it, which that plan shares between
            # the room and the corridor; planned alone it takes viewpoints of its own.
            hub = room_neighbours(labels, count).sum(axis=1) >= 2
            self._closed_rooms = closed_rooms(labels, count, frontier) & ~hub[labels]
            self._rooms_version = self._map_version
            self._rooms_memory = self.memory
            self.compute_s["viewpoints"] += time.perf_counter() - t0
        assert self._closed_rooms is not None
        return self._closed_rooms

    def _closed_rooms_only(self) -> bool:
        """Whether generations now plan only closed rooms (while an integrated mission explores)."""
        return (
            self.params.observation_closed_rooms_only
            and self.strategy.observes_while_exploring
            and not self.exploration_done
        )

    def _generation_state(self, grid: OccupancyGrid) -> GenerationState:
        # Planning only closed rooms, th_f counts the free area of closed rooms: a generation is due
        # once that much more of the map is finished, not merely known.
        known_free_m2 = (
            float(np.count_nonzero(self._closed_room_cells(grid))) * self.spec.cell_area_m2
            if self._closed_rooms_only()
            else grid.free_area_m2()
        )
        return GenerationState(
            known_free_m2=known_free_m2,
            free_at_last_generation_m2=self.free_at_generation_m2,
            generations=self.generations,
            exploration_done=self.exploration_done,
            generated_on_complete_map=self.generated_on_complete_map,
            observation_targets_left=sum(t.kind == "observation" for t in self.route),
        )

    def _maybe_generate(
        self, grid: OccupancyGrid, traversable: np.ndarray, body, force: bool = False
    ) -> bool:
        state = self._generation_state(grid)
        if not force and not self.strategy.should_generate(state, self.params):
            return False
        if self._pending_params is not None:
            self.params = self._pending_params
            self._pending_params = None
            self.note("params", "new parameters in effect", body.t_s)
        t0 = time.perf_counter()
        self._credit_visited(grid)
        robot_rc = self._robot_cell(body, traversable)
        reachable = (
            reachable_mask(traversable, robot_rc)
            if robot_rc is not None
            else np.zeros_like(traversable)
        )
        rooms_only = self._closed_rooms_only()
        if rooms_only:
            # Each closed room is planned once while exploring: its cells not planned before, to
            # observation_room_coverage_threshold of them (cells observed already through a door
            # count). What its viewpoints leave uncovered waits for the generation on the complete
            # map, which reaches th_c over the whole map and may leave its hardest cells out, where a
            # plan of each room to th_c pays a viewpoint per room for that room's last corners.
            fresh = self.informative_mask(grid) & self._closed_room_cells(grid) & ~self._planned
            n_all = int(np.count_nonzero(fresh))
            n_observed = int(np.count_nonzero(fresh & self.observed))
            self._planned |= fresh
        else:
            # th_c is a share of the whole informative region of the current map (II-C-1); cells
            # already observed count, so a generation only has to cover what is still missing of
            # that share.
            n_all, n_observed = self._informative_counts(grid)
        th = (
            self.params.observation_room_coverage_threshold
            if rooms_only
            else self.params.coverage_threshold
        )
        needed = (th * n_all - n_observed) / max(n_all - n_observed, 1)
        self.generations += 1
        self.free_at_generation_m2 = state.known_free_m2
        self.generated_on_complete_map |= self.exploration_done
        if needed <= 0:
            self.note(
                "viewpoints",
                f"generation {self.generations}: coverage already at th_c, none needed",
                body.t_s,
            )
            return False
        gen_params = self.params.with_updates({"coverage_threshold": min(1.0, needed)})
        skip = self.observed
        settle_m = self.params.observation_settle_distance_m
        if (
            settle_m > 0
            and not self.exploration_done
            and self.choice is not None
            and self.choice.clusters
        ):
            # Cells near a frontier the robot still has to explore are not settled: the walls and
            # furniture that decide where they are best seen from are not mapped yet, so a later
            # generation plans them.
            frontier = np.zeros(self.spec.shape, dtype=bool)
            for cluster in self.choice.clusters:
                frontier[cluster.cells_rc[:, 0], cluster.cells_rc[:, 1]] = True
            near = (
                ndimage.distance_transform_edt(~frontier, sampling=self.spec.resolution_m)
                < settle_m
            )
            skip = self.observed | near
        if rooms_only:
            # A room with a frontier left is not finished: its furniture, and the doorway that may
            # see it together with the corridor, are not mapped yet, so a later generation plans it.
            skip = skip | ~fresh
        plan = plan_observation_viewpoints(
            grid, skip, reachable, gen_params, self.rng, tables_from=self._model
        )
        self.compute_s["viewpoints"] += time.perf_counter() - t0
        self.plan = plan
        # A rooms-only plan adds to the viewpoints planned for the rooms before it (they cover other
        # cells); any other plan replaces them (it covers all that is left).
        keep = [t for t in self.route if t.kind == "exploration" or rooms_only]
        self.route = keep + [
            Target("observation", (float(x), float(y))) for x, y in plan.viewpoints_xy_m
        ]
        self.route_dirty = True
        self.note(
            "viewpoints",
            f"generation {self.generations} (to cover {min(1.0, needed):.3f} of {n_all - n_observed} unobserved cells): {plan.summary}",
            body.t_s,
        )
        return True

    def _maybe_reroute(self, graph: GridGraph, robot_rc: np.ndarray | None, body) -> bool:
        if not self.route_dirty:
            return False
        self.route_dirty = False
        if (
            self.choice is not None
            and self.choice.target_xy_m is not None
            and not self.exploration_done
        ):
            if not any(t.kind == "exploration" for t in self.route):
                ve = self.choice.target_xy_m
                self.route.insert(0, Target("exploration", (float(ve[0]), float(ve[1]))))
        if robot_rc is None or not self.route:
            return bool(self.route)
        t0 = time.perf_counter()
        points = np.vstack(
            [robot_rc[None, :], self.spec.world_to_cell(np.array([t.xy_m for t in self.route]))]
        )
        # Route order needs only comparable lengths: a graph twice as coarse, every edge a real path
        # (never shorter than the exact length, at most a few cm longer per leg), is 4x cheaper.
        dist = coarse_pairwise_path_lengths(
            graph.traversable, self.spec, points, factor=2, fine_graph=graph
        )
        ve_index = [i + 1 for i, t in enumerate(self.route) if t.kind == "exploration"]
        if ve_index and self.params.route_exploration_last and len(self.route) > 1:
            # Ending at V_e: a constant larger than any open path on every edge at V_e makes each
            # visit of V_e in the middle cost two constants and at the end one, so the optimum ends
            # there; the constant is the same for every order ending at V_e, so it changes nothing else.
            finite = dist[np.isfinite(dist)]
            big = 10.0 * (float(finite.sum()) + 1.0)
            k = ve_index[0]
            dist = dist.copy()
            dist[k, :] += big
            dist[:, k] += big
            dist[k, k] = 0.0
        result = plan_route(dist)
        dropped = [self.route[i - 1] for i, _ in result.dropped]
        for t in dropped:
            self.note(
                "drop",
                f"{t.kind} target ({t.xy_m[0]:.2f}, {t.xy_m[1]:.2f}) unreachable: {dict(result.dropped)}",
            )
        self.route = [self.route[i - 1] for i in result.order]
        ve = [t for t in self.route if t.kind == "exploration"]
        self.route_target_ve = np.asarray(ve[0].xy_m) if ve else None
        self.compute_s["route"] += time.perf_counter() - t0
        self._note_route(body)
        return True

    def _note_route(self, body) -> None:
        shown = " ".join(f"{t.kind[0]}({t.xy_m[0]:.1f}, {t.xy_m[1]:.1f})" for t in self.route[:12])
        more = f" and {len(self.route) - 12} more" if len(self.route) > 12 else ""
        self.note(
            "route",
            f"route of {len(self.route)} targets (o: observation, e: exploration): {shown}{more}",
            body.t_s,
        )

    def _unobserved_coverage_model(self, grid: OccupancyGrid) -> CoverageModel:
        """The coverage model of the unobserved informative cells of ``grid``, cached while neither
        the map nor the observed cells change (it costs tens of milliseconds to build)."""
        key = (self._map_version, int(np.count_nonzero(self.observed)))
        if self._model_key != key:
            # The region without observed cells is kept per map version: after an observation only
            # the observed cells change, and removing them is cheap.
            if self._full_region_version != self._map_version:
                self._full_region = informative_region(grid, self.params.informative_distance_m)
                self._full_region_version = self._map_version
            assert self._full_region is not None
            region = without_observed(self._full_region, self.observed)
            self._model = CoverageModel(
                grid, region, SensorModel.from_params(self.params), tables_from=self._model
            )
            self._model_key = key
        assert self._model is not None
        return self._model

    def _worth_visiting(self, target: Target, grid: OccupancyGrid) -> bool:
        """Whether the route's next observation viewpoint still adds enough.

        It does not when it would now see fewer than ``observation_min_new_cells`` unobserved cells,
        or when the other planned viewpoints of the route already reach th_c without it: the plan was
        a set cover of the map it was made on, and observations since (credited on the map as it
        grew) can make one of its members redundant.
        """
        t0 = time.perf_counter()
        try:
            model = self._unobserved_coverage_model(grid)
            gain = model.covered(np.array(target.xy_m))
            if len(gain) < self.params.observation_min_new_cells:
                return False
            n_all, n_observed = self._informative_counts(grid)
            needed = self.params.coverage_threshold * n_all - n_observed
            others = [t.xy_m for t in self.route[1:] if t.kind == "observation"]
            if not others:
                return True
            seen = np.unique(np.concatenate(model.covered_many(np.array(others))))
            return len(seen) < needed
        finally:
            self.compute_s["viewpoints"] += time.perf_counter() - t0

    def _credit_visited(self, grid: OccupancyGrid) -> None:
        """Mark what the visited viewpoints see on the current map, not only on the map they were
        taken on (III-B: generation "only considers the unobserved informative regions").

        An observation taken while a room was half mapped imaged more than the cells then known:
        walls and desks mapped later that were in its view are in the cloud already. The coverage
        model of the current map, evaluated at the poses the robot observed from, says which; without
        this, later generations plan viewpoints again for surfaces the camera has recorded. Marks are
        only added (a cell once observed stays observed).
        """
        if not self.visited or self._credited_version == self._map_version:
            return
        model = self._unobserved_coverage_model(grid)
        for xy in self.visited:
            self.observed.flat[model.covered(np.asarray(xy, dtype=np.float64))] = True
        self._credited_version = self._map_version

    def _finish_or_top_up(self, grid: OccupancyGrid, traversable: np.ndarray, body) -> str:
        t0 = time.perf_counter()
        self._credit_visited(grid)
        self.compute_s["viewpoints"] += time.perf_counter() - t0
        coverage = self.informative_coverage(grid)
        th = self.params.coverage_threshold
        if coverage >= th:
            return self._end(
                "complete",
                f"no reachable frontier remains and informative coverage {coverage:.3f} >= {th:.2f}",
                body,
            )
        if self.topups < MAX_TOPUP_GENERATIONS:
            self.topups += 1
            self._maybe_generate(grid, traversable, body, force=True)
            self._maybe_reroute(self._maps()[2], self._robot_cell(body, traversable), body)
            if self.route:
                self.replans += 1
                return "replan"
        return self._end(
            "complete",
            f"no reachable frontier remains and no reachable viewpoint can add coverage "
            f"(informative coverage {coverage:.3f} < {th:.2f})",
            body,
        )

    def _on_scan(self, scan: LidarScan, path: np.ndarray) -> bool:
        """Integrate a scan taken on the way; False stops the drive when the path is now blocked."""
        self._integrate(scan)
        if not scan.hit.any():
            return True
        # Centres of the cells the beams ended in (an end point lies on its cell's edge), the same
        # centre-to-centre rule as the traversable mask.
        ends = scan.endpoints_xy_m()[scan.hit] + 1e-6 * scan.directions_xy()[scan.hit]
        hits = self.spec.cell_to_world(self.spec.world_to_cell(ends))
        # A wall newly seen within the robot's radius of the path ahead (log-odds can turn a free
        # cell occupied) means the path must be planned again.
        return not _near_polyline(hits, path, self.params.robot_radius_m)

    def _integrate(self, scan: LidarScan) -> None:
        t0 = time.perf_counter()
        self.map.integrate(scan)
        self.last_scan = scan
        self._map_version += 1
        self.compute_s["mapping"] += time.perf_counter() - t0

    def _observe(self, body, target: Target) -> None:
        t0 = time.perf_counter()
        self._cloud_view = self.cloud_integrator.submit(body.capture())
        self.compute_s["camera"] += time.perf_counter() - t0
        grid, _, _ = self._maps()
        covered = self._unobserved_coverage_model(grid).covered(
            np.array([body.pose.x_m, body.pose.y_m])
        )
        self.observed.flat[covered] = True
        self.visited.append((body.pose.x_m, body.pose.y_m))
        self.reached.append(
            {"kind": "observation", "x_m": body.pose.x_m, "y_m": body.pose.y_m, "t_s": body.t_s}
        )
        self.note(
            "observe",
            f"observation {len(self.visited)} at ({body.pose.x_m:.2f}, {body.pose.y_m:.2f}): {len(covered)} new informative cells, {self.params.camera_pan_positions} images",
            body.t_s,
        )

    def _end(self, status: str, reason: str, body) -> str:
        self.status = status
        self.status_reason = reason
        # The mission ends with its 3D map complete (and any error of the integrator raised here).
        t0 = time.perf_counter()
        self.cloud_integrator.flush()
        self.compute_s["camera"] += time.perf_counter() - t0
        self.route = []
        self.path_xy_m = EMPTY_XY
        self.note("end", f"{status}: {reason}", body.t_s)
        return "end"

    # --- measures --------------------------------------------------------------------------------
    def informative_mask(self, grid: OccupancyGrid) -> np.ndarray:
        """(rows, cols) bool informative region of the current map (observed cells included)."""
        if self._region_version != self._map_version:
            self._region_mask = informative_mask(grid, self.params.informative_distance_m)
            self._region_version = self._map_version
        assert self._region_mask is not None
        return self._region_mask

    def _informative_counts(self, grid: OccupancyGrid) -> tuple[int, int]:
        """(informative cells of the current map, how many of them are observed)."""
        mask = self.informative_mask(grid)
        return int(np.count_nonzero(mask)), int(np.count_nonzero(mask & self.observed))

    def informative_coverage(self, grid: OccupancyGrid) -> float:
        total, observed = self._informative_counts(grid)
        return observed / total if total else 0.0

    def _record(self, body) -> None:
        grid, _, _ = self._maps()
        key = (int(np.count_nonzero(~grid.unknown)), int(np.count_nonzero(self.observed)))
        if key != self._progress_key:
            self._progress_key = key
            self.last_progress_t_s = body.t_s
        self.history.append(
            HistorySample(
                body.t_s,
                grid.free_area_m2(),
                self.informative_coverage(grid),
                body.travelled_distance_m,
            )
        )

    # --- snapshot --------------------------------------------------------------------------------
    def snapshot(
        self, body, world_name: str, seed: int, step: int, event: str, wall_time_s: float
    ) -> Snapshot:
        grid, _, _ = self._maps()
        shape = self.spec.shape
        plan = self.plan
        zeros_bool = np.zeros(shape, dtype=bool)
        if plan is not None:
            skeleton = plan.candidates.skeleton
            junctions = plan.candidates.candidates_xy_m
            aux = plan.ghec.aux_candidates_xy_m if plan.ghec is not None else EMPTY_XY
            coverage = (
                plan.ghec.coverage_count if plan.ghec is not None else np.zeros(shape, np.uint16)
            )
        else:
            skeleton, junctions, aux, coverage = (
                zeros_bool,
                EMPTY_XY,
                EMPTY_XY,
                np.zeros(shape, np.uint16),
            )
        choice = self.choice
        clusters = (
            tuple(frozen(self.spec.cell_to_world(c.cells_rc)) for c in choice.clusters)
            if choice is not None
            else ()
        )
        ve = None
        if choice is not None and choice.target_xy_m is not None and not self.exploration_done:
            ve = frozen(np.asarray(choice.target_xy_m, dtype=np.float64))
        route_xy = np.array([t.xy_m for t in self.route]).reshape(-1, 2)
        observation_targets = np.array(
            [t.xy_m for t in self.route if t.kind == "observation"]
        ).reshape(-1, 2)
        scan = self.last_scan
        layers = Layers(
            informative=frozen(self.informative_mask(grid).copy()),
            observed=frozen(self.observed.copy()),
            skeleton=frozen(skeleton),
            junctions_xy_m=frozen(junctions),
            aux_candidates_xy_m=frozen(aux),
            coverage_count=frozen(coverage),
            viewpoints_xy_m=frozen(observation_targets),
            visited_viewpoints_xy_m=frozen(np.array(self.visited).reshape(-1, 2)),
            frontier_clusters_xy_m=clusters,
            exploration_target_xy_m=ve,
            route_xy_m=frozen(route_xy),
            route_kinds=tuple(t.kind for t in self.route),  # type: ignore[arg-type]
            path_xy_m=self.path_xy_m,
            lidar_endpoints_xy_m=frozen(scan.endpoints_xy_m()) if scan is not None else EMPTY_XY,
        )
        metrics = Metrics(
            t_s=body.t_s,
            travelled_distance_m=body.travelled_distance_m,
            observation_viewpoints_visited=len(self.visited),
            explored_free_area_m2=grid.free_area_m2(),
            informative_coverage=self.informative_coverage(grid),
            cloud=self._cloud_view,
            replans=self.replans,
            wall_time_s=wall_time_s,
            **dict(
                zip(
                    ("driving_time_s", "turning_time_s", "observing_time_s"),
                    body.time_breakdown_s,
                    strict=True,
                )
            ),
        )
        return Snapshot(
            world_name=world_name,
            strategy=self.strategy.name,
            seed=seed,
            step=step,
            event=event,
            status=self.status,  # type: ignore[arg-type]
            status_reason=self.status_reason,
            pose=body.pose,
            trail_xy_m=frozen(body.trajectory[:, 1:3].copy()),
            grid=OccupancyGrid(self.spec, frozen(grid.cells.copy())),
            layers=layers,
            metrics=metrics,
            cloud=self._cloud_view,
            history=tuple(self.history),
            timeline=tuple(self.timeline),
            params=self._pending_params or self.params,
            compute_time_s={**self.compute_s, "cloud": self.cloud_integrator.busy_s},
        )


def path_from_robot(
    spec: GridSpec, robot_xy_m: np.ndarray, path_xy_m: np.ndarray, traversable: np.ndarray
) -> np.ndarray:
    """The path to drive from ``robot_xy_m`` (2,): the robot's position, then ``path_xy_m`` (P, 2)
    world-frame cell centres, the first of them the centre of the cell the robot's path starts in.

    A robot that stopped between cell centres (at a re-check of V_e, say) would otherwise turn to
    face its own cell's centre, a few centimetres off in any direction, drive there and turn back:
    up to two half turns for nothing (on env_a this was half of all the turning). So that centre is
    skipped when the straight segment from the robot to the next point crosses only cells that are
    True in ``traversable`` (rows, cols) (exact traversal), the guarantee every other segment of the
    path has. Returns (Q, 2) world-frame metres, Q = P or P + 1.
    """
    start = np.asarray(robot_xy_m, dtype=np.float64)[None, :]
    if len(path_xy_m) >= 2:
        offset = path_xy_m[1] - start[0]
        length_m = float(np.hypot(offset[0], offset[1]))
        if length_m > 0.0:
            crossed = traverse_grid(
                spec, start[0], (offset / length_m)[None, :], np.array([length_m])
            )
            if crossed.cells.size and traversable.flat[crossed.cells].all():
                return np.vstack([start, path_xy_m[1:]])
    return np.vstack([start, path_xy_m])


def _near_polyline(points_xy_m: np.ndarray, path_xy_m: np.ndarray, radius_m: float) -> bool:
    """Whether any of ``points_xy_m`` (N, 2) is within ``radius_m`` of the polyline (P, 2)."""
    a = path_xy_m[:-1]
    b = path_xy_m[1:]
    if len(a) == 0:
        return bool((np.linalg.norm(points_xy_m - path_xy_m[0], axis=1) <= radius_m).any())
    lo = np.minimum(a, b).min(axis=0) - radius_m
    hi = np.maximum(a, b).max(axis=0) + radius_m
    pts = points_xy_m[np.all((points_xy_m >= lo) & (points_xy_m <= hi), axis=1)]
    if len(pts) == 0:
        return False
    ab = b - a  # (S, 2)
    ap = pts[:, None, :] - a[None, :, :]  # (N, S, 2)
    denom = np.maximum((ab * ab).sum(axis=1), 1e-12)
    t = np.clip((ap * ab[None]).sum(axis=2) / denom[None], 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    d2 = ((pts[:, None, :] - closest) ** 2).sum(axis=2)
    return bool((d2 <= radius_m * radius_m).any())


__all__ = ["MissionPlanner", "Target", "path_from_robot"]
