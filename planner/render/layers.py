"""Snapshot layers as RGBA images: the paper's Figs. 3-11, for the browser, the HTTP API and files.

Each planner layer of a :class:`planner.mission.snapshot.Snapshot` becomes one (H, W, 4) uint8 RGBA
image on the robot's grid, upscaled by an integer ``px_per_cell`` (nearest neighbour, so cells stay
crisp). Colours follow the paper's figures: free space black, occupied white, unknown purple (Fig. 3);
the informative region green (Fig. 4); the skeleton with green junction circles V'_o-can (Fig. 5);
the coverage heat map with red auxiliary candidates V'_o-aux (Figs. 7-8); optimal viewpoints V_o
yellow and visited ones blue (Figs. 9-10); the route green with the robot red (Fig. 11).

Orientation: every image returned here is in grid orientation, row index growing with +y (row 0 is
the south edge), like ``OccupancyGrid.cells``; viser's ``add_image`` takes it as is (its row 0 lies
towards -y). Files and PNG responses are written north up: :func:`encode_png` flips the rows.
Drawing with OpenCV (circles, numbers) happens on a north-up canvas so text reads upright, and the
canvas is flipped once at the end.

Pure numpy/OpenCV: no viser, no I/O except :func:`write_figures` and :func:`encode_png`'s caller.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import cv2
import numpy as np

from planner.grid import Cell, GridSpec
from planner.mission.snapshot import Snapshot

RGBA = tuple[int, int, int, int]

# --- colours (paper's figures) ----------------------------------------------------------------------
FREE_RGBA: RGBA = (16, 16, 16, 255)  # Fig. 3: black free space
OCCUPIED_RGBA: RGBA = (245, 245, 245, 255)  # Fig. 3: white occupied
UNKNOWN_RGBA: RGBA = (120, 70, 160, 255)  # Fig. 3: purple unknown
INFORMATIVE_RGBA: RGBA = (40, 200, 70, 150)  # Fig. 4: green
OBSERVED_RGBA: RGBA = (60, 140, 255, 150)  # informative cells already covered (Fig. 10's blue)
UNCOVERED_RGBA: RGBA = (150, 30, 30, 170)  # informative cells no candidate sees (Fig. 8's holes)
SKELETON_RGBA: RGBA = (120, 220, 255, 255)
JUNCTION_RGBA: RGBA = (0, 210, 0, 255)  # Fig. 5: green circles
CANDIDATE_RGBA: RGBA = (255, 220, 0, 255)  # Fig. 7: yellow V'_o-can
AUX_RGBA: RGBA = (230, 40, 40, 255)  # Fig. 7: red V'_o-aux
VIEWPOINT_RGBA: RGBA = (255, 220, 0, 255)  # Fig. 9: yellow V_o
VISITED_RGBA: RGBA = (40, 90, 255, 255)  # Fig. 10: blue visited
ROUTE_RGBA: RGBA = (40, 230, 90, 255)  # Fig. 11: green route
PATH_RGBA: RGBA = (255, 255, 255, 200)  # the path being driven now
EXPLORATION_RGBA: RGBA = (0, 220, 255, 255)  # route targets of kind "exploration"
TARGET_RGBA: RGBA = (40, 230, 90, 255)  # Figs. 12-13: the target as a green circle
ROBOT_RGBA: RGBA = (230, 30, 30, 255)  # Fig. 11: red robot
TRAIL_RGBA: RGBA = (255, 150, 40, 230)
FOOTPRINT_RGBA: RGBA = (255, 80, 80, 60)
#: Frontier clusters cycle through these (distinct from every colour above).
FRONTIER_RGBA: tuple[RGBA, ...] = (
    (255, 105, 180, 255),
    (255, 165, 0, 255),
    (0, 255, 255, 255),
    (173, 255, 47, 255),
    (255, 0, 255, 255),
    (135, 206, 250, 255),
)

#: Every layer :func:`render_layer` knows, in drawing order (bottom first).
LAYER_NAMES: tuple[str, ...] = (
    "occupancy",
    "informative",
    "observed",
    "coverage",
    "skeleton",
    "frontiers",
    "viewpoints",
    "route",
    "robot",
)

# Marker sizes in metres, so figures of different resolutions look alike.
_MARKER_RADIUS_M = 0.2
_SMALL_MARKER_RADIUS_M = 0.1
_LINE_WIDTH_M = 0.06
_SHIFT = 4  # fractional bits of OpenCV's fixed-point drawing coordinates
_ONE = 1 << _SHIFT


def default_px_per_cell(spec: GridSpec, target_px: int = 1024) -> int:
    """The integer upscale factor that brings the grid's longer side closest to ``target_px`` (>= 1)."""
    if target_px < 1:
        raise ValueError(f"target_px must be positive, got {target_px}")
    return max(1, round(target_px / max(spec.rows, spec.cols)))


