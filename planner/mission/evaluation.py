"""Scoring a mission against the simulated ground truth (never used for planning).

``informative_surface_coverage_3d`` answers the question the paper's Fig. 14 shows: how much of what is
worth mapping in 3D did the cloud capture? The informative surfaces are the ground truth's desk, shelf
and table tops and the small objects on them (``WorldScene.informative_faces``). They are sampled
uniformly by area on a fixed lattice of barycentric points per face, so the score is deterministic
without any random generator; faces pointing down (normal z < -0.5, the undersides of objects resting
on a top) are left out because no camera above them can see them. A sample counts as captured when a
cloud point lies within ``1.5 * voxel_size_m`` of it.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

#: Samples per square metre of informative surface; about one per 2 cm x 2 cm.
SAMPLES_PER_M2 = 2500.0


def informative_surface_samples(
    vertices: np.ndarray, faces: np.ndarray, face_normals: np.ndarray, informative_faces: np.ndarray
) -> np.ndarray:
    """Points spread evenly over the visible informative faces of a mesh.

    Args:
        vertices: (V, 3) float, world frame, metres.
        faces: (F, 3) int vertex indices.
        face_normals: (F, 3) unit normals.
        informative_faces: (F,) bool.
    Returns:
        (S, 3) float64 sample points, world frame, metres.
    """
    keep = informative_faces & (face_normals[:, 2] >= -0.5)
    tri = vertices[faces[keep]]  # (K, 3, 3)
    if len(tri) == 0:
        return np.zeros((0, 3))
    area_m2 = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    # n subdivisions per edge give n(n+1)/2 lattice points ~ area * density.
    subdivisions = np.clip(np.ceil(np.sqrt(2.0 * area_m2 * SAMPLES_PER_M2)), 1, 400).astype(int)
    samples = []
    for n in np.unique(subdivisions):
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        inside = (i + j) <= n - 1
        u = (i[inside] + 1.0 / 3.0) / n  # (L,) barycentric weights of vertex 1
        v = (j[inside] + 1.0 / 3.0) / n  # (L,) of vertex 2; u + v < 1 for every point
        t = tri[subdivisions == n]  # (k, 3, 3)
        e1 = t[:, 1] - t[:, 0]
        e2 = t[:, 2] - t[:, 0]
        pts = t[:, None, 0] + u[None, :, None] * e1[:, None] + v[None, :, None] * e2[:, None]
        samples.append(pts.reshape(-1, 3))
    return np.concatenate(samples)


def surface_coverage(
    samples_xyz_m: np.ndarray, cloud_xyz_m: np.ndarray, voxel_size_m: float
) -> float:
    """Share (0-1) of ``samples_xyz_m`` (S, 3) with a cloud point (N, 3) within 1.5 voxel sizes."""
    if len(samples_xyz_m) == 0:
        return 0.0
    if len(cloud_xyz_m) == 0:
        return 0.0
    tree = cKDTree(np.asarray(cloud_xyz_m, dtype=np.float64))
    dist, _ = tree.query(samples_xyz_m, k=1, distance_upper_bound=1.5 * voxel_size_m)
    return float(np.count_nonzero(np.isfinite(dist)) / len(samples_xyz_m))
