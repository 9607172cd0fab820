"""LIDAR and mapping benchmark: one 360-degree scan, its integration into the log-odds map, and the
classification, on env_a's 400 x 400 ground truth (the per-scan cost a mission pays every
``lidar_scan_spacing_m``). The scan skips each beam's open stretch with the ground truth's
clearance, as the simulator's scans do (``lidar_scan_ms_median``); ``lidar_scan_ms_median_no_skip``
is the same scan without (the same result, every beam traversed from the robot)."""

from __future__ import annotations

import time

import numpy as np

from planner.mapping.occupancy import LogOddsMap
from planner.params import Params
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.lidar import Lidar, clearance_cells
from planner.sim.loaders import clearance_m, load_world
from planner.sim.world import Pose2D


def run(quick: bool) -> dict:
    params = Params()
    truth = ground_truth_grid(load_world("env_a"), params.grid_resolution_m, params.lidar_height_m)
    lidar = Lidar.from_params(params)
    free_rc = np.argwhere(clearance_m(truth) > params.robot_radius_m + 0.1)
    rng = np.random.default_rng(0)
    picks = free_rc[rng.choice(len(free_rc), 20 if quick else 100, replace=False)]
    poses = [Pose2D(float(x), float(y), 0.0) for x, y in truth.spec.cell_to_world(picks)]
    logodds = LogOddsMap.from_params(truth.spec, params)
    clearance = clearance_cells(truth)
    scan_s, no_skip_s, integrate_s, classify_s = [], [], [], []
    for pose in poses:
        t0 = time.perf_counter()
        lidar.scan(truth, pose)
        no_skip_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        scan = lidar.scan(truth, pose, clearance)
        t1 = time.perf_counter()
        logodds.integrate(scan)
        t2 = time.perf_counter()
        logodds.classify(params.map_occupied_probability, params.map_free_probability)
        t3 = time.perf_counter()
        scan_s.append(t1 - t0)
        integrate_s.append(t2 - t1)
        classify_s.append(t3 - t2)
    return {
        "lidar_beams": lidar.beam_count,
        "lidar_scan_ms_median": round(1e3 * float(np.median(scan_s)), 3),
        "lidar_scan_ms_median_no_skip": round(1e3 * float(np.median(no_skip_s)), 3),
        "map_integrate_ms_median": round(1e3 * float(np.median(integrate_s)), 3),
        "map_classify_ms_median": round(1e3 * float(np.median(classify_s)), 3),
    }