def upscale(image: np.ndarray, px_per_cell: int) -> np.ndarray:
    """Repeat every pixel ``px_per_cell`` times along rows and columns (nearest neighbour).

    Args:
        image: (H, W) or (H, W, C) array of any dtype.
    Returns:
        (H * k, W * k[, C]) array of the same dtype.
    """
    if px_per_cell < 1:
        raise ValueError(f"px_per_cell must be at least 1, got {px_per_cell}")
    if px_per_cell == 1:
        return image
    return np.repeat(np.repeat(image, px_per_cell, axis=0), px_per_cell, axis=1)


def occupancy_rgba(cells: np.ndarray, px_per_cell: int = 1) -> np.ndarray:
    """The robot's map in the paper's colours (Fig. 3).

    Args:
        cells: (rows, cols) uint8 :class:`planner.grid.Cell` values, row growing with +y.
    Returns:
        (rows * k, cols * k, 4) uint8 RGBA, opaque, grid orientation.
    """
    cells = np.asarray(cells)
    if cells.ndim != 2:
        raise ValueError(f"cells must be 2D, got shape {cells.shape}")
    lut = np.zeros((256, 4), dtype=np.uint8)
    lut[:] = UNKNOWN_RGBA  # anything unexpected shows as unknown rather than as free
    lut[Cell.FREE] = FREE_RGBA
    lut[Cell.OCCUPIED] = OCCUPIED_RGBA
    return upscale(lut[cells], px_per_cell)


