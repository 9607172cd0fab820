"""The files of ``vantage run --out DIR`` (the issue's artifact contract) and the 3D surface score.

One finished mission on ``tests/data/tiny_two_rooms.yaml`` writes its artifacts once per module; each
file is then read back with an independent reader (json, numpy, the ROS map loader, trimesh) and
compared with what the session holds. The 3D score is also checked on hand-made meshes with known
answers.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.grid import Cell
from planner.io.ply import read_ply
from planner.mission.artifacts import ARTIFACTS, metrics_dict, surface_coverage_3d, write_artifacts
from planner.mission.evaluation import informative_surface_samples, surface_coverage
from planner.mission.session import Session
from planner.params import Params
from planner.sim.loaders import load_world
from planner.sim.ros_map import load_ros_map

TINY = Path(__file__).resolve().parents[1] / "data" / "tiny_two_rooms.yaml"
FAST = {"camera_width_px": 80, "camera_height_px": 60, "lidar_angular_resolution_deg": 1.0}

#: Every key metrics.json must have (issue 4, "The CLI and its artifacts").
METRICS_KEYS = {
    "world",
    "strategy",
    "seed",
    "status",
    "status_reason",
    "observation_viewpoints_visited",
    "total_time_s",
    "travelled_distance_m",
    "informative_coverage",
    "informative_surface_coverage_3d",
    "explored_free_area_m2",
    "ground_truth_free_area_m2",
    "replans",
    "wall_time_s",
    "compute_time_s",
    "params",
}


@pytest.fixture(scope="module")
def mission():
    session = Session()
    session.reset(load_world(str(TINY)), Params().with_updates(FAST), 3, "separate")
    session.run()
    return session


@pytest.fixture(scope="module")
def out(mission, tmp_path_factory):
    folder = tmp_path_factory.mktemp("artifacts") / "run"  # not there yet: write_artifacts makes it
    written = write_artifacts(mission, folder)
    return folder, written


def test_exactly_the_contract_files_are_written(out):
    folder, written = out
    assert sorted(p.name for p in written) == sorted(ARTIFACTS)
    assert all(p.parent == folder for p in written)
    # Atomic writes leave no temporary file behind.
    assert sorted(p.name for p in folder.iterdir()) == sorted(ARTIFACTS)
    assert set(ARTIFACTS) == {
        "metrics.json",
        "trajectory.csv",
        "viewpoints.json",
        "map.pgm",
        "map.yaml",
        "ground_truth.pgm",
        "ground_truth.yaml",
        "cloud.ply",
        "world.glb",
    }


def test_metrics_json_holds_every_key_and_the_session_values(out, mission):
    folder, _ = out
    metrics = json.loads((folder / "metrics.json").read_text(), parse_constant=_no_constants)
    assert METRICS_KEYS <= set(metrics)
    snap = mission.snapshot
    m = snap.metrics
    assert metrics["world"] == "tiny_two_rooms"
    assert (metrics["strategy"], metrics["seed"]) == ("separate", 3)
    assert (metrics["status"], metrics["status_reason"]) == (snap.status, snap.status_reason)
    assert metrics["status"] in {"complete", "stuck", "timeout"} and metrics["status_reason"]
    assert metrics["observation_viewpoints_visited"] == m.observation_viewpoints_visited >= 1
    assert metrics["total_time_s"] == m.t_s == mission.trajectory[-1, 0]
    # Driving, turning and observing add up to the total; observing is the images' time.
    parts = metrics["time_breakdown_s"]
    assert set(parts) == {"driving", "turning", "observing"}
    assert sum(parts.values()) == pytest.approx(metrics["total_time_s"], abs=1e-6)
    p = snap.params
    assert parts["observing"] == pytest.approx(
        m.observation_viewpoints_visited * p.camera_pan_positions * p.camera_time_per_image_s
    )
    assert parts["driving"] == pytest.approx(m.travelled_distance_m / p.robot_linear_speed_mps)
    assert metrics["travelled_distance_m"] == m.travelled_distance_m
    assert metrics["informative_coverage"] == m.informative_coverage
    assert 0.0 <= metrics["informative_coverage"] <= 1.0
    assert metrics["explored_free_area_m2"] == pytest.approx(snap.grid.free_area_m2())
    assert metrics["ground_truth_free_area_m2"] == pytest.approx(
        mission.ground_truth.free_area_m2()
    )
    # The robot cannot know more free space than there is.
    assert metrics["explored_free_area_m2"] <= metrics["ground_truth_free_area_m2"]
    assert metrics["replans"] == m.replans >= 1
    assert metrics["wall_time_s"] > 0
    assert metrics["compute_time_s"] and all(v >= 0 for v in metrics["compute_time_s"].values())
    assert metrics["params"] == mission.params.model_dump()
    assert set(metrics["params"]) == set(Params.model_fields)
    assert metrics["params"]["camera_width_px"] == 80
    assert metrics == metrics_dict(mission)


def _no_constants(name: str):
    raise AssertionError(f"metrics.json holds {name}, which is not JSON")


def test_trajectory_csv_matches_the_session(out, mission):
    folder, _ = out
    with (folder / "trajectory.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t_s", "x_m", "y_m", "theta_rad"]
    values = np.array(rows[1:], dtype=np.float64)
    assert values.shape == mission.trajectory.shape
    np.testing.assert_allclose(values, mission.trajectory, rtol=0, atol=1e-6)


def test_viewpoints_json_has_one_entry_per_target_reached(out, mission):
    folder, _ = out
    entries = json.loads((folder / "viewpoints.json").read_text())
    assert isinstance(entries, list) and entries
    for e in entries:
        assert set(e) == {"kind", "x_m", "y_m", "t_s"}
        assert e["kind"] in {"observation", "exploration"}
    observations = [e for e in entries if e["kind"] == "observation"]
    assert len(observations) == mission.snapshot.metrics.observation_viewpoints_visited
    assert entries == list(mission.reached_targets)
    assert [e["t_s"] for e in entries] == sorted(e["t_s"] for e in entries)


def test_ros_maps_load_back_as_the_robot_map_and_the_ground_truth(out, mission):
    folder, _ = out
    for stem, grid in (("map", mission.snapshot.grid), ("ground_truth", mission.ground_truth)):
        loaded = load_ros_map(folder / f"{stem}.yaml").raster
        assert loaded.spec == grid.spec, stem
        np.testing.assert_array_equal(loaded.cells, grid.cells, err_msg=stem)
    robot = mission.snapshot.grid
    assert {Cell.FREE, Cell.OCCUPIED} <= set(np.unique(robot.cells).tolist())
    # Whatever the robot mapped as free is free in the ground truth (same grid, same cells).
    assert not (robot.free & mission.ground_truth.occupied).any()


def test_cloud_ply_holds_the_coloured_cloud(out, mission):
    folder, _ = out
    points, colors = mission.cloud_points
    assert len(points) == mission.snapshot.metrics.cloud_points > 0
    cloud = trimesh.load(folder / "cloud.ply")
    assert isinstance(cloud, trimesh.PointCloud)
    np.testing.assert_allclose(np.asarray(cloud.vertices), points, atol=1e-6)
    assert np.asarray(cloud.colors).shape == (len(points), 4)
    np.testing.assert_array_equal(np.asarray(cloud.colors)[:, :3], colors)
    read_points, read_colors = read_ply(folder / "cloud.ply")
    np.testing.assert_array_equal(read_points, points)
    np.testing.assert_array_equal(read_colors, colors)
    # The cloud is of the building: inside its bounds, between the floor and the walls' top.
    x0, y0, x1, y1 = mission.world.bounds_xy_m
    assert points[:, 0].min() >= x0 - 0.05 and points[:, 0].max() <= x1 + 0.05
    assert points[:, 1].min() >= y0 - 0.05 and points[:, 1].max() <= y1 + 0.05
    assert points[:, 2].min() >= -0.1 and points[:, 2].max() <= 2.6


def test_world_glb_loads_with_the_scene_mesh(out, mission):
    folder, _ = out
    scene = trimesh.load(folder / "world.glb")
    meshes = scene.dump() if isinstance(scene, trimesh.Scene) else [scene]
    faces = sum(len(m.faces) for m in meshes)
    assert faces == len(mission.scene.mesh.faces)
    bounds = np.array([m.bounds for m in meshes])
    np.testing.assert_allclose(bounds[:, 0].min(axis=0), mission.scene.mesh.bounds[0], atol=1e-5)
    np.testing.assert_allclose(bounds[:, 1].max(axis=0), mission.scene.mesh.bounds[1], atol=1e-5)


def test_surface_coverage_3d_is_a_share_and_positive_after_observations(mission):
    score = surface_coverage_3d(mission)
    assert 0.0 < score <= 1.0
    assert score == metrics_dict(mission)["informative_surface_coverage_3d"]


def test_surface_coverage_3d_is_zero_before_any_observation():
    session = Session()
    session.reset(load_world(str(TINY)), Params().with_updates(FAST), 0)
    assert surface_coverage_3d(session) == 0.0


# --- the 3D score on hand-made meshes ----------------------------------------------------------------
def _square(z_m: float, x0: float = 0.0, size_m: float = 1.0, up: bool = True):
    """Two triangles of a horizontal size x size square at height z, normal up (or down)."""
    v = np.array(
        [[x0, 0, z_m], [x0 + size_m, 0, z_m], [x0 + size_m, size_m, z_m], [x0, size_m, z_m]],
        dtype=np.float64,
    )
    f = np.array([[0, 1, 2], [0, 2, 3]]) if up else np.array([[0, 2, 1], [0, 3, 2]])
    return v, f


def _mesh(*parts):
    vertices, faces = [], []
    for v, f in parts:
        faces.append(f + sum(len(x) for x in vertices))
        vertices.append(v)
    mesh = trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces), np.asarray(mesh.face_normals)


def _lattice(x0, x1, y0, y1, z, step):
    xs = np.arange(x0 + step / 2, x1, step)
    ys = np.arange(y0 + step / 2, y1, step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)


def test_samples_cover_informative_faces_evenly_and_skip_undersides():
    vertices, faces, normals = _mesh(_square(0.75), _square(0.5, x0=2.0), _square(0.3, up=False))
    samples = informative_surface_samples(
        vertices, faces, normals, np.array([True, True, False, False, True, True])
    )
    # Only the first square: the second is not informative, the third faces down.
    assert samples.shape[1] == 3 and len(samples) > 1000
    np.testing.assert_array_equal(samples[:, 2], 0.75)
    assert samples[:, :2].min() > 0.0 and samples[:, :2].max() < 1.0
    # Even by area: each half of the square holds half the samples.
    left = np.count_nonzero(samples[:, 0] < 0.5) / len(samples)
    assert left == pytest.approx(0.5, abs=0.02)
    none = informative_surface_samples(vertices, faces, normals, np.zeros(6, dtype=bool))
    assert none.shape == (0, 3)


def test_a_cloud_over_half_the_informative_surface_scores_one_half():
    vertices, faces, normals = _mesh(_square(0.75), _square(0.0, x0=2.0))
    informative = np.array([True, True, False, False])
    samples = informative_surface_samples(vertices, faces, normals, informative)
    voxel_m = 0.005
    half = _lattice(0.0, 0.5, 0.0, 1.0, 0.75, voxel_m)
    floor = _lattice(2.0, 3.0, 0.0, 1.0, 0.0, voxel_m)  # a non-informative face seen fully
    score = surface_coverage(samples, np.vstack([half, floor]), voxel_m)
    # Half of the square, plus the 1.5-voxel capture band along the cut (0.0075 m of 1 m).
    assert score == pytest.approx(0.5, abs=0.01)
    full = _lattice(0.0, 1.0, 0.0, 1.0, 0.75, voxel_m)
    assert surface_coverage(samples, full, voxel_m) == pytest.approx(1.0)
    # A cloud that floats 0.1 m above the surface captures nothing of it.
    assert surface_coverage(samples, full + np.array([0.0, 0.0, 0.1]), voxel_m) == 0.0
    assert surface_coverage(samples, np.zeros((0, 3)), voxel_m) == 0.0
    assert surface_coverage(np.zeros((0, 3)), full, voxel_m) == 0.0
