"""The world as one coloured triangle mesh: what the RGB-D camera ray-casts and the viewer draws.

The paper maps the informative regions in 3D with a Kinect (Sec. II-C-2, Fig. 14); the simulator's
camera renders this mesh with Embree. Every :class:`Box` of the world (walls, furniture parts,
objects, extruded plan blocks) becomes 12 triangles with outward normals, plus a floor slab under the
whole bounds whose top is z = 0. All boxes are built at once with numpy (no per-box trimesh calls),
vertices are not merged (each box keeps its own 8 corners, so per-face colours export exactly, also
to glTF's per-vertex colours), and faces keep a fixed order: 12 per box in ``world.boxes`` order, then
the floor's 12.

``informative_faces`` marks the paper's informative surfaces for the 3D coverage metric: every face of
a box of kind "object", and the upward faces of the support parts of desks, shelves and tables (parts
named ``top``, ``board<i>`` or ``block``, see ``planner.sim.world_file``; a box of those kinds without a
``/part`` name counts with its top face). Undersides and legs do not count: nothing lies on them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from planner.sim.world import INFORMATIVE_KINDS, Box, World

FLOOR_RGB = (168, 166, 160)
FLOOR_THICKNESS_M = 0.05

#: Unit box corners (x, y, z) in [-0.5, 0.5] x [-0.5, 0.5] x [0, 1]; bit 0 -> x, bit 1 -> y, bit 2 -> z.
_CORNERS = np.array(
    [[(i & 1) - 0.5, ((i >> 1) & 1) - 0.5, (i >> 2) & 1] for i in range(8)], dtype=np.float64
)
#: 12 triangles, counter-clockwise seen from outside: -z, +z, -y, +y, -x, +x (two each).
_TRIANGLES = np.array(
    [
        [0, 2, 1], [1, 2, 3],  # bottom (-z)
        [4, 5, 6], [5, 7, 6],  # top (+z)
        [0, 1, 4], [1, 5, 4],  # south (-y)
        [2, 6, 3], [3, 6, 7],  # north (+y)
        [0, 4, 2], [2, 4, 6],  # west (-x)
        [1, 3, 5], [3, 7, 5],  # east (+x)
    ],
    dtype=np.int64,
)  # fmt: skip
_TOP_TRIANGLES = np.array([2, 3])
_SUPPORT_PARTS = ("top", "board", "block")


@dataclass(frozen=True)
class WorldScene:
    """The world's mesh and which of its faces are informative.

    Attributes:
        mesh: all solids and the floor, world frame, metres, +z up; per-face colours in
            ``mesh.visual.face_colors`` (F, 4) uint8 RGBA.
        informative_faces: (F,) bool, the paper's informative surfaces (see the module docstring).
        face_box: (F,) int64 index into ``world.boxes`` of each face's box, -1 for the floor.
    """

    mesh: trimesh.Trimesh
    informative_faces: np.ndarray
    face_box: np.ndarray


def build_scene(world: World) -> WorldScene:
    """The coloured mesh of every box of ``world`` plus a floor slab under its bounds."""
    x0, y0, x1, y1 = world.bounds_xy_m
    floor = Box(
        center_xy_m=((x0 + x1) / 2.0, (y0 + y1) / 2.0),
        size_xyz_m=(x1 - x0, y1 - y0, FLOOR_THICKNESS_M),
        base_z_m=-FLOOR_THICKNESS_M,
        color_rgb=FLOOR_RGB,
        kind="block",
        name="floor",
    )
    boxes = (*world.boxes, floor)
    n = len(boxes)
    centers = np.array([b.center_xy_m for b in boxes], dtype=np.float64).reshape(n, 2)
    sizes = np.array([b.size_xyz_m for b in boxes], dtype=np.float64).reshape(n, 3)
    base = np.array([b.base_z_m for b in boxes], dtype=np.float64)
    yaw = np.array([b.yaw_rad for b in boxes], dtype=np.float64)

    scaled = _CORNERS[None, :, :] * sizes[:, None, :]  # (n, 8, 3)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    vx = c * scaled[..., 0] - s * scaled[..., 1] + centers[:, 0:1]
    vy = s * scaled[..., 0] + c * scaled[..., 1] + centers[:, 1:2]
    vz = scaled[..., 2] + base[:, None]
    vertices = np.stack([vx, vy, vz], axis=-1).reshape(-1, 3)
    faces = (_TRIANGLES[None, :, :] + 8 * np.arange(n)[:, None, None]).reshape(-1, 3)

    rgb = np.array([b.color_rgb for b in boxes], dtype=np.uint8).reshape(n, 3)
    face_colors = np.empty((n * 12, 4), dtype=np.uint8)
    face_colors[:, :3] = np.repeat(rgb, 12, axis=0)
    face_colors[:, 3] = 255

    informative = np.zeros((n, 12), dtype=bool)
    for i, box in enumerate(world.boxes):
        if box.kind == "object":
            informative[i, :] = True
        elif box.kind in INFORMATIVE_KINDS and _is_support(box):
            informative[i, _TOP_TRIANGLES] = True
    face_box = np.repeat(np.arange(n, dtype=np.int64), 12)
    face_box[-12:] = -1

    mesh = trimesh.Trimesh(
        vertices=vertices, faces=faces, face_colors=face_colors, process=False, validate=False
    )
    return WorldScene(mesh=mesh, informative_faces=informative.reshape(-1), face_box=face_box)


def export_mesh(scene: WorldScene, path: str | Path) -> Path:
    """Write the scene's mesh with its colours: binary PLY (face colours) or GLB (by suffix).

    Args:
        scene: from :func:`build_scene`.
        path: destination ending in ``.ply`` or ``.glb``.
    Returns:
        The path written.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".ply":
        data = scene.mesh.export(file_type="ply", encoding="binary")
    elif suffix == ".glb":
        # glTF stores colours per vertex; every box owns its vertices, so nothing bleeds.
        data = scene.mesh.export(file_type="glb")
    else:
        raise ValueError(f"mesh path must end in .ply or .glb, got {str(path)!r}")
    path.write_bytes(data)
    return path


def _is_support(box: Box) -> bool:
    """Whether a furniture box is a surface things stand on (its top face is informative)."""
    if "/" not in box.name:
        return True
    part = box.name.rsplit("/", 1)[1]
    return part.startswith(_SUPPORT_PARTS)
