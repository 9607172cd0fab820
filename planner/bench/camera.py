"""RGB-D capture speed (the paper's Kinect observations, Sec. II-C-2 / III-C) against bare Embree.

Scene: the bundled world ``env_a`` (its trimesh scene, about 16 k triangles), the camera of the
default :class:`~planner.params.Params` (640 x 480, 57 x 43 degrees, 0.5-8 m, tilted down), at a few
free poses with the most clearance in different parts of the world (1 with ``quick``, else 3), one
observation of ``camera_pan_positions`` (7) images at each.

- ``embree_raw_rays_per_s``: the bare primitive the camera uses, one Embree (embreex) first-hit query
  on exactly the rays of each image, on one thread.
- ``camera_rays_per_s``: the whole pipeline per image: the camera's capture (ray directions for the
  pose, the cast on ``camera_threads`` threads, exact hit points, depth-range filter, colours) and
  adding the points to a :class:`~planner.mapping.cloud.VoxelCloud` (``cloud_voxel_size_m``).
- ``camera_capture_rays_per_s`` and ``camera_capture_rays_per_s_single_thread``: the capture alone,
  with the camera's default threads and with ``threads=1``; ``camera_threaded_over_single`` their
  ratio (about the number of idle cores, at most ``camera_threads``), ``camera_capture_over_raw`` the
  threaded capture against bare Embree (above 1 when the threads more than pay for the pipeline).
- ``camera_pipeline_over_raw``: pipeline against bare Embree.

Raw, threaded, single-thread and pipeline are timed image by image, interleaved (rotating which goes
first), and each image's time is the best of a few sweeps (each sweep starts a fresh cloud so it
repeats the same work), because this machine is shared. On a busy 2-core machine the threaded figures
drop first: they need a second core.
Also reported: ``camera_points_per_image`` (valid pixels, mean) and ``camera_cloud_voxels`` (the cloud
after one sweep).

Cloud scaling: ``cloud_add_ms_empty`` is adding the first image's points to an empty cloud,
``cloud_add_ms_large`` adding them to a cloud that already holds ``cloud_large_voxels`` other voxels
(3 million, 1 million with ``quick``), best of a few runs each; ``cloud_add_large_over_empty`` their
ratio (about 1 when the cost does not grow with the cloud).
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

from planner.mapping.cloud import VoxelCloud
from planner.params import Params
from planner.sim.camera import RgbdCamera
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.loaders import clearance_m, load_world
from planner.sim.scene import build_scene
from planner.sim.world import Pose2D


def bench_poses(clearance: np.ndarray, cell_to_world, count: int) -> list[Pose2D]:
    """``count`` poses spread over the world: the freest cell, then repeatedly the freest cell
    farthest from those already chosen (among cells with at least half the best clearance)."""
    best = float(clearance.max())
    rc = np.argwhere(clearance >= 0.5 * best)
    xy = cell_to_world(rc)
    chosen = [int(np.argmax(clearance[rc[:, 0], rc[:, 1]]))]
    while len(chosen) < count:
        d = np.min(np.linalg.norm(xy[:, None, :] - xy[chosen][None, :, :], axis=2), axis=1)
        chosen.append(int(np.argmax(d)))
    return [Pose2D(float(xy[i, 0]), float(xy[i, 1]), 0.6 * k) for k, i in enumerate(chosen)]


def run(quick: bool) -> dict:
    params = Params()
    world = load_world("env_a")
    scene = build_scene(world)
    truth = ground_truth_grid(world, params.grid_resolution_m, params.lidar_height_m)
    poses = bench_poses(clearance_m(truth), truth.spec.cell_to_world, 1 if quick else 3)
    camera = RgbdCamera.from_params(scene.mesh, params)
    single = RgbdCamera.from_params(scene.mesh, params, threads=1)
    pans = [
        2.0 * math.pi * k / params.camera_pan_positions for k in range(params.camera_pan_positions)
    ]
    images = [(pose, pan) for pose in poses for pan in pans]
    sweeps = 2 if quick else 4

    raw_s = np.full(len(images), np.inf)
    threaded_s = np.full(len(images), np.inf)
    single_s = np.full(len(images), np.inf)
    pipe_s = np.full(len(images), np.inf)
    points = np.zeros(len(images), dtype=np.int64)
    voxels = 0
    for sweep in range(sweeps):
        cloud = VoxelCloud(params.cloud_voxel_size_m)
        for i, (pose, pan) in enumerate(images):
            origins = camera.embree_origins(camera.origin(pose))
            dirs = camera.ray_directions(pose, pan)

            def raw(origins=origins, dirs=dirs) -> None:
                camera.embree_scene.run(origins, dirs)

            def pipeline(pose=pose, pan=pan, cloud=cloud) -> int:
                capture = camera.capture(pose, pan)
                cloud.add(
                    capture.points_xyz_m, capture.colors_rgb, row_stride=capture.image_width_px
                )
                return len(capture)

            timed = [
                (raw_s, raw),
                (threaded_s, lambda pose=pose, pan=pan: camera.capture(pose, pan)),
                (single_s, lambda pose=pose, pan=pan: single.capture(pose, pan)),
                (pipe_s, pipeline),
            ]
            # Rotate which goes first, so none always finds the caches warm.
            shift = (sweep + i) % len(timed)
            for best, work in timed[shift:] + timed[:shift]:
                t0 = time.perf_counter()
                result = work()
                best[i] = min(best[i], time.perf_counter() - t0)
                if work is pipeline:
                    points[i] = result
        voxels = len(cloud)

    empty_ms, large_ms, large_voxels = _cloud_scaling(
        camera.capture(*images[0]),
        params.cloud_voxel_size_m,
        1_000_000 if quick else 3_000_000,
    )

    camera.close()
    rays = len(images) * camera.pixel_count
    raw_rate = rays / float(raw_s.sum())
    threaded_rate = rays / float(threaded_s.sum())
    single_rate = rays / float(single_s.sum())
    pipe_rate = rays / float(pipe_s.sum())
    return {
        "camera_rays_per_s": round(pipe_rate),
        "camera_capture_rays_per_s": round(threaded_rate),
        "camera_capture_rays_per_s_single_thread": round(single_rate),
        "camera_threads": camera.threads,
        "camera_threaded_over_single": round(threaded_rate / single_rate, 3),
        "camera_capture_over_raw": round(threaded_rate / raw_rate, 3),
        "embree_raw_rays_per_s": round(raw_rate),
        "camera_pipeline_over_raw": round(pipe_rate / raw_rate, 3),
        "camera_points_per_image": round(float(points.mean())),
        "camera_cloud_voxels": int(voxels),
        "cloud_add_ms_empty": round(empty_ms, 2),
        "cloud_add_ms_large": round(large_ms, 2),
        "cloud_large_voxels": int(large_voxels),
        "cloud_add_large_over_empty": round(large_ms / empty_ms, 3),
    }


def _cloud_scaling(capture, voxel_size_m: float, filler_voxels: int) -> tuple[float, float, int]:
    """Best-of-3 times (ms) to add ``capture``'s points to an empty cloud and to one already holding
    about ``filler_voxels`` voxels (random points 100 m above the world, so the image's voxels are new
    to both), and the large cloud's size."""
    rng = np.random.default_rng(0)
    # A cube 27 times the voxels' volume: about 98% of the random points land in distinct voxels.
    side = (filler_voxels ** (1 / 3)) * voxel_size_m * 3.0
    lift = np.array([0.0, 0.0, 100.0])
    large = VoxelCloud(voxel_size_m)
    for start in range(0, filler_voxels, 500_000):
        n = min(500_000, filler_voxels - start)
        pts = rng.uniform(0.0, side, size=(n, 3)) + lift
        large.add(pts, np.zeros((n, 3), dtype=np.uint8))
    # Room for the image's points, so the timed add measures a lookup, not the (amortised) growth.
    large.reserve(len(large) + len(capture))
    times = {"empty": np.inf, "large": np.inf}
    for _ in range(3):
        for name, base in (("empty", VoxelCloud(voxel_size_m)), ("large", copy.deepcopy(large))):
            t0 = time.perf_counter()
            base.add(capture.points_xyz_m, capture.colors_rgb, row_stride=capture.image_width_px)
            times[name] = min(times[name], time.perf_counter() - t0)
    return times["empty"] * 1e3, times["large"] * 1e3, len(large)
