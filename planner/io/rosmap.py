"""Any occupancy grid as a ROS ``map_server`` map: a PGM image and its YAML, as ``map_saver`` writes.

The paper's 2D maps (Sec. II-A, Fig. 3) are occupancy grids classified into free, occupied and
unknown; ROS tools (map_server, RViz, nav2) read them in this form. The image is binary PGM (P5,
maxval 255) with the top row first (largest y; our grids store row 0 at the bottom, so rows are
flipped), free cells 254, occupied 0 and unknown 205, exactly ``map_saver``'s trinary output. The YAML
says ``mode: trinary``, ``negate: 0``, ``resolution``, ``origin: [x, y, 0.0]`` (the lower-left corner
of the lower-left cell) and the thresholds ``occupied_thresh: 0.65`` and ``free_thresh: 0.196``.

Why 0.196 and not 0.25: map_server turns a grey level ``v`` into ``p = (255 - v) / 255``; unknown 205
gives p = 0.196, which a ``free_thresh`` of 0.25 would load as FREE. ROS 1's map_saver writes 0.196 for
this reason, and nav2 fixed its saver the same way (ros-navigation/navigation2 #5278). With 0.196,
254 -> p = 0.004 is free, 0 -> p = 1 is occupied and 205 stays unknown in every map_server reader,
including :func:`planner.sim.ros_map.load_ros_map`.

Both files are written atomically (``planner.io.atomic``), the image first, so the YAML never names a
missing or partial image.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.grid import Cell, OccupancyGrid
from planner.io.atomic import atomic_write_bytes

#: Grey levels of map_saver's trinary images.
FREE_GREY = 254
OCCUPIED_GREY = 0
UNKNOWN_GREY = 205
OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196

_SUFFIXES = (".yaml", ".yml", ".pgm")


def write_ros_map(grid: OccupancyGrid, stem_path: str | Path) -> tuple[Path, Path]:
    """Write ``grid`` as ``<stem>.pgm`` and ``<stem>.yaml``.

    Args:
        grid: any classified grid (ground truth or the robot's map).
        stem_path: the files' path without suffix (a ``.yaml``/``.pgm`` suffix is accepted and
            replaced); its folder must exist.
    Returns:
        (pgm_path, yaml_path).
    """
    stem = Path(stem_path)
    if stem.suffix.lower() in _SUFFIXES:
        stem = stem.with_suffix("")
    if not stem.name:
        raise ValueError(f"stem_path must name a file, got {str(stem_path)!r}")
    cells = np.asarray(grid.cells)
    if cells.max(initial=0) > max(Cell):
        raise ValueError(f"grid holds values other than Cell members (max {int(cells.max())})")
    lut = np.zeros(max(Cell) + 1, dtype=np.uint8)
    lut[Cell.FREE] = FREE_GREY
    lut[Cell.OCCUPIED] = OCCUPIED_GREY
    lut[Cell.UNKNOWN] = UNKNOWN_GREY
    image = np.ascontiguousarray(lut[cells][::-1])  # row 0 of the image is the top (largest y)
    spec = grid.spec
    header = f"P5\n# vantage occupancy grid, {spec.resolution_m!r} m/cell\n{spec.cols} {spec.rows}\n255\n"
    pgm_path = stem.with_name(stem.name + ".pgm")
    yaml_path = stem.with_name(stem.name + ".yaml")
    atomic_write_bytes(pgm_path, [header.encode("ascii"), image.data])
    yaml_text = (
        f"image: {pgm_path.name}\n"
        "mode: trinary\n"
        f"resolution: {float(spec.resolution_m)!r}\n"
        f"origin: [{float(spec.origin_x_m)!r}, {float(spec.origin_y_m)!r}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {OCCUPIED_THRESH}\n"
        f"free_thresh: {FREE_THRESH}\n"
    )
    atomic_write_bytes(yaml_path, yaml_text.encode("utf-8"))
    return pgm_path, yaml_path
