"""Mission benchmarks: one full replan on env_a, and a whole headless mission against real time.

- ``replan_s_env_a``: one viewpoint generation and route (informative region, candidates, GHEC,
  pairwise path lengths, 2-opt + Or-opt) on the complete map of env_a (its ground truth stands in for
  a fully explored robot map here; this is a benchmark input, not something a mission does).
- ``mission_realtime_factor_env_a``: an integrated env_a mission with the full 640x480 camera,
  ``total_time_s / wall_time_s`` (the issue asks for at least 100). ``--quick`` runs env_b instead.
- ``mission_inline_cloud_over_background_env_a``: the wall time of the same mission with the
  images added to the cloud in line (``Session(background_cloud=False)``, measured first in the same
  run) over the background integrator's; the missions must be identical.
- ``mission_stage_s_env_a``: where that wall time went on the planner's thread, seconds: ``lidar``
  (the simulated scans), ``mapping`` (log-odds integration, map classification, traversable mask and
  graph), ``frontiers``, ``viewpoints`` (informative region, candidates, GHEC, coverage checks),
  ``route`` (path lengths, tour, paths), ``observations`` (queuing each observation's images, and at
  the end waiting for the cloud to be complete) and ``other`` (the rest: loop, snapshots, robot
  motion). They add up to the wall time.
- ``mission_background_s_env_a``: the cloud integrator's thread, which overlaps the above
  (:mod:`planner.mapping.cloud_integrator`): ``camera`` (waiting for the simulated RGB-D images,
  cast by Embree on the camera's threads) and ``cloud`` (adding them to the voxel cloud).
- ``mission_share_*_env_a``: camera + cloud (background), lidar + mapping, planning (frontiers +
  viewpoints + route), each over the wall time.
"""

from __future__ import annotations

import time

import numpy as np

from planner.core.paths import GridGraph, pairwise_path_lengths
from planner.core.tour import plan_route
from planner.core.traversability import snap_to_traversable, traversable_mask
from planner.core.viewpoints import plan_observation_viewpoints
from planner.mission.session import Session
from planner.params import Params
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.loaders import load_world, resolve_start


def full_replan_s(world_name: str, params: Params, repeats: int) -> tuple[float, int]:
    world = load_world(world_name)
    grid = ground_truth_grid(world, params.grid_resolution_m, params.lidar_height_m)
    start = resolve_start(world, grid, params.robot_radius_m)
    best = np.inf
    count = 0
    for i in range(repeats):
        t0 = time.perf_counter()
        traversable = traversable_mask(grid, params.robot_radius_m)
        plan = plan_observation_viewpoints(
            grid, np.zeros(grid.spec.shape, bool), traversable, params, np.random.default_rng(i)
        )
        graph = GridGraph(traversable, grid.spec)
        robot_rc = snap_to_traversable(
            traversable, grid.spec.world_to_cell(np.array([start.x_m, start.y_m])), 20
        )
        points = np.vstack([robot_rc[None, :], grid.spec.world_to_cell(plan.viewpoints_xy_m)])
        plan_route(pairwise_path_lengths(graph, points))
        best = min(best, time.perf_counter() - t0)
        count = len(plan.viewpoints_xy_m)
    return float(best), count


def run(quick: bool) -> dict:
    params = Params()
    replan_s, viewpoints = full_replan_s("env_a", params, 1 if quick else 3)
    world_name = "env_b" if quick else "env_a"
    world = load_world(world_name)
    # The reference, in the same run: the same mission with the images added to the cloud in line.
    inline = Session(background_cloud=False)
    inline.reset(world, params, 0, "integrated")
    t0 = time.perf_counter()
    inline_snap = inline.run()
    inline_wall = time.perf_counter() - t0
    session = Session()
    session.reset(world, params, 0, "integrated")
    t0 = time.perf_counter()
    snap = session.run()
    wall = time.perf_counter() - t0
    if (snap.metrics.t_s, snap.metrics.cloud_points) != (
        inline_snap.metrics.t_s,
        inline_snap.metrics.cloud_points,
    ):
        raise RuntimeError("the background cloud changed the mission: a bug, not a figure")
    compute = snap.compute_time_s
    # The simulator's own sensor time (not part of the planner's compute times); the bench reads
    # the session's simulator, which the planner never sees.
    sensors = session._sim.sensor_wall_s
    # On the planner's thread; they add up to the wall time.
    stages = {
        "lidar": sensors["lidar"],
        "mapping": compute.get("mapping", 0.0),
        "frontiers": compute.get("frontiers", 0.0),
        "viewpoints": compute.get("viewpoints", 0.0),
        "route": compute.get("route", 0.0),
        "observations": compute.get("camera", 0.0),
    }
    stages["other"] = wall - sum(stages.values())
    # On the cloud integrator's thread, overlapping the above: waiting for the camera's images
    # (cast on its own threads) and adding them to the voxel cloud.
    background = {
        "camera": sensors["camera"],
        "cloud": compute.get("cloud", 0.0) - sensors["camera"],
    }
    suffix = world_name
    return {
        "replan_s_env_a": round(replan_s, 4),
        "replan_viewpoints_env_a": viewpoints,
        f"mission_realtime_factor_{suffix}": round(snap.metrics.t_s / wall, 1),
        f"mission_wall_s_{suffix}": round(wall, 2),
        f"mission_inline_cloud_over_background_{suffix}": round(inline_wall / wall, 2),
        f"mission_total_time_s_{suffix}": round(snap.metrics.t_s, 1),
        f"mission_status_{suffix}": snap.status,
        f"mission_stage_s_{suffix}": {k: round(v, 2) for k, v in stages.items()},
        f"mission_background_s_{suffix}": {k: round(v, 2) for k, v in background.items()},
        f"mission_share_camera_{suffix}": round(
            (background["camera"] + background["cloud"]) / wall, 3
        ),
        f"mission_share_lidar_map_{suffix}": round((stages["lidar"] + stages["mapping"]) / wall, 3),
        f"mission_share_planning_{suffix}": round(
            (stages["frontiers"] + stages["viewpoints"] + stages["route"]) / wall, 3
        ),
        f"mission_camera_threads_{suffix}": session._sim.camera.threads,
    }