def mask_rgba(mask: np.ndarray, rgba: RGBA, px_per_cell: int = 1) -> np.ndarray:
    """A boolean layer as a translucent overlay: ``rgba`` where ``mask``, fully transparent elsewhere.

    Args:
        mask: (rows, cols) bool, grid orientation.
    Returns:
        (rows * k, cols * k, 4) uint8 RGBA.
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2D, got shape {mask.shape}")
    out = np.zeros((*mask.shape, 4), dtype=np.uint8)
    out[mask] = rgba
    return upscale(out, px_per_cell)


def coverage_rgba(
    coverage_count: np.ndarray, informative: np.ndarray, px_per_cell: int = 1
) -> np.ndarray:
    """The informative-region coverage heat map (Fig. 8).

    Informative cells seen by at least one candidate are coloured by count on the viridis scale
    (1 = dark blue, the layer's maximum = yellow); informative cells no candidate sees are dark red;
    every other cell is transparent.

    Args:
        coverage_count: (rows, cols) integer, candidates seeing each cell.
        informative: (rows, cols) bool.
    Returns:
        (rows * k, cols * k, 4) uint8 RGBA.
    """
    count = np.asarray(coverage_count)
    informative = np.asarray(informative, dtype=bool)
    if count.shape != informative.shape or count.ndim != 2:
        raise ValueError(
            f"coverage_count {count.shape} and informative {informative.shape} must be the same 2D shape"
        )
    out = np.zeros((*count.shape, 4), dtype=np.uint8)
    seen = informative & (count > 0)
    if seen.any():
        top = int(count[seen].max())
        # 1..top onto 0..255; a single level maps to the middle of the scale.
        level = np.full(count.shape, 128, dtype=np.uint8)
        if top > 1:
            level = np.clip((count.astype(np.float64) - 1) * 255.0 / (top - 1), 0, 255).astype(
                np.uint8
            )
        bgr = cv2.applyColorMap(level, cv2.COLORMAP_VIRIDIS)
        out[..., 0] = bgr[..., 2]
        out[..., 1] = bgr[..., 1]
        out[..., 2] = bgr[..., 0]
        out[..., 3] = np.where(seen, 200, 0).astype(np.uint8)
        out[~seen] = 0
    out[informative & (count <= 0)] = UNCOVERED_RGBA
    return upscale(out, px_per_cell)


def frontiers_rgba(
    spec: GridSpec, clusters_xy_m: Sequence[np.ndarray], px_per_cell: int = 1
) -> np.ndarray:
    """Frontier clusters, each in its own colour, painted on the cells their points fall in.

    Args:
        clusters_xy_m: one (Ci, 2) array of frontier cell centres (x, y), world frame, metres, per
            cluster. Points outside the grid are ignored.
    Returns:
        (rows * k, cols * k, 4) uint8 RGBA, grid orientation.
    """
    out = np.zeros((spec.rows, spec.cols, 4), dtype=np.uint8)
    for i, cluster in enumerate(clusters_xy_m):
        rc = spec.world_to_cell(_xy(cluster, f"frontier cluster {i}"))
        rc = rc[spec.contains(rc)]
        out[rc[:, 0], rc[:, 1]] = FRONTIER_RGBA[i % len(FRONTIER_RGBA)]
    return upscale(out, px_per_cell)


class _Canvas:
    """A transparent north-up RGBA canvas over a grid, drawing metric shapes with OpenCV.

    Pixel (col, row) of metric (x, y): col = (x - x0) / res * k, row = H - (y - y0) / res * k.
    """

    def __init__(self, spec: GridSpec, px_per_cell: int) -> None:
        self.spec = spec
        self.k = px_per_cell
        self.px_per_m = px_per_cell / spec.resolution_m
        self.height_px = spec.rows * px_per_cell
        self.image = np.zeros((self.height_px, spec.cols * px_per_cell, 4), dtype=np.uint8)

    def px(self, xy_m: np.ndarray) -> np.ndarray:
        """(N, 2) int32 fixed-point pixel coordinates (col, row) * 2**_SHIFT of (N, 2) metric points.

        OpenCV puts integer coordinates on pixel centres, hence the half-pixel offset; the
        fractional bits keep a marker on a cell centre symmetric about that cell.
        """
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        col = (xy[:, 0] - self.spec.origin_x_m) * self.px_per_m - 0.5
        row = self.height_px - (xy[:, 1] - self.spec.origin_y_m) * self.px_per_m - 0.5
        return np.round(np.stack([col, row], axis=1) * _ONE).astype(np.int32)

    def radius(self, radius_m: float, min_px: int = 2) -> int:
        return max(min_px, round(radius_m * self.px_per_m))

    def thickness(self, width_m: float = _LINE_WIDTH_M) -> int:
        return max(1, round(width_m * self.px_per_m))

    def dots(self, xy_m: np.ndarray, rgba: RGBA, radius_m: float, filled: bool = True) -> None:
        thick = -1 if filled else self.thickness()
        r = max(2 * _ONE, round(radius_m * self.px_per_m * _ONE))
        for c, rw in self.px(xy_m):
            cv2.circle(self.image, (int(c), int(rw)), r, rgba, thick, cv2.LINE_AA, _SHIFT)

    def polyline(self, xy_m: np.ndarray, rgba: RGBA, width_m: float = _LINE_WIDTH_M) -> None:
        pts = self.px(xy_m)
        if len(pts) >= 2:
            cv2.polylines(
                self.image,
                [pts.reshape(-1, 1, 2)],
                False,
                rgba,
                self.thickness(width_m),
                cv2.LINE_AA,
                _SHIFT,
            )

    def polygon(self, xy_m: np.ndarray, rgba: RGBA) -> None:
        pts = self.px(xy_m)
        if len(pts) >= 3:
            cv2.fillPoly(self.image, [pts.reshape(-1, 1, 2)], rgba, cv2.LINE_AA, _SHIFT)

    def text(self, xy_m: np.ndarray, text: str, rgba: RGBA) -> None:
        """``text`` centred just above-right of a point, dark-outlined so it reads on any colour."""
        (c, rw) = self.px(xy_m)[0] // _ONE
        scale = max(0.35, self.radius(_MARKER_RADIUS_M) / 10.0)
        thick = max(1, round(scale * 1.5))
        org = (int(c) + self.radius(_MARKER_RADIUS_M), int(rw) - self.radius(_MARKER_RADIUS_M))
        cv2.putText(
            self.image,
            text,
            org,
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            (0, 0, 0, 255),
            thick + 2,
            cv2.LINE_AA,
        )
        cv2.putText(
            self.image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, rgba, thick, cv2.LINE_AA
        )

    def grid_oriented(self) -> np.ndarray:
        """The canvas flipped to grid orientation (row growing with +y), contiguous."""
        return np.ascontiguousarray(self.image[::-1])


def markers_rgba(
    spec: GridSpec,
    xy_m: np.ndarray,
    rgba: RGBA,
    px_per_cell: int = 1,
    radius_m: float = _MARKER_RADIUS_M,
) -> np.ndarray:
    """Filled discs of ``radius_m`` at metric points.

    Args:
        xy_m: (N, 2) points (x, y), world frame, metres.
    Returns:
        (rows * k, cols * k, 4) uint8 RGBA, grid orientation.
    """
    canvas = _Canvas(spec, px_per_cell)
    canvas.dots(_xy(xy_m, "xy_m"), rgba, radius_m)
    return canvas.grid_oriented()


def over(bottom: np.ndarray, top: np.ndarray) -> np.ndarray:
    """Porter-Duff "top over bottom" of two same-shape (H, W, 4) uint8 RGBA images (straight alpha)."""
    if bottom.shape != top.shape or bottom.shape[-1:] != (4,):
        raise ValueError(
            f"images must be the same (H, W, 4) shape, got {bottom.shape} and {top.shape}"
        )
    a_t = top[..., 3:4].astype(np.float32) / 255.0
    a_b = bottom[..., 3:4].astype(np.float32) / 255.0
    a_o = a_t + a_b * (1.0 - a_t)
    rgb = top[..., :3] * a_t + bottom[..., :3] * a_b * (1.0 - a_t)
    rgb = np.divide(rgb, a_o, out=np.zeros_like(rgb), where=a_o > 0)
    out = np.empty_like(bottom)
    out[..., :3] = np.clip(np.rint(rgb), 0, 255)
    out[..., 3:] = np.clip(np.rint(a_o * 255.0), 0, 255)
    return out


def compose(images: Sequence[np.ndarray]) -> np.ndarray:
    """Stack RGBA images bottom first with :func:`over`."""
    if not images:
        raise ValueError("compose needs at least one image")
    out = images[0]
    for img in images[1:]:
        out = over(out, img)
    return out


# --- layers of a snapshot -------------------------------------------------------------------------


def _xy(points: np.ndarray, what: str) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{what} must be (N, 2) metric points, got shape {arr.shape}")
    return arr


def _check_grid_layer(snapshot: Snapshot, name: str, array: np.ndarray) -> np.ndarray:
    if np.shape(array) != snapshot.grid.spec.shape:
        raise ValueError(
            f"layer {name} has shape {np.shape(array)}, the grid is {snapshot.grid.spec.shape}"
        )
    return np.asarray(array)


def _skeleton(snapshot: Snapshot, k: int) -> np.ndarray:
    layers = snapshot.layers
    image = mask_rgba(_check_grid_layer(snapshot, "skeleton", layers.skeleton), SKELETON_RGBA, k)
    canvas = _Canvas(snapshot.grid.spec, k)
    canvas.dots(
        _xy(layers.junctions_xy_m, "junctions_xy_m"), JUNCTION_RGBA, _MARKER_RADIUS_M, filled=False
    )
    return over(image, canvas.grid_oriented())


def _coverage(snapshot: Snapshot, k: int) -> np.ndarray:
    layers = snapshot.layers
    heat = coverage_rgba(
        _check_grid_layer(snapshot, "coverage_count", layers.coverage_count),
        _check_grid_layer(snapshot, "informative", layers.informative),
        k,
    )
    canvas = _Canvas(snapshot.grid.spec, k)
    canvas.dots(
        _xy(layers.aux_candidates_xy_m, "aux_candidates_xy_m"), AUX_RGBA, _SMALL_MARKER_RADIUS_M
    )
    return over(heat, canvas.grid_oriented())


def _frontiers(snapshot: Snapshot, k: int) -> np.ndarray:
    layers = snapshot.layers
    image = frontiers_rgba(snapshot.grid.spec, layers.frontier_clusters_xy_m, k)
    if layers.exploration_target_xy_m is not None:
        canvas = _Canvas(snapshot.grid.spec, k)
        canvas.dots(
            _xy(np.reshape(layers.exploration_target_xy_m, (1, 2)), "target"),
            TARGET_RGBA,
            _MARKER_RADIUS_M * 1.5,
            filled=False,
        )
        image = over(image, canvas.grid_oriented())
    return image


def _viewpoints(snapshot: Snapshot, k: int, visited: bool = True) -> np.ndarray:
    layers = snapshot.layers
    canvas = _Canvas(snapshot.grid.spec, k)
    if visited:
        canvas.dots(
            _xy(layers.visited_viewpoints_xy_m, "visited_viewpoints_xy_m"),
            VISITED_RGBA,
            _MARKER_RADIUS_M,
        )
    canvas.dots(_xy(layers.viewpoints_xy_m, "viewpoints_xy_m"), VIEWPOINT_RGBA, _MARKER_RADIUS_M)
    return canvas.grid_oriented()


def _route(snapshot: Snapshot, k: int) -> np.ndarray:
    layers = snapshot.layers
    canvas = _Canvas(snapshot.grid.spec, k)
    route = _xy(layers.route_xy_m, "route_xy_m")
    canvas.polyline(_xy(layers.path_xy_m, "path_xy_m"), PATH_RGBA, _LINE_WIDTH_M / 2)
    if len(route):
        start = np.array([[snapshot.pose.x_m, snapshot.pose.y_m]])
        canvas.polyline(np.vstack([start, route]), ROUTE_RGBA)
        for i, (point, kind) in enumerate(zip(route, layers.route_kinds, strict=False)):
            rgba = VIEWPOINT_RGBA if kind == "observation" else EXPLORATION_RGBA
            canvas.dots(point[None], rgba, _MARKER_RADIUS_M, filled=False)
            canvas.text(point[None], str(i + 1), rgba)
    return canvas.grid_oriented()


def _robot(snapshot: Snapshot, k: int) -> np.ndarray:
    layers = snapshot.layers
    canvas = _Canvas(snapshot.grid.spec, k)
    pose = snapshot.pose
    canvas.polygon(_xy(layers.lidar_endpoints_xy_m, "lidar_endpoints_xy_m"), FOOTPRINT_RGBA)
    canvas.polyline(_xy(snapshot.trail_xy_m, "trail_xy_m"), TRAIL_RGBA)
    centre = np.array([[pose.x_m, pose.y_m]])
    radius_m = snapshot.params.robot_radius_m
    canvas.dots(centre, ROBOT_RGBA, radius_m)
    nose = centre + radius_m * np.array([[np.cos(pose.theta_rad), np.sin(pose.theta_rad)]])
    canvas.polyline(np.vstack([centre, nose]), (255, 255, 255, 255), radius_m / 3)
    return canvas.grid_oriented()


_RENDERERS: dict[str, Callable[[Snapshot, int], np.ndarray]] = {
    "occupancy": lambda s, k: occupancy_rgba(s.grid.cells, k),
    "informative": lambda s, k: mask_rgba(
        _check_grid_layer(s, "informative", s.layers.informative), INFORMATIVE_RGBA, k
    ),
    "observed": lambda s, k: mask_rgba(
        _check_grid_layer(s, "observed", s.layers.observed), OBSERVED_RGBA, k
    ),
    "coverage": _coverage,
    "skeleton": _skeleton,
    "frontiers": _frontiers,
    "viewpoints": _viewpoints,
    "route": _route,
    "robot": _robot,
}


def render_layer(snapshot: Snapshot, name: str, px_per_cell: int | None = None) -> np.ndarray:
    """One layer of a snapshot as an image.

    Args:
        snapshot: the mission state to draw.
        name: one of :data:`LAYER_NAMES`.
        px_per_cell: integer upscale; None picks :func:`default_px_per_cell`.
    Returns:
        (rows * k, cols * k, 4) uint8 RGBA in grid orientation (row 0 = south edge). Only
        "occupancy" is opaque; the others are overlays, transparent where they have nothing.
    """
    if name not in _RENDERERS:
        raise ValueError(f"unknown layer {name!r}; known: {', '.join(LAYER_NAMES)}")
    k = default_px_per_cell(snapshot.grid.spec) if px_per_cell is None else int(px_per_cell)
    if k < 1:
        raise ValueError(f"px_per_cell must be at least 1, got {px_per_cell}")
    return _RENDERERS[name](snapshot, k)


def render_composite(
    snapshot: Snapshot, names: Sequence[str] = LAYER_NAMES, px_per_cell: int | None = None
) -> np.ndarray:
    """Several layers over one another (in the order given, bottom first), grid orientation RGBA."""
    k = default_px_per_cell(snapshot.grid.spec) if px_per_cell is None else int(px_per_cell)
    return compose([render_layer(snapshot, n, k) for n in names])


def encode_png(image: np.ndarray, north_up: bool = True) -> bytes:
    """PNG bytes of an RGBA/RGB image in grid orientation; ``north_up`` flips it so +y is up in viewers.

    Args:
        image: (H, W, 4) or (H, W, 3) uint8 RGB(A), row growing with +y.
    """
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(f"image must be (H, W, 3|4) uint8, got {image.shape} {image.dtype}")
    img = image[::-1] if north_up else image
    code = cv2.COLOR_RGBA2BGRA if img.shape[2] == 4 else cv2.COLOR_RGB2BGR
    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(img), code))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


#: The figures :func:`write_figures` writes: file stem -> layers (bottom first), after the paper.
FIGURES: dict[str, tuple[str, ...]] = {
    "fig03_map": ("occupancy",),
    "fig04_informative_region": ("occupancy", "informative"),
    "fig05_skeleton_junctions": ("occupancy", "skeleton"),
    "fig07_coverage_candidates": ("occupancy", "coverage", "candidates"),
    "fig08_informative_coverage": ("occupancy", "coverage"),
    "fig09_viewpoints": ("occupancy", "informative", "viewpoints_only"),
    "fig10_visited_viewpoints": ("occupancy", "observed", "viewpoints"),
    "fig11_route": ("occupancy", "viewpoints", "route", "robot"),
    "overview": (
        "occupancy",
        "informative",
        "observed",
        "frontiers",
        "viewpoints",
        "route",
        "robot",
    ),
}


def _figure_layer(snapshot: Snapshot, name: str, k: int) -> np.ndarray:
    if name == "candidates":  # Fig. 7's yellow V'_o-can over the coverage map
        return markers_rgba(
            snapshot.grid.spec,
            _xy(snapshot.layers.junctions_xy_m, "junctions_xy_m"),
            CANDIDATE_RGBA,
            k,
            _SMALL_MARKER_RADIUS_M,
        )
    if name == "viewpoints_only":  # Fig. 9 shows V_o alone
        return _viewpoints(snapshot, k, visited=False)
    return render_layer(snapshot, name, k)


def write_figures(
    snapshot: Snapshot, out_dir: str | Path, px_per_cell: int | None = None
) -> dict[str, Path]:
    """Write the paper-style figures of one snapshot as north-up PNGs into ``out_dir``.

    Fig. 6 (one viewpoint's coverage region) is not written: a snapshot does not carry the
    visibility of a single viewpoint. Fig. 7 shows the informative-region coverage (the snapshot's
    ``coverage_count``) rather than free-space coverage.

    Returns:
        file stem (see :data:`FIGURES`) -> path written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    k = default_px_per_cell(snapshot.grid.spec) if px_per_cell is None else int(px_per_cell)
    written: dict[str, Path] = {}
    for stem, names in FIGURES.items():
        image = compose([_figure_layer(snapshot, n, k) for n in names])
        path = out / f"{stem}.png"
        path.write_bytes(encode_png(image))
        written[stem] = path
    return written
