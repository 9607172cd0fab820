"""Snapshots -> viser scene updates, under stable scene paths, every layer switchable.

One :class:`SceneAdapter` subscribes to the runner. On a new mission (a new generation) it clears
the scene and builds every node; afterwards it updates the same handles in place, so viser sends only
what changed, and a tab that connects later receives the current state of every node. The growing 3D
cloud is sent as new chunks only (``/cloud/chunk_000``, ``/cloud/chunk_001``, ...), the trail as new
parts (``/robot/trail/part_000``, ...), so the bytes per step track what the step added, not the size
of the map. Grid layers are RGBA images from :mod:`planner.render.layers`, upscaled by an integer
factor (crisp cells) and drawn a few millimetres above the floor, in the grid's orientation, which is
the one viser's ``add_image`` uses (row 0 towards -y).

Scene paths (see :data:`SCENE_LAYERS`): ``/world/mesh``, ``/map/occupancy``, ``/map/informative``,
``/map/observed``, ``/plan/coverage``, ``/plan/skeleton``, ``/plan/junctions``,
``/plan/aux_candidates``, ``/plan/viewpoints``, ``/plan/visited``, ``/explore/frontiers``,
``/explore/target``, ``/plan/route`` (with numbered labels below it), ``/plan/path``, ``/robot``
(``/robot/body``, ``/robot/trail``, ``/robot/footprint``), ``/cloud``.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import trimesh
import viser

from planner.grid import GridSpec
from planner.mission.snapshot import Snapshot
from planner.render import layers as render
from server.runner import Published


@dataclass(frozen=True)
class SceneLayer:
    """A switchable layer: GUI key and label, the scene node it toggles, and whether it starts shown."""

    key: str
    label: str
    path: str
    default_visible: bool = True


SCENE_LAYERS: tuple[SceneLayer, ...] = (
    SceneLayer("world_mesh", "World mesh (translucent)", "/world/mesh"),
    SceneLayer("occupancy", "Occupancy grid", "/map/occupancy"),
    SceneLayer("informative", "Informative region", "/map/informative"),
    SceneLayer("observed", "Observed informative cells", "/map/observed"),
    SceneLayer("coverage", "Coverage heat map", "/plan/coverage", False),
    SceneLayer("skeleton", "Skeleton", "/plan/skeleton", False),
    SceneLayer("junctions", "Junctions V'o-can", "/plan/junctions"),
    SceneLayer("aux_candidates", "Auxiliary candidates V'o-aux", "/plan/aux_candidates", False),
    SceneLayer("viewpoints", "Observation viewpoints V_o", "/plan/viewpoints"),
    SceneLayer("visited", "Visited viewpoints", "/plan/visited"),
    SceneLayer("frontiers", "Frontier clusters", "/explore/frontiers"),
    SceneLayer("target", "Exploration target V_e", "/explore/target"),
    SceneLayer("route", "Route (numbered)", "/plan/route"),
    SceneLayer("path", "Path being driven", "/plan/path"),
    SceneLayer("robot", "Robot", "/robot/body"),
    SceneLayer("trail", "Trail", "/robot/trail"),
    SceneLayer("footprint", "LIDAR footprint", "/robot/footprint"),
    SceneLayer("cloud", "3D cloud", "/cloud"),
)
LAYER_BY_KEY: dict[str, SceneLayer] = {layer.key: layer for layer in SCENE_LAYERS}

# Heights above the floor (m): overlays stacked a few millimetres apart so they never z-fight.
_Z_IMAGE_M = {
    "occupancy": 0.002,
    "informative": 0.004,
    "observed": 0.006,
    "coverage": 0.008,
    "skeleton": 0.010,
}
_Z_MARKER_M = 0.05
_Z_ROUTE_M = 0.08
_Z_TRAIL_M = 0.03
_MARKER_SIZE_M = 0.3
_WORLD_OPACITY = 0.3
_FOOTPRINT_MAX_SEGMENTS = 360


def _rgb(rgba: tuple[int, ...]) -> tuple[int, int, int]:
    return (int(rgba[0]), int(rgba[1]), int(rgba[2]))


def _xyz(xy_m: np.ndarray, z_m: float) -> np.ndarray:
    """(N, 3) float32 from (N, 2) metric points at height ``z_m``."""
    xy = np.asarray(xy_m, dtype=np.float32).reshape(-1, 2)
    return np.column_stack([xy, np.full(len(xy), z_m, dtype=np.float32)])


def _polyline_segments(xy_m: np.ndarray, z_m: float) -> np.ndarray:
    """(N-1, 2, 3) float32 segments joining successive (N, 2) points (empty for fewer than 2)."""
    pts = _xyz(xy_m, z_m)
    if len(pts) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    return np.stack([pts[:-1], pts[1:]], axis=1)


def _yaw_wxyz(theta_rad: float) -> tuple[float, float, float, float]:
    return (math.cos(theta_rad / 2.0), 0.0, 0.0, math.sin(theta_rad / 2.0))


def world_mesh_parts(mesh: Any) -> list[tuple[np.ndarray, np.ndarray, tuple[int, int, int]]]:
    """Split a face-coloured trimesh into one (vertices, faces, colour) part per colour, floor dropped.

    viser's simple meshes take one colour and an opacity, which is what a translucent world needs;
    the floor is left out because the occupancy grid is drawn there.

    Returns:
        a list of (V, 3) float32 vertices (world frame, m), (F, 3) uint32 faces, RGB colour.
    """
    if mesh is None:
        return []
    if isinstance(mesh, trimesh.Scene):
        mesh = mesh.to_geometry() if hasattr(mesh, "to_geometry") else mesh.dump(concatenate=True)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0:
        return []
    try:
        colours = np.asarray(mesh.visual.face_colors, dtype=np.uint8)[:, :3]
    except (AttributeError, ValueError):
        colours = np.full((len(faces), 3), 200, dtype=np.uint8)
    floor = (vertices[faces][:, :, 2] <= 1e-3).all(axis=1)
    faces, colours = faces[~floor], colours[~floor]
    parts = []
    unique, group = np.unique(colours, axis=0, return_inverse=True)
    group = np.asarray(group).reshape(-1)
    for g, colour in enumerate(unique):
        f = faces[group == g]
        used, inverse = np.unique(f, return_inverse=True)
        parts.append(
            (
                vertices[used].astype(np.float32),
                inverse.reshape(-1, 3).astype(np.uint32),
                (int(colour[0]), int(colour[1]), int(colour[2])),
            )
        )
    return parts


class SceneAdapter:
    """Keeps ``server.scene`` in step with the runner's published state (a runner subscriber).

    Args:
        server: the viser server whose shared scene is drawn (every client sees the same).
        target_px: grid images are upscaled by the integer factor bringing their long side nearest
            to this many pixels.
    """

    def __init__(self, server: viser.ViserServer, target_px: int = 800) -> None:
        self._server = server
        self._target_px = target_px
        self._lock = threading.RLock()
        self._visible: dict[str, bool] = {
            layer.key: layer.default_visible for layer in SCENE_LAYERS
        }
        self._has_data: dict[str, bool] = {}
        self._generation: int | None = None
        self._handles: dict[str, Any] = {}
        self._image_sources: dict[str, np.ndarray] = {}
        self._spec: GridSpec | None = None
        self._chunks_sent = 0
        self._trail_sent = 0
        self._trail_parts = 0
        self._labels: list[Any] = []
        self.last_update_step = -1

    # --- visibility (GUI checkboxes) ---------------------------------------------------------------

    @property
    def visible(self) -> dict[str, bool]:
        return dict(self._visible)

    def set_visible(self, key: str, visible: bool) -> None:
        """Show or hide one layer (a view setting only; the mission is not touched)."""
        if key not in LAYER_BY_KEY:
            raise ValueError(f"unknown scene layer {key!r}; known: {', '.join(LAYER_BY_KEY)}")
        with self._lock:
            self._visible[key] = bool(visible)
            self._apply_visibility(key)

    def _apply_visibility(self, key: str) -> None:
        handle = self._handles.get(key)
        if handle is not None:
            handle.visible = self._visible[key] and self._has_data.get(key, True)

    # --- updates ---------------------------------------------------------------------------------

    def __call__(self, published: Published) -> None:
        self.update(published)

    def update(self, published: Published) -> None:
        """Bring the scene to ``published`` (new generation: rebuild; otherwise in place)."""
        snap = published.snapshot
        with self._lock:
            rebuild = published.generation != self._generation or snap.grid.spec != self._spec
            if rebuild:
                self._image_sources.clear()
            images = self._grid_images(snap)
            with self._server.atomic():
                if rebuild:
                    self._build(published, images)
                else:
                    self._update_images(images)
                self._update_markers(snap)
                self._update_route(snap)
                self._update_robot(snap)
                self._update_cloud(snap)
            # send now rather than at the end of viser's 1/60 s batching window
            self._server.flush()
            self.last_update_step = snap.step

    def _grid_images(self, snap: Snapshot) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per image layer: (source array for change detection, RGBA image to send)."""
        k = render.default_px_per_cell(snap.grid.spec, self._target_px)
        layers = snap.layers
        sources = {
            "occupancy": snap.grid.cells,
            "informative": layers.informative,
            "observed": layers.observed,
            "coverage": np.stack(
                [layers.coverage_count.astype(np.int64), layers.informative.astype(np.int64)]
            ),
            "skeleton": layers.skeleton,
        }
        out = {}
        for key, source in sources.items():
            previous = self._image_sources.get(key)
            if (
                previous is not None
                and previous.shape == source.shape
                and np.array_equal(previous, source)
            ):
                continue
            if key == "occupancy":
                image = render.occupancy_rgba(source, k)
            elif key == "coverage":
                image = render.coverage_rgba(layers.coverage_count, layers.informative, k)
            else:
                rgba = {
                    "informative": render.INFORMATIVE_RGBA,
                    "observed": render.OBSERVED_RGBA,
                    "skeleton": render.SKELETON_RGBA,
                }[key]
                image = render.mask_rgba(source, rgba, k)
            out[key] = (np.array(source, copy=True), image)
        return out

    def _build(
        self, published: Published, images: dict[str, tuple[np.ndarray, np.ndarray]]
    ) -> None:
        snap = published.snapshot
        scene = self._server.scene
        scene.reset()
        # nothing here needs shadows, and they double the cost of every frame in software GL
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        self._handles.clear()
        self._labels = []
        self._chunks_sent = 0
        self._trail_sent = 0
        self._trail_parts = 0
        self._generation = published.generation
        self._spec = spec = snap.grid.spec
        x0, y0, x1, y1 = spec.extent_xy_m()
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        size = max(x1 - x0, y1 - y0)

        h = self._handles
        h["world_mesh"] = scene.add_frame(
            "/world/mesh", show_axes=False, visible=self._visible["world_mesh"]
        )
        for i, (vertices, faces, colour) in enumerate(world_mesh_parts(published.world_mesh)):
            scene.add_mesh_simple(
                f"/world/mesh/part_{i:02d}",
                vertices,
                faces,
                color=colour,
                opacity=_WORLD_OPACITY,
                side="front",  # closed boxes: back faces are hidden anyway, and fill is what costs
                cast_shadow=False,
                receive_shadow=False,
            )
        for key in _Z_IMAGE_M:
            source, image = images[key]
            self._image_sources[key] = source
            h[key] = scene.add_image(
                LAYER_BY_KEY[key].path,
                image,
                render_width=spec.width_m,
                render_height=spec.height_m,
                format="png",
                position=(cx, cy, _Z_IMAGE_M[key]),
                cast_shadow=False,
                receive_shadow=False,
                visible=self._visible[key],
            )
        empty = np.zeros((0, 3), np.float32)
        no_colour = np.zeros((0, 3), np.uint8)
        for key, size_m in (
            ("junctions", _MARKER_SIZE_M),
            ("aux_candidates", _MARKER_SIZE_M * 0.6),
            ("viewpoints", _MARKER_SIZE_M),
            ("visited", _MARKER_SIZE_M),
            ("frontiers", spec.resolution_m * 1.5),
        ):
            h[key] = scene.add_point_cloud(
                LAYER_BY_KEY[key].path,
                empty,
                no_colour,
                point_size=size_m,
                point_shape="circle" if key != "frontiers" else "square",
                precision="float32",
                point_shading="flat",
                visible=self._visible[key],
            )
        h["target"] = scene.add_icosphere(
            "/explore/target",
            radius=0.2,
            color=_rgb(render.TARGET_RGBA),
            position=(cx, cy, 0.2),
            cast_shadow=False,
            visible=False,
        )
        h["route"] = scene.add_line_segments(
            "/plan/route",
            np.zeros((0, 2, 3)),
            _rgb(render.ROUTE_RGBA),
            thickness=0.05,
            visible=self._visible["route"],
        )
        h["path"] = scene.add_line_segments(
            "/plan/path",
            np.zeros((0, 2, 3)),
            _rgb(render.PATH_RGBA),
            thickness=0.025,
            visible=self._visible["path"],
        )
        scene.add_frame("/robot", show_axes=False)
        radius_m = snap.params.robot_radius_m
        h["robot"] = body = scene.add_frame(
            "/robot/body", show_axes=False, visible=self._visible["robot"]
        )
        base = trimesh.creation.cylinder(radius=radius_m, height=0.35, sections=32)
        scene.add_mesh_simple(
            "/robot/body/base",
            np.asarray(base.vertices, np.float32),
            np.asarray(base.faces, np.uint32),
            color=_rgb(render.ROBOT_RGBA),
            position=(0.0, 0.0, 0.175),
            cast_shadow=False,
        )
        scene.add_box(
            "/robot/body/camera",
            color=(40, 40, 40),
            dimensions=(0.08, 0.2, 0.08),
            position=(radius_m * 0.7, 0.0, snap.params.camera_mount_height_m),
            cast_shadow=False,
        )
        scene.add_box(
            "/robot/body/mast",
            color=(90, 90, 90),
            dimensions=(0.04, 0.04, snap.params.camera_mount_height_m - 0.35),
            position=(radius_m * 0.7, 0.0, (snap.params.camera_mount_height_m + 0.35) / 2),
            cast_shadow=False,
        )
        self._robot_body = body
        h["trail"] = scene.add_frame(
            "/robot/trail", show_axes=False, visible=self._visible["trail"]
        )
        h["footprint"] = scene.add_line_segments(
            "/robot/footprint",
            np.zeros((0, 2, 3)),
            _rgb(render.FOOTPRINT_RGBA),
            thickness=0.02,
            visible=self._visible["footprint"],
        )
        h["cloud"] = scene.add_frame("/cloud", show_axes=False, visible=self._visible["cloud"])
        self._server.initial_camera.look_at = (cx, cy, 0.0)
        self._server.initial_camera.position = (cx, cy - 0.75 * size, 0.8 * size)
        self._server.initial_camera.up = (0.0, 0.0, 1.0)

    def _update_images(self, images: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        for key, (source, image) in images.items():
            self._handles[key].image = image
            self._image_sources[key] = source

    def _set_points(
        self, key: str, xy_m: np.ndarray, colour: tuple[int, int, int] | np.ndarray, z_m: float
    ) -> None:
        pts = _xyz(xy_m, z_m)
        colours = np.asarray(colour, np.uint8)
        if colours.ndim == 1:
            colours = np.broadcast_to(colours, pts.shape).copy()
        handle = self._handles[key]
        handle.points = pts
        handle.colors = colours
        self._has_data[key] = len(pts) > 0
        self._apply_visibility(key)

    def _update_markers(self, snap: Snapshot) -> None:
        layers = snap.layers
        self._set_points(
            "junctions", layers.junctions_xy_m, _rgb(render.JUNCTION_RGBA), _Z_MARKER_M
        )
        self._set_points(
            "aux_candidates", layers.aux_candidates_xy_m, _rgb(render.AUX_RGBA), _Z_MARKER_M
        )
        self._set_points(
            "viewpoints", layers.viewpoints_xy_m, _rgb(render.VIEWPOINT_RGBA), _Z_MARKER_M + 0.01
        )
        self._set_points(
            "visited", layers.visited_viewpoints_xy_m, _rgb(render.VISITED_RGBA), _Z_MARKER_M + 0.02
        )
        clusters = [np.asarray(c, np.float64).reshape(-1, 2) for c in layers.frontier_clusters_xy_m]
        if clusters:
            xy = np.vstack(clusters)
            colours = np.vstack(
                [
                    np.tile(
                        np.array(render.FRONTIER_RGBA[i % len(render.FRONTIER_RGBA)][:3], np.uint8),
                        (len(c), 1),
                    )
                    for i, c in enumerate(clusters)
                ]
            )
        else:
            xy, colours = np.zeros((0, 2)), np.zeros((0, 3), np.uint8)
        self._set_points("frontiers", xy, colours, _Z_MARKER_M - 0.02)
        target = layers.exploration_target_xy_m
        self._has_data["target"] = target is not None
        if target is not None:
            self._handles["target"].position = (float(target[0]), float(target[1]), 0.2)
        self._apply_visibility("target")

    def _update_route(self, snap: Snapshot) -> None:
        layers = snap.layers
        route = np.asarray(layers.route_xy_m, np.float64).reshape(-1, 2)
        start = np.array([[snap.pose.x_m, snap.pose.y_m]])
        legs = np.vstack([start, route]) if len(route) else np.zeros((0, 2))
        self._handles["route"].points = _polyline_segments(legs, _Z_ROUTE_M)
        self._handles["path"].points = _polyline_segments(layers.path_xy_m, _Z_ROUTE_M - 0.01)
        scene = self._server.scene
        for i, point in enumerate(route):
            kind = layers.route_kinds[i] if i < len(layers.route_kinds) else "observation"
            text = f"{i + 1}" + (" (explore)" if kind == "exploration" else "")
            position = (float(point[0]), float(point[1]), 0.45)
            if i < len(self._labels):
                self._labels[i].text = text
                self._labels[i].position = position
            else:
                self._labels.append(
                    scene.add_label(
                        f"/plan/route/label_{i:03d}",
                        text,
                        position=position,
                        anchor="bottom-center",
                    )
                )
        for label in self._labels[len(route) :]:
            label.remove()
        del self._labels[len(route) :]

    def _update_robot(self, snap: Snapshot) -> None:
        pose = snap.pose
        body = self._handles["robot"]
        body.position = (pose.x_m, pose.y_m, 0.0)
        body.wxyz = _yaw_wxyz(pose.theta_rad)
        # the footprint: the last scan's beam ends as a closed polygon at the LIDAR's height
        ends = np.asarray(snap.layers.lidar_endpoints_xy_m, np.float64).reshape(-1, 2)
        if len(ends) > _FOOTPRINT_MAX_SEGMENTS:
            ends = ends[:: math.ceil(len(ends) / _FOOTPRINT_MAX_SEGMENTS)]
        ring = np.vstack([ends, ends[:1]]) if len(ends) else ends
        self._handles["footprint"].points = _polyline_segments(ring, snap.params.lidar_height_m)
        # the trail grows by parts: only the poses since the last part are sent
        trail = np.asarray(snap.trail_xy_m, np.float64).reshape(-1, 2)
        if len(trail) < self._trail_sent:  # the session restarted the trail: redraw it whole
            self._handles["trail"].remove()
            self._handles["trail"] = self._server.scene.add_frame(
                "/robot/trail", show_axes=False, visible=self._visible["trail"]
            )
            self._trail_sent = self._trail_parts = 0
        start = max(0, self._trail_sent - 1)
        new = trail[start:]
        if len(new) >= 2:
            self._server.scene.add_line_segments(
                f"/robot/trail/part_{self._trail_parts:04d}",
                _polyline_segments(_simplify(new, tolerance_m=0.01), _Z_TRAIL_M),
                _rgb(render.TRAIL_RGBA),
                thickness=0.04,
            )
            self._trail_parts += 1
            self._trail_sent = len(trail)

    def _update_cloud(self, snap: Snapshot) -> None:
        chunks = snap.cloud_chunks
        if len(chunks) < self._chunks_sent:  # cannot happen within a generation; be safe
            self._handles["cloud"].remove()
            self._handles["cloud"] = self._server.scene.add_frame(
                "/cloud", show_axes=False, visible=self._visible["cloud"]
            )
            self._chunks_sent = 0
        size_m = snap.params.cloud_voxel_size_m
        for chunk in chunks[self._chunks_sent :]:
            # one node per chunk, empty ones too, so node i is always the session's chunk i
            self._server.scene.add_point_cloud(
                f"/cloud/chunk_{chunk.index:03d}",
                np.asarray(chunk.points_xyz_m, np.float32).reshape(-1, 3),
                np.asarray(chunk.colors_rgb, np.uint8).reshape(-1, 3),
                point_size=size_m,
                point_shape="square",
                precision="float32",
                point_shading="flat",
            )
        self._chunks_sent = len(chunks)


def _simplify(xy_m: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Douglas-Peucker simplification of a (N, 2) polyline (metres); keeps both ends."""
    if len(xy_m) <= 2:
        return xy_m
    curve = np.asarray(xy_m, np.float32).reshape(-1, 1, 2)
    return cv2.approxPolyDP(curve, tolerance_m, False).reshape(-1, 2).astype(np.float64)
