"""Coloured point clouds as binary PLY, the format point-cloud tools (CloudCompare, MeshLab, Open3D,
PCL, trimesh) open.

The paper's 3D map (Sec. III-C, Fig. 14) is a coloured point cloud. :func:`write_ply` writes one as
``binary_little_endian 1.0`` with a single ``vertex`` element of ``float x, y, z`` (metres, world frame:
x east, y north, z up) and ``uchar red, green, blue``; 15 bytes a point, written atomically
(``planner.io.atomic``). :func:`read_ply` reads that layout back (any order of float/uchar vertex
properties, binary little-endian only), for round-trip checks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.io.atomic import atomic_write_bytes

_VERTEX_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
)
_PLY_TYPES = {
    "float": "<f4",
    "float32": "<f4",
    "double": "<f8",
    "float64": "<f8",
    "uchar": "u1",
    "uint8": "u1",
    "char": "i1",
    "int8": "i1",
    "short": "<i2",
    "int16": "<i2",
    "ushort": "<u2",
    "uint16": "<u2",
    "int": "<i4",
    "int32": "<i4",
    "uint": "<u4",
    "uint32": "<u4",
}


def write_ply(path: str | Path, points_xyz: np.ndarray, colors: np.ndarray) -> Path:
    """Write a coloured point cloud.

    Args:
        path: the file to write (its folder must exist).
        points_xyz: (N, 3) float points, world frame, metres (stored as float32).
        colors: (N, 3) uint8 RGB colours.
    Returns:
        The path written.
    """
    pts = np.asarray(points_xyz)
    cols = np.asarray(colors)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_xyz must be (N, 3), got shape {pts.shape}")
    if cols.shape != pts.shape:
        raise ValueError(f"colors must be {pts.shape}, got shape {cols.shape}")
    if cols.dtype != np.uint8:
        raise ValueError(f"colors must be uint8, got {cols.dtype}")
    if not np.isfinite(pts).all():
        raise ValueError("points_xyz must be finite")
    body = np.empty(pts.shape[0], dtype=_VERTEX_DTYPE)
    body["x"], body["y"], body["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    body["red"], body["green"], body["blue"] = cols[:, 0], cols[:, 1], cols[:, 2]
    header = (
        "ply\n"
        "format binary_little_endian 1.0\n"
        "comment vantage point cloud: metres, world frame (x east, y north, z up)\n"
        f"element vertex {pts.shape[0]}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "end_header\n"
    )
    return atomic_write_bytes(path, [header.encode("ascii"), body.data])


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a binary little-endian PLY's vertices.

    Returns:
        points: (N, 3) float32 x, y, z; colors: (N, 3) uint8 red, green, blue (zeros if absent).
    Raises:
        ValueError: not a binary little-endian PLY with a vertex element of x, y, z.
    """
    raw = Path(path).read_bytes()
    end = raw.find(b"end_header\n")
    if not raw.startswith(b"ply\n") or end < 0:
        raise ValueError(f"{path}: not a PLY file (no 'ply' magic or no end_header)")
    lines = raw[:end].decode("ascii").splitlines()
    body = raw[end + len(b"end_header\n") :]
    if "format binary_little_endian 1.0" not in lines:
        raise ValueError(f"{path}: only binary_little_endian 1.0 is supported")
    fields: list[tuple[str, str]] = []
    count = None
    in_vertex = False
    for line in lines:
        words = line.split()
        if words[:1] == ["element"]:
            if count is not None and in_vertex:
                break  # vertices come first in our files; later elements are not read
            in_vertex = words[1] == "vertex"
            if in_vertex:
                count = int(words[2])
            elif count is None:
                raise ValueError(f"{path}: the vertex element must come first")
        elif words[:1] == ["property"] and in_vertex:
            if words[1] == "list" or words[1] not in _PLY_TYPES:
                raise ValueError(f"{path}: unsupported vertex property {line!r}")
            fields.append((words[2], _PLY_TYPES[words[1]]))
    names = [name for name, _ in fields]
    if count is None or not {"x", "y", "z"} <= set(names):
        raise ValueError(f"{path}: no vertex element with x, y, z")
    dtype = np.dtype(fields)
    if len(body) < count * dtype.itemsize:
        raise ValueError(
            f"{path}: truncated: {len(body)} bytes for {count} vertices of {dtype.itemsize}"
        )
    data = np.frombuffer(body, dtype=dtype, count=count)
    points = np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float32)
    if {"red", "green", "blue"} <= set(names):
        colors = np.stack([data["red"], data["green"], data["blue"]], axis=1).astype(np.uint8)
    else:
        colors = np.zeros((count, 3), dtype=np.uint8)
    return points, colors
