"""HouseExpo floor plans (JSON with ``verts``) as a :class:`planner.sim.world.World`.

HouseExpo gives each plan as one outer polygon in metres; interior walls are slits about 0.1 m wide
traced into that polygon, so the plan's free space is exactly the polygon's interior. The rooms the
paper explores (Sec. II-A) are these polygons' pockets.

Rasterisation keeps the slits closed: a cell is FREE only when it lies entirely inside the polygon
(no part of the outline passes through it; :func:`planner.sim.ground_truth.polygon_interior_mask`),
so a slit of any positive width leaves a solid band at least one cell wide that no 4- or 8-connected
path crosses. The raster is :data:`HOUSEEXPO_RESOLUTION_M` cells (the default ground-truth resolution,
so the ground truth at that resolution is the raster itself) with :data:`HOUSEEXPO_MARGIN_M` of solid
around the polygon. Solid cells are extruded to :data:`planner.sim.ros_map.IMPORTED_WALL_HEIGHT_M`.

The ``room_category`` boxes are ignored: they overlap and can lie far outside the plan.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import WorldFileError
from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.sim.ground_truth import polygon_interior_mask
from planner.sim.ros_map import IMPORTED_WALL_HEIGHT_M, raster_blocks
from planner.sim.world import World

#: Cell size of a HouseExpo plan's raster, metres.
HOUSEEXPO_RESOLUTION_M = 0.05
#: Solid margin around the plan's bounding box, metres.
HOUSEEXPO_MARGIN_M = 0.25

_KEYS = ("verts", "id", "room_category", "room_num", "bbox")


def load_houseexpo(path: str | Path) -> World:
    """A World from a HouseExpo JSON plan.

    Raises:
        WorldFileError: not JSON, no ``verts``, ``verts`` not a polygon (fewer than 3 distinct points,
            non-numbers, zero area), unknown top-level keys.
    """
    path = Path(path)
    if not path.is_file():
        raise WorldFileError(str(path), "", "no such file")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise WorldFileError(str(path), "", "not a text file (expected UTF-8 JSON)") from None
    except json.JSONDecodeError as exc:
        raise WorldFileError(
            str(path), "", f"not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    if not isinstance(data, dict):
        raise WorldFileError(str(path), "", f"must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise WorldFileError(
            str(path), unknown[0], f"unknown key; a HouseExpo plan has {', '.join(_KEYS)}"
        )
    polygon = _polygon(path, data.get("verts"))
    raster = rasterize_plan(polygon, HOUSEEXPO_RESOLUTION_M, HOUSEEXPO_MARGIN_M)
    plan_id = data.get("id")
    name = plan_id if isinstance(plan_id, str) and plan_id else path.stem
    metadata = {"format": "houseexpo", "vertices": str(len(polygon))}
    if isinstance(data.get("room_num"), int):
        metadata["room_num"] = str(data["room_num"])
    return World(
        name=name,
        source=str(path),
        bounds_xy_m=raster.spec.extent_xy_m(),
        boxes=raster_blocks(raster, IMPORTED_WALL_HEIGHT_M),
        raster=raster,
        wall_height_m=IMPORTED_WALL_HEIGHT_M,
        metadata=metadata,
    )


def rasterize_plan(polygon_xy_m: np.ndarray, resolution_m: float, margin_m: float) -> OccupancyGrid:
    """The plan's raster: FREE inside the polygon (whole cells only), OCCUPIED elsewhere.

    Args:
        polygon_xy_m: (N, 2) outer polygon (x, y), metres.
        resolution_m: cell edge, metres.
        margin_m: solid border added around the polygon's bounding box, metres.
    Returns:
        An OccupancyGrid whose origin is a multiple of ``resolution_m`` (so grids of that resolution
        line up with it) and which contains the polygon plus the margin.
    """
    lo = polygon_xy_m.min(axis=0) - margin_m
    hi = polygon_xy_m.max(axis=0) + margin_m
    lo = np.floor(lo / resolution_m + 1e-9) * resolution_m
    cols = math.ceil((hi[0] - lo[0]) / resolution_m - 1e-9)
    rows = math.ceil((hi[1] - lo[1]) / resolution_m - 1e-9)
    spec = GridSpec(resolution_m, float(lo[0]), float(lo[1]), rows, cols)
    free = polygon_interior_mask(spec, polygon_xy_m)
    cells = np.where(free, np.uint8(Cell.FREE), np.uint8(Cell.OCCUPIED)).astype(np.uint8)
    return OccupancyGrid(spec, cells)


def _polygon(path: Path, verts: Any) -> np.ndarray:
    if verts is None:
        raise WorldFileError(
            str(path), "verts", "missing: the outer polygon [[x, y], ...] in metres is required"
        )
    if not isinstance(verts, list):
        raise WorldFileError(
            str(path), "verts", f"must be a list of [x, y] points, got {type(verts).__name__}"
        )
    for i, p in enumerate(verts):
        ok = (
            isinstance(p, list)
            and len(p) == 2
            and all(
                isinstance(q, int | float) and not isinstance(q, bool) and math.isfinite(q)
                for q in p
            )
        )
        if not ok:
            raise WorldFileError(
                str(path), f"verts[{i}]", f"must be a point [x, y] of two numbers, got {p!r}"
            )
    poly = np.asarray(verts, dtype=np.float64).reshape(-1, 2)
    if len(poly) >= 2 and np.allclose(poly[0], poly[-1]):
        poly = poly[:-1]  # a closing repeat of the first point
    if len(np.unique(poly, axis=0)) < 3:
        raise WorldFileError(
            str(path), "verts", f"not a polygon: needs at least 3 distinct points, got {len(poly)}"
        )
    x, y = poly[:, 0], poly[:, 1]
    area_m2 = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    if area_m2 < 1e-6:
        raise WorldFileError(str(path), "verts", "not a polygon: its points enclose no area")
    return poly
