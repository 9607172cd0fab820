"""ROS map_server maps (YAML + PGM) as a :class:`planner.sim.world.World`.

Surveyed 2D maps are how the paper's own environments were represented (Sec. II-A, Fig. 3: free,
occupied and unknown regions). This loader follows map_server's rules exactly:

- grey value ``v`` of maximum ``maxval`` gives occupancy ``p = (maxval - v) / maxval`` (``negate: 0``)
  or ``p = v / maxval`` (``negate: 1``);
- ``mode: trinary`` (the default): OCCUPIED if ``p > occupied_thresh``, FREE if ``p < free_thresh``,
  UNKNOWN otherwise; ``mode: scale``: the same two ends, and a cell in between holds a graded occupancy,
  which a yes/no ground truth takes as OCCUPIED (something is partly there); ``mode: raw`` is rejected
  (raw images hold occupancy numbers, not grey levels);
- row 0 of the image is the top of the map (largest y), so rows are flipped to the project's convention
  (row grows with +y); ``origin`` [x, y, yaw] is the pose of the lower-left pixel (yaw must be 0:
  rotated maps are rejected, as many ROS tools ignore yaw); ``image`` is relative to the YAML's folder.

The raster is kept in :attr:`World.raster` (FREE / OCCUPIED / UNKNOWN); the ground truth treats both
OCCUPIED and UNKNOWN as solid (a survey leaves furniture unknown). For the 3D scene, solid cells are
merged into rectangles (runs along each row, stacked while the next row has the same run) and extruded
as boxes of kind ``"block"`` to :data:`IMPORTED_WALL_HEIGHT_M`.

Images: binary (P5) and ASCII (P2) PGM with any maxval up to 65535; other formats Pillow reads (PNG,
BMP) with colour channels averaged as map_server does.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.errors import WorldFileError
from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.sim.world import Box, World

#: Height imported 2D plans are extruded to, metres (a typical office storey's clear height).
IMPORTED_WALL_HEIGHT_M = 2.5

#: Colours of extruded blocks: surveyed obstacles light grey, unknown (unseen, furniture) darker.
OCCUPIED_BLOCK_RGB = (205, 205, 200)
UNKNOWN_BLOCK_RGB = (130, 120, 110)

_KEYS = ("image", "mode", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
_DEFAULTS = {"mode": "trinary", "negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196}


def load_ros_map(path: str | Path, data: dict[str, Any] | None = None) -> World:
    """A World from a map_server YAML and the image it names.

    Args:
        path: the YAML file, as the user named it (used in messages).
        data: the YAML already parsed (the dispatcher peeks at it); read from ``path`` when None.
    Raises:
        WorldFileError: naming the YAML or the image, the field and what is wrong.
    """
    path = Path(path)
    if data is None:
        data = read_yaml_mapping(path)
    unknown = sorted(set(data) - set(_KEYS), key=str)
    if unknown:
        raise WorldFileError(
            str(path), str(unknown[0]), f"unknown key; a ROS map YAML has {', '.join(_KEYS)}"
        )
    if "image" not in data:
        raise WorldFileError(str(path), "image", "missing: the map image file name is required")
    image = data["image"]
    if not isinstance(image, str) or not image.strip():
        raise WorldFileError(str(path), "image", f"must be a file name, got {image!r}")
    resolution_m = _positive(path, data, "resolution")
    origin = data.get("origin")
    if origin is None:
        raise WorldFileError(
            str(path), "origin", "missing: [x, y, yaw] of the lower-left pixel is required"
        )
    if not (isinstance(origin, list) and len(origin) == 3 and all(_is_number(o) for o in origin)):
        raise WorldFileError(
            str(path), "origin", f"must be three numbers [x, y, yaw], got {origin!r}"
        )
    ox, oy, yaw = (float(o) for o in origin)
    if abs(yaw) > 1e-9:
        raise WorldFileError(
            str(path),
            "origin",
            f"yaw {yaw} rad is not supported (rotated maps; many ROS tools ignore yaw too): set it to 0",
        )
    mode = data.get("mode", _DEFAULTS["mode"])
    if mode == "raw":
        raise WorldFileError(
            str(path),
            "mode",
            "'raw' is not supported: raw images hold occupancy values, not grey levels; use trinary or scale",
        )
    if mode not in ("trinary", "scale"):
        raise WorldFileError(str(path), "mode", f"must be trinary, scale or raw, got {mode!r}")
    negate = data.get("negate", _DEFAULTS["negate"])
    if isinstance(negate, bool):
        negate = int(negate)
    if negate not in (0, 1) or isinstance(negate, float):
        raise WorldFileError(str(path), "negate", f"must be 0 or 1, got {negate!r}")
    occ = _unit_interval(path, data, "occupied_thresh")
    free = _unit_interval(path, data, "free_thresh")
    if not free < occ:
        raise WorldFileError(
            str(path),
            "free_thresh",
            f"must be below occupied_thresh ({occ}), got {free}: thresholds out of order",
        )

    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    values, maxval = read_image(image_path)
    classes = classify(
        values, maxval, mode=mode, negate=bool(negate), occupied_thresh=occ, free_thresh=free
    )
    rows, cols = classes.shape
    spec = GridSpec(resolution_m, ox, oy, rows, cols)
    # Row 0 of the image is the top (largest y); our row 0 is the bottom.
    raster = OccupancyGrid(spec, np.ascontiguousarray(classes[::-1]))
    return World(
        name=path.stem,
        source=str(path),
        bounds_xy_m=spec.extent_xy_m(),
        boxes=raster_blocks(raster, IMPORTED_WALL_HEIGHT_M),
        raster=raster,
        wall_height_m=IMPORTED_WALL_HEIGHT_M,
        metadata={
            "format": "ros_map",
            "image": str(image_path),
            "mode": str(mode),
            "resolution_m": repr(resolution_m),
        },
    )


def classify(
    values: np.ndarray,
    maxval: int,
    *,
    mode: str,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
) -> np.ndarray:
    """map_server's classification of grey values.

    Args:
        values: (H, W) integer grey levels in [0, maxval], image row order (row 0 = top).
        maxval: the image's white level.
        mode: "trinary" or "scale".
        negate: whether white means occupied.
        occupied_thresh, free_thresh: thresholds on p in [0, 1].
    Returns:
        (H, W) uint8 :class:`Cell` values, same row order.
    """
    v = values.astype(np.float64)
    p = v / maxval if negate else (maxval - v) / maxval
    between = Cell.UNKNOWN if mode == "trinary" else Cell.OCCUPIED
    out = np.full(values.shape, np.uint8(between), dtype=np.uint8)
    out[p > occupied_thresh] = Cell.OCCUPIED
    out[p < free_thresh] = Cell.FREE
    return out


def read_image(path: Path) -> tuple[np.ndarray, int]:
    """Grey levels of a map image: ((H, W) int array, row 0 = top; maxval).

    PGM (P5, P2) is parsed here so that truncation and bad headers are reported precisely; other
    formats go through Pillow (colour averaged over R, G, B as map_server does).
    """
    if not path.is_file():
        raise WorldFileError(str(path), "image", "no such image file")
    raw = path.read_bytes()
    if raw[:2] in (b"P5", b"P2"):
        return _parse_pgm(path, raw)
    if path.suffix.lower() == ".pgm":
        raise WorldFileError(
            str(path), "header", f"not a PGM image: magic {raw[:2]!r}, expected P5 or P2"
        )
    return _read_with_pillow(path)


def _parse_pgm(path: Path, raw: bytes) -> tuple[np.ndarray, int]:
    magic = raw[:2]
    pos = 2
    tokens: list[int] = []
    while len(tokens) < 3:
        # Whitespace and '#' comments (to end of line) may separate header tokens.
        while pos < len(raw) and (raw[pos : pos + 1].isspace() or raw[pos : pos + 1] == b"#"):
            if raw[pos : pos + 1] == b"#":
                end = raw.find(b"\n", pos)
                pos = len(raw) if end < 0 else end + 1
            else:
                pos += 1
        start = pos
        while pos < len(raw) and raw[pos : pos + 1].isdigit():
            pos += 1
        if start == pos:
            field = ("width", "height", "maxval")[len(tokens)]
            got = raw[start : start + 10]
            raise WorldFileError(
                str(path),
                "header",
                f"truncated or malformed PGM header: expected {field}, got {got!r}",
            )
        tokens.append(int(raw[start:pos]))
    width, height, maxval = tokens
    if width <= 0 or height <= 0:
        raise WorldFileError(
            str(path), "header", f"image must have at least one pixel, got {width}x{height}"
        )
    if not 1 <= maxval <= 65535:
        raise WorldFileError(str(path), "header", f"maxval must be 1..65535, got {maxval}")
    if magic == b"P5":
        pos += 1  # exactly one whitespace byte separates maxval from the pixels
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = width * height * dtype.itemsize
        if len(raw) - pos < need:
            raise WorldFileError(
                str(path),
                "pixels",
                f"truncated: {width}x{height} image needs {need} bytes, file has {max(0, len(raw) - pos)}",
            )
        values = np.frombuffer(raw, dtype=dtype, count=width * height, offset=pos).reshape(
            height, width
        )
    else:
        try:
            numbers = np.array(raw[pos:].split(), dtype=np.int64)
        except ValueError:
            raise WorldFileError(
                str(path), "pixels", "ASCII PGM pixels must be whole numbers"
            ) from None
        if numbers.size < width * height:
            raise WorldFileError(
                str(path),
                "pixels",
                f"truncated: {width}x{height} image needs {width * height} values, file has {numbers.size}",
            )
        values = numbers[: width * height].reshape(height, width)
    if int(values.max()) > maxval:
        raise WorldFileError(
            str(path), "pixels", f"value {int(values.max())} exceeds maxval {maxval}"
        )
    return values.astype(np.int64), maxval


def _read_with_pillow(path: Path) -> tuple[np.ndarray, int]:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            img.load()
            if img.mode in ("I;16", "I;16B", "I;16L", "I"):
                values = np.asarray(img, dtype=np.int64)
                return values, 65535 if int(values.max(initial=0)) > 255 else 255
            rgb = np.asarray(img.convert("RGB"), dtype=np.int64)
    except (UnidentifiedImageError, OSError) as exc:
        raise WorldFileError(str(path), "image", f"cannot read the image: {exc}") from None
    return (rgb.sum(axis=2) + 1) // 3, 255


def raster_blocks(raster: OccupancyGrid, height_m: float) -> tuple[Box, ...]:
    """Solid cells of a raster as few boxes: row runs, stacked while the next row repeats the run.

    Args:
        raster: the plan; OCCUPIED and UNKNOWN cells are merged separately (different colours).
        height_m: extrusion height, metres.
    Returns:
        Boxes of kind "block", axis-aligned, standing on the floor; their union is exactly the solid
        cells.
    """
    spec = raster.spec
    boxes: list[Box] = []
    for cls, color, label in (
        (Cell.OCCUPIED, OCCUPIED_BLOCK_RGB, "occupied"),
        (Cell.UNKNOWN, UNKNOWN_BLOCK_RGB, "unknown"),
    ):
        for r0, r1, c0, c1 in merge_rectangles(raster.cells == cls):
            x0 = spec.origin_x_m + c0 * spec.resolution_m
            x1 = spec.origin_x_m + c1 * spec.resolution_m
            y0 = spec.origin_y_m + r0 * spec.resolution_m
            y1 = spec.origin_y_m + r1 * spec.resolution_m
            boxes.append(
                Box(
                    center_xy_m=((x0 + x1) / 2.0, (y0 + y1) / 2.0),
                    size_xyz_m=(x1 - x0, y1 - y0, height_m),
                    color_rgb=color,
                    kind="block",
                    name=f"{label}_{len(boxes)}",
                )
            )
    return tuple(boxes)


def merge_rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover a boolean mask exactly by disjoint rectangles.

    Runs of True along each row are found at once with ``np.diff``; a run continues the rectangle above
    it when the previous row had a run with the same columns.

    Args:
        mask: (rows, cols) bool.
    Returns:
        [(r0, r1, c0, c1)], half-open index ranges; their union is ``mask``.
    """
    rows, cols = mask.shape
    padded = np.zeros((rows, cols + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    edges = np.diff(padded, axis=1)
    run_row, run_c0 = np.nonzero(edges == 1)
    _, run_c1 = np.nonzero(edges == -1)  # row-major like the starts: one end per start
    rects: list[tuple[int, int, int, int]] = []
    open_runs: dict[
        tuple[int, int], int
    ] = {}  # (c0, c1) -> first row, for runs of the previous row
    prev_row = -2
    splits = np.flatnonzero(np.diff(run_row)) + 1
    for rr, cc0, cc1 in zip(
        np.split(run_row, splits), np.split(run_c0, splits), np.split(run_c1, splits), strict=True
    ):
        if rr.size == 0:
            continue
        row = int(rr[0])
        if row != prev_row + 1:
            rects.extend((r0, prev_row + 1, c0, c1) for (c0, c1), r0 in open_runs.items())
            open_runs = {}
        current = {
            key: open_runs.pop(key, row) for key in zip(cc0.tolist(), cc1.tolist(), strict=True)
        }
        # Runs of the previous row that this row does not repeat end there.
        rects.extend((r0, row, c0, c1) for (c0, c1), r0 in open_runs.items())
        open_runs = current
        prev_row = row
    rects.extend((r0, prev_row + 1, c0, c1) for (c0, c1), r0 in open_runs.items())
    return rects


# libyaml's parser when PyYAML was built with it (4x faster on a world with a thousand objects).
_SafeBase: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Yaml12Loader(_SafeBase):  # type: ignore[misc, valid-type]
    """SafeLoader with YAML 1.2 booleans: only true/false, so keys like ``on:`` and ``no:`` stay text."""


_Yaml12Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    """A YAML file's top-level mapping, or WorldFileError naming the file and the line.

    Booleans follow YAML 1.2 (only true/false), so the world format's ``on:`` key is not read as True.
    """
    if not path.is_file():
        raise WorldFileError(str(path), "", "no such file")
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_Yaml12Loader)
    except UnicodeDecodeError:
        raise WorldFileError(str(path), "", "not a text file (expected UTF-8 YAML)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise WorldFileError(str(path), "", f"not valid YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise WorldFileError(
            str(path), "", f"must be a YAML mapping of keys to values, got {type(data).__name__}"
        )
    return data


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _positive(path: Path, data: dict[str, Any], key: str) -> float:
    if key not in data:
        raise WorldFileError(str(path), key, "missing: metres per pixel is required")
    value = data[key]
    if not (_is_number(value) and value > 0):
        raise WorldFileError(str(path), key, f"must be a positive number, got {value!r}")
    return float(value)


def _unit_interval(path: Path, data: dict[str, Any], key: str) -> float:
    value = data.get(key, _DEFAULTS[key])
    if not (_is_number(value) and 0.0 <= value <= 1.0):
        raise WorldFileError(str(path), key, f"must be a number in [0, 1], got {value!r}")
    return float(value)
