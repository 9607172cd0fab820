"""What a finished (or paused) mission leaves behind: the files of ``vantage run --out DIR``.

A contract users and scripts rely on (issue: missions end to end):

- ``metrics.json``: world, strategy, seed, status, status_reason, observation_viewpoints_visited,
  total_time_s (simulated) and its time_breakdown_s (driving, turning, observing), travelled_distance_m, informative_coverage (0-1, on the robot's map),
  informative_surface_coverage_3d (0-1, of the ground truth's informative surfaces),
  explored_free_area_m2, ground_truth_free_area_m2, replans, wall_time_s, compute_time_s by stage,
  params (every parameter by name);
- ``trajectory.csv`` (t_s,x_m,y_m,theta_rad), ``viewpoints.json`` (one entry per target reached);
- ``map.pgm``/``map.yaml`` (the robot's final map) and ``ground_truth.pgm``/``ground_truth.yaml``;
- ``cloud.ply`` (binary, coloured) and ``world.glb`` (the world mesh).

Every file is written atomically (temporary file, then rename), so a crash never leaves half a file.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from planner.io.atomic import atomic_write_bytes
from planner.io.ply import write_ply
from planner.io.rosmap import write_ros_map
from planner.mission.evaluation import informative_surface_samples, surface_coverage

ARTIFACTS = (
    "metrics.json",
    "trajectory.csv",
    "viewpoints.json",
    "map.pgm",
    "map.yaml",
    "ground_truth.pgm",
    "ground_truth.yaml",
    "cloud.ply",
    "world.glb",
)


def surface_coverage_3d(session) -> float:
    """Share of the ground truth's visible informative surfaces the cloud captured (see evaluation)."""
    mesh = session.scene.mesh
    samples = informative_surface_samples(
        np.asarray(mesh.vertices),
        np.asarray(mesh.faces),
        np.asarray(mesh.face_normals),
        session.scene.informative_faces,
    )
    points, _ = session.cloud_points
    return surface_coverage(samples, points, session.params.cloud_voxel_size_m)


def metrics_dict(session) -> dict:
    """The content of metrics.json for the session's current snapshot."""
    snap = session.snapshot
    m = snap.metrics
    return {
        "world": snap.world_name,
        "strategy": snap.strategy,
        "seed": snap.seed,
        "status": snap.status,
        "status_reason": snap.status_reason,
        "observation_viewpoints_visited": m.observation_viewpoints_visited,
        "total_time_s": m.t_s,
        "time_breakdown_s": session.time_breakdown_s,
        "travelled_distance_m": m.travelled_distance_m,
        "informative_coverage": m.informative_coverage,
        "informative_surface_coverage_3d": surface_coverage_3d(session),
        "explored_free_area_m2": m.explored_free_area_m2,
        "ground_truth_free_area_m2": session.ground_truth.free_area_m2(),
        "replans": m.replans,
        "cloud_points": m.cloud_points,
        "steps": snap.step,
        "wall_time_s": m.wall_time_s,
        "compute_time_s": dict(sorted(snap.compute_time_s.items())),
        "params": snap.params.model_dump(),
    }


def trajectory_csv(session) -> bytes:
    buf = io.StringIO()
    buf.write("t_s,x_m,y_m,theta_rad\n")
    np.savetxt(buf, session.trajectory, delimiter=",", fmt="%.6f")
    return buf.getvalue().encode()


def viewpoints_json(session) -> bytes:
    return json.dumps(list(session.reached_targets), indent=1).encode()


def write_artifacts(session, out_dir: str | Path, metrics: dict | None = None) -> list[Path]:
    """Write every artifact of the session into ``out_dir`` (created if needed); returns the paths.

    ``metrics`` is :func:`metrics_dict` of the session when the caller has it already (the 3D score
    in it is the costly part: a KD-tree over the whole cloud).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if metrics is None:
        metrics = metrics_dict(session)
    written.append(
        atomic_write_bytes(out / "metrics.json", (json.dumps(metrics, indent=2) + "\n").encode())
    )
    written.append(atomic_write_bytes(out / "trajectory.csv", trajectory_csv(session)))
    written.append(atomic_write_bytes(out / "viewpoints.json", viewpoints_json(session)))
    written += list(write_ros_map(session.snapshot.grid, out / "map"))
    written += list(write_ros_map(session.ground_truth, out / "ground_truth"))
    points, colors = session.cloud_points
    written.append(write_ply(out / "cloud.ply", points, colors))
    # Through atomic_write_bytes like every other file (scene.export_mesh writes in place); glTF
    # keeps colours per vertex, and every box owns its vertices, so nothing bleeds.
    written.append(
        atomic_write_bytes(out / "world.glb", session.scene.mesh.export(file_type="glb"))
    )
    return [Path(p) for p in written]
