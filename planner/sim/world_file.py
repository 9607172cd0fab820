"""The YAML world format (``worlds/*.yaml``, documented in ``worlds/README.md``) as a World.

The paper's environments (Sec. II-A, Fig. 2) are offices: rooms joined by corridors, desks and shelves
along the walls carrying books, phones and cups, so that the informative region (a band along the room
boundary, Sec. II-B) holds what is worth mapping in 3D. A world file describes such a building in
those terms and this module turns it into solid :class:`Box` primitives:

- walls: a segment ``from`` -> ``to`` with a thickness and a height, lengthened by half the thickness
  at both ends so corners close; every doorway whose centre lies on a wall cuts a gap of its width
  into it, with a lintel above the door height;
- furniture is expanded into parts (named ``<furniture>/<part>``) shaped so that a 2D LIDAR at 0.3 m
  sees what a real one would: a desk is a top slab on two drawer pedestals with a modesty panel
  between them (kneehole 0.45 m, narrower than the robot), or a slab on four legs, or a solid block;
  a shelf is a bookcase (side panels, back panel, boards at ``levels_m``, top board); a cabinet is a
  solid block; a table is a slab on four legs;
- small objects (books, phones, cups, boxes) are boxes of kind ``"object"`` standing on a furniture
  top or a shelf board (checked to fit on it and under the board above) or at an explicit height.

Every field is validated before anything is built: a bad file raises one WorldFileError naming the
file, the field (``furniture[2].size``) and the problem, and no World is returned half-built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import WorldFileError
from planner.sim.ros_map import read_yaml_mapping
from planner.sim.world import Box, Doorway, Pose2D, World

# --- shapes (metres); worlds/README.md documents them ---------------------------------------------
SLAB_THICKNESS_M = 0.03  # desk and table tops
LEG_SIZE_M = 0.05  # square desk and table legs
LEG_INSET_M = 0.03  # legs set in from the top's edges
KNEEHOLE_WIDTH_M = 0.45  # gap between a desk's pedestals: less than the robot's 0.5 m diameter
MODESTY_PANEL_THICKNESS_M = 0.02
MODESTY_PANEL_BASE_M = 0.10  # the panel starts this high, so the LIDAR plane at 0.3 m meets it
SHELF_PANEL_THICKNESS_M = 0.02  # bookcase sides, boards and top
SHELF_BACK_THICKNESS_M = 0.01
MIN_PEDESTAL_WIDTH_M = 0.2

DEFAULT_WALL_THICKNESS_M = 0.15
DEFAULT_WALL_HEIGHT_M = 2.5
DEFAULT_DOOR_HEIGHT_M = 2.1

WALL_RGB = (226, 223, 216)
LINTEL_RGB = (215, 212, 205)
FURNITURE_RGB = {
    "desk": (164, 120, 78),
    "shelf": (118, 84, 54),
    "cabinet": (150, 156, 166),
    "table": (190, 160, 120),
}
OBJECT_DEFAULTS: dict[str, tuple[tuple[float, float, float], tuple[int, int, int]]] = {
    # kind: (size along its yaw, across, height in metres; colour)
    "book": ((0.24, 0.17, 0.04), (170, 40, 40)),
    "phone": ((0.15, 0.075, 0.01), (25, 25, 30)),
    "cup": ((0.08, 0.08, 0.10), (235, 235, 228)),
    "box": ((0.30, 0.20, 0.15), (190, 150, 100)),
}
DESK_STYLES = ("pedestal", "legs", "block")

_TOP_KEYS = {
    "name",
    "description",
    "size",
    "bounds",
    "defaults",
    "walls",
    "doorways",
    "furniture",
    "objects",
    "start",
}
_DEFAULT_KEYS = {"wall_thickness_m", "wall_height_m", "door_height_m"}
_WALL_KEYS = {"from", "to", "thickness_m", "height_m", "color"}
_DOOR_KEYS = {"center", "width_m", "height_m"}
_FURNITURE_KEYS = {
    "name",
    "kind",
    "center",
    "size",
    "height_m",
    "yaw_deg",
    "color",
    "levels_m",
    "style",
}
_OBJECT_KEYS = {"name", "kind", "on", "level", "z_m", "position", "size", "yaw_deg", "color"}
_START_KEYS = {"x_m", "y_m", "theta_deg"}


@dataclass(frozen=True)
class _Surface:
    """Where objects may stand on a piece of furniture, in its own frame."""

    z_m: float
    x_range_m: tuple[float, float]
    y_range_m: tuple[float, float]
    ceiling_z_m: float | None  # underside of the board above, or None for an open top


@dataclass(frozen=True)
class _Furniture:
    name: str
    kind: str
    center_xy_m: tuple[float, float]
    yaw_rad: float
    top: _Surface
    levels: tuple[_Surface, ...]


class _Checker:
    """Field validation that raises WorldFileError(path, field, problem)."""

    def __init__(self, path: str) -> None:
        self.path = path

    def fail(self, field: str, problem: str) -> WorldFileError:
        return WorldFileError(self.path, field, problem)

    def mapping(
        self, value: Any, field: str, allowed: set[str], required: tuple[str, ...] = ()
    ) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(field, f"must be a mapping of keys to values, got {_show(value)}")
        for key in value:
            if key not in allowed:
                where = f"{field}.{key}" if field else str(key)
                raise self.fail(where, f"unknown key; allowed: {', '.join(sorted(allowed))}")
        for key in required:
            if key not in value:
                raise self.fail(f"{field}.{key}" if field else key, "missing (required)")
        return value

    def items(self, value: Any, field: str) -> list[Any]:
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(field, f"must be a list, got {_show(value)}")
        return value

    def number(
        self, value: Any, field: str, *, positive: bool = False, non_negative: bool = False
    ) -> float:
        if not _is_number(value):
            raise self.fail(field, f"must be a number, got {_show(value)}")
        if positive and not value > 0:
            raise self.fail(field, f"must be a positive number, got {_show(value)}")
        if non_negative and not value >= 0:
            raise self.fail(field, f"must be a number >= 0, got {_show(value)}")
        return float(value)

    def numbers(
        self, value: Any, field: str, count: int, *, positive: bool = False, what: str = ""
    ) -> tuple[float, ...]:
        ok = isinstance(value, list) and len(value) == count and all(_is_number(v) for v in value)
        if ok and positive:
            ok = all(v > 0 for v in value)
        if not ok:
            kind = "positive numbers" if positive else "numbers"
            label = f" {what}" if what else ""
            raise self.fail(
                field, f"must be {_count_word(count)} {kind}{label}, got {_show(value)}"
            )
        return tuple(float(v) for v in value)

    def name(self, value: Any, field: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(field, f"must be a non-empty string, got {_show(value)}")
        return value.strip()

    def color(self, value: Any, field: str) -> tuple[int, int, int]:
        if isinstance(value, str):
            text = value.strip()
            if len(text) == 7 and text.startswith("#"):
                try:
                    return (int(text[1:3], 16), int(text[3:5], 16), int(text[5:7], 16))
                except ValueError:
                    pass
        elif (
            isinstance(value, list)
            and len(value) == 3
            and all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255 for v in value)
        ):
            return (value[0], value[1], value[2])
        raise self.fail(field, f"must be [r, g, b] integers 0-255 or '#rrggbb', got {_show(value)}")

    def choice(self, value: Any, field: str, options: tuple[str, ...] | list[str]) -> str:
        if value not in options:
            raise self.fail(field, f"must be one of {', '.join(options)}, got {_show(value)}")
        return str(value)


def load_world_file(path: str | Path, data: dict[str, Any] | None = None) -> World:
    """A World from a YAML world file.

    Args:
        path: the file, as the user named it (used in messages).
        data: the YAML already parsed (the dispatcher peeks at it); read from ``path`` when None.
    Raises:
        WorldFileError: the first problem found, naming the file and the field.
    """
    path = Path(path)
    if data is None:
        data = read_yaml_mapping(path)
    chk = _Checker(str(path))
    chk.mapping(data, "", _TOP_KEYS)

    name = chk.name(data["name"], "name") if "name" in data else path.stem
    description = data.get("description", "")
    if not isinstance(description, str):
        raise chk.fail("description", f"must be text, got {_show(description)}")
    bounds = _bounds(chk, data)

    defaults = chk.mapping(data.get("defaults", {}), "defaults", _DEFAULT_KEYS)
    wall_t = chk.number(
        defaults.get("wall_thickness_m", DEFAULT_WALL_THICKNESS_M),
        "defaults.wall_thickness_m",
        positive=True,
    )
    wall_h = chk.number(
        defaults.get("wall_height_m", DEFAULT_WALL_HEIGHT_M),
        "defaults.wall_height_m",
        positive=True,
    )
    door_h = chk.number(
        defaults.get("door_height_m", DEFAULT_DOOR_HEIGHT_M),
        "defaults.door_height_m",
        positive=True,
    )

    walls = [
        _wall(chk, w, f"walls[{i}]", wall_t, wall_h, bounds)
        for i, w in enumerate(chk.items(data.get("walls"), "walls"))
    ]
    doorways = [
        _doorway(chk, d, f"doorways[{i}]", door_h, bounds)
        for i, d in enumerate(chk.items(data.get("doorways"), "doorways"))
    ]
    boxes = _cut_walls(chk, walls, doorways)

    furniture: dict[str, _Furniture] = {}
    for i, item in enumerate(chk.items(data.get("furniture"), "furniture")):
        piece, parts = _furniture(chk, item, f"furniture[{i}]", i, bounds)
        if piece.name in furniture:
            raise chk.fail(
                f"furniture[{i}].name",
                f"{piece.name!r} is used twice; furniture names must be unique",
            )
        furniture[piece.name] = piece
        boxes.extend(parts)

    for i, item in enumerate(chk.items(data.get("objects"), "objects")):
        boxes.append(_object(chk, item, f"objects[{i}]", i, furniture, bounds))

    start = _start(chk, data["start"], bounds) if "start" in data else None
    return World(
        name=name,
        source=str(path),
        bounds_xy_m=bounds,
        boxes=tuple(boxes),
        doorways=tuple(Doorway(d.center_xy_m, d.width_m) for d in doorways),
        start=start,
        raster=None,
        wall_height_m=wall_h,
        metadata={"format": "yaml", "description": description.strip()},
    )


# --- sections ---------------------------------------------------------------------------------------


def _bounds(chk: _Checker, data: dict[str, Any]) -> tuple[float, float, float, float]:
    if ("size" in data) == ("bounds" in data):
        raise chk.fail(
            "size",
            "give exactly one of size: [width, height] or bounds: [x_min, y_min, x_max, y_max]",
        )
    if "size" in data:
        w, h = chk.numbers(data["size"], "size", 2, positive=True, what="[width, height] in metres")
        return (0.0, 0.0, w, h)
    x0, y0, x1, y1 = chk.numbers(data["bounds"], "bounds", 4, what="[x_min, y_min, x_max, y_max]")
    if not (x1 > x0 and y1 > y0):
        raise chk.fail(
            "bounds", f"x_max and y_max must exceed x_min and y_min, got {_show(data['bounds'])}"
        )
    return (x0, y0, x1, y1)


@dataclass(frozen=True)
class _Wall:
    field: str
    a_xy_m: tuple[float, float]
    b_xy_m: tuple[float, float]
    thickness_m: float
    height_m: float
    color_rgb: tuple[int, int, int]

    @property
    def length_m(self) -> float:
        return math.dist(self.a_xy_m, self.b_xy_m)

    @property
    def axis(self) -> np.ndarray:
        return (np.asarray(self.b_xy_m) - np.asarray(self.a_xy_m)) / self.length_m


@dataclass(frozen=True)
class _Door:
    field: str
    center_xy_m: tuple[float, float]
    width_m: float
    height_m: float


def _wall(
    chk: _Checker,
    item: Any,
    field: str,
    thickness_m: float,
    height_m: float,
    bounds: tuple[float, ...],
) -> _Wall:
    chk.mapping(item, field, _WALL_KEYS, ("from", "to"))
    a = chk.numbers(item["from"], f"{field}.from", 2, what="[x, y]")
    b = chk.numbers(item["to"], f"{field}.to", 2, what="[x, y]")
    if math.dist(a, b) < 1e-6:
        raise chk.fail(
            f"{field}.to",
            f"must differ from 'from' (a wall needs a length), got {_show(item['to'])}",
        )
    wall = _Wall(
        field,
        (a[0], a[1]),
        (b[0], b[1]),
        chk.number(item.get("thickness_m", thickness_m), f"{field}.thickness_m", positive=True),
        chk.number(item.get("height_m", height_m), f"{field}.height_m", positive=True),
        chk.color(item["color"], f"{field}.color") if "color" in item else WALL_RGB,
    )
    corners = _rect_corners(
        _wall_center(wall), (wall.length_m + wall.thickness_m, wall.thickness_m), _wall_yaw(wall)
    )
    _inside_bounds(chk, corners, field, bounds, "the wall (with its thickness)")
    return wall


def _doorway(
    chk: _Checker, item: Any, field: str, door_height_m: float, bounds: tuple[float, ...]
) -> _Door:
    chk.mapping(item, field, _DOOR_KEYS, ("center", "width_m"))
    c = chk.numbers(item["center"], f"{field}.center", 2, what="[x, y]")
    _inside_bounds(chk, np.array([c]), f"{field}.center", bounds, "the doorway's centre")
    return _Door(
        field,
        (c[0], c[1]),
        chk.number(item["width_m"], f"{field}.width_m", positive=True),
        chk.number(item.get("height_m", door_height_m), f"{field}.height_m", positive=True),
    )


def _cut_walls(chk: _Checker, walls: list[_Wall], doors: list[_Door]) -> list[Box]:
    """Wall boxes with every doorway's gap cut out (and a lintel over it)."""
    cuts: list[list[tuple[float, float, _Door]]] = [[] for _ in walls]
    for door in doors:
        hit = False
        for i, wall in enumerate(walls):
            rel = np.asarray(door.center_xy_m) - np.asarray(wall.a_xy_m)
            along = float(rel @ wall.axis)
            across = abs(float(rel[0] * wall.axis[1] - rel[1] * wall.axis[0]))
            half_t = wall.thickness_m / 2.0
            if across <= half_t + 1e-6 and -half_t - 1e-6 <= along <= wall.length_m + half_t + 1e-6:
                cuts[i].append((along - door.width_m / 2.0, along + door.width_m / 2.0, door))
                hit = True
        if not hit:
            raise chk.fail(
                f"{door.field}.center", f"{_show(list(door.center_xy_m))} lies on no wall"
            )
    boxes: list[Box] = []
    for i, wall in enumerate(walls):
        half_t = wall.thickness_m / 2.0
        # Solid intervals along the wall axis, measured from 'from', after removing the door gaps.
        pieces = [(-half_t, wall.length_m + half_t)]
        for lo, hi, _ in sorted(cuts[i], key=lambda c: c[0]):
            pieces = [
                p
                for a, b in pieces
                for p in ((a, min(b, lo)), (max(a, hi), b))
                if p[1] - p[0] > 1e-6
            ]
        yaw = _wall_yaw(wall)
        for j, (a, b) in enumerate(pieces):
            name = f"wall{i}" if len(pieces) == 1 else f"wall{i}.{j}"
            boxes.append(_wall_box(wall, a, b, 0.0, wall.height_m, yaw, name, wall.color_rgb))
        for k, (lo, hi, door) in enumerate(cuts[i]):
            lo, hi = max(lo, -half_t), min(hi, wall.length_m + half_t)
            if door.height_m < wall.height_m and hi - lo > 1e-6:
                boxes.append(
                    _wall_box(
                        wall,
                        lo,
                        hi,
                        door.height_m,
                        wall.height_m,
                        yaw,
                        f"wall{i}/lintel{k}",
                        LINTEL_RGB,
                    )
                )
    return boxes


def _wall_box(
    wall: _Wall,
    a: float,
    b: float,
    z0: float,
    z1: float,
    yaw: float,
    name: str,
    color: tuple[int, int, int],
) -> Box:
    mid = np.asarray(wall.a_xy_m) + wall.axis * ((a + b) / 2.0)
    return Box(
        center_xy_m=(float(mid[0]), float(mid[1])),
        size_xyz_m=(b - a, wall.thickness_m, z1 - z0),
        base_z_m=z0,
        yaw_rad=yaw,
        color_rgb=color,
        kind="wall",
        name=name,
    )


def _furniture(
    chk: _Checker, item: Any, field: str, index: int, bounds: tuple[float, ...]
) -> tuple[_Furniture, list[Box]]:
    chk.mapping(item, field, _FURNITURE_KEYS, ("kind", "center", "size", "height_m"))
    kind = chk.choice(item["kind"], f"{field}.kind", list(FURNITURE_RGB))
    name = chk.name(item["name"], f"{field}.name") if "name" in item else f"{kind}{index}"
    if "/" in name:
        raise chk.fail(f"{field}.name", f"must not contain '/', got {name!r}")
    cx, cy = chk.numbers(item["center"], f"{field}.center", 2, what="[x, y]")
    length, depth = chk.numbers(
        item["size"], f"{field}.size", 2, positive=True, what="[length, depth] in metres"
    )
    height = chk.number(item["height_m"], f"{field}.height_m", positive=True)
    yaw = math.radians(chk.number(item.get("yaw_deg", 0.0), f"{field}.yaw_deg"))
    color = chk.color(item["color"], f"{field}.color") if "color" in item else FURNITURE_RGB[kind]
    if "levels_m" in item and kind != "shelf":
        raise chk.fail(f"{field}.levels_m", f"only shelves have levels, this is a {kind}")
    if "style" in item and kind != "desk":
        raise chk.fail(f"{field}.style", f"only desks have a style, this is a {kind}")
    _inside_bounds(
        chk, _rect_corners((cx, cy), (length, depth), yaw), field, bounds, "its footprint"
    )

    def part(
        local_x: float, local_y: float, sx: float, sy: float, z0: float, z1: float, label: str
    ) -> Box:
        c, s = math.cos(yaw), math.sin(yaw)
        return Box(
            center_xy_m=(cx + c * local_x - s * local_y, cy + s * local_x + c * local_y),
            size_xyz_m=(sx, sy, z1 - z0),
            base_z_m=z0,
            yaw_rad=yaw,
            color_rgb=color,
            kind=kind,  # type: ignore[arg-type]
            name=f"{name}/{label}",
        )

    half_l, half_d = length / 2.0, depth / 2.0
    full_top = _Surface(height, (-half_l, half_l), (-half_d, half_d), None)
    levels: tuple[_Surface, ...] = ()
    if kind == "cabinet":
        parts = [part(0, 0, length, depth, 0.0, height, "block")]
    elif kind == "table":
        if height <= SLAB_THICKNESS_M:
            raise chk.fail(
                f"{field}.height_m",
                f"a table must be taller than its {SLAB_THICKNESS_M} m top, got {height}",
            )
        parts = [
            part(0, 0, length, depth, height - SLAB_THICKNESS_M, height, "top"),
            *_legs(part, length, depth, height),
        ]
    elif kind == "desk":
        style = chk.choice(item.get("style", "pedestal"), f"{field}.style", DESK_STYLES)
        parts = _desk(chk, field, part, style, length, depth, height)
    else:
        parts, levels = _shelf(part, length, depth, height, _levels(chk, item, field, height))
    return _Furniture(name, kind, (cx, cy), yaw, full_top, levels), parts


def _desk(
    chk: _Checker, field: str, part: Any, style: str, length: float, depth: float, height: float
) -> list[Box]:
    if style == "block":
        return [part(0, 0, length, depth, 0.0, height, "block")]
    if height <= SLAB_THICKNESS_M + MODESTY_PANEL_BASE_M:
        raise chk.fail(
            f"{field}.height_m",
            f"a desk must be taller than {SLAB_THICKNESS_M + MODESTY_PANEL_BASE_M} m, got {height}",
        )
    under = height - SLAB_THICKNESS_M
    top = part(0, 0, length, depth, under, height, "top")
    panel_y = depth / 2.0 - MODESTY_PANEL_THICKNESS_M / 2.0
    if style == "legs":
        inner = length - 2 * (LEG_INSET_M + LEG_SIZE_M)
        panel = part(
            0, panel_y, inner, MODESTY_PANEL_THICKNESS_M, MODESTY_PANEL_BASE_M, under, "panel"
        )
        return [top, *_legs(part, length, depth, height), panel]
    pedestal_w = (length - KNEEHOLE_WIDTH_M) / 2.0
    if pedestal_w < MIN_PEDESTAL_WIDTH_M:
        need = KNEEHOLE_WIDTH_M + 2 * MIN_PEDESTAL_WIDTH_M
        raise chk.fail(
            f"{field}.size",
            f"a pedestal desk needs a length of at least {need:.2f} m (use style: legs), got {length}",
        )
    x_ped = KNEEHOLE_WIDTH_M / 2.0 + pedestal_w / 2.0
    return [
        top,
        part(-x_ped, 0, pedestal_w, depth, 0.0, under, "pedestal0"),
        part(x_ped, 0, pedestal_w, depth, 0.0, under, "pedestal1"),
        part(
            0,
            panel_y,
            KNEEHOLE_WIDTH_M,
            MODESTY_PANEL_THICKNESS_M,
            MODESTY_PANEL_BASE_M,
            under,
            "panel",
        ),
    ]


def _legs(part: Any, length: float, depth: float, height: float) -> list[Box]:
    under = height - SLAB_THICKNESS_M
    dx = length / 2.0 - LEG_INSET_M - LEG_SIZE_M / 2.0
    dy = depth / 2.0 - LEG_INSET_M - LEG_SIZE_M / 2.0
    return [
        part(sx * dx, sy * dy, LEG_SIZE_M, LEG_SIZE_M, 0.0, under, f"leg{k}")
        for k, (sx, sy) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1)))
    ]


def _levels(chk: _Checker, item: dict[str, Any], field: str, height: float) -> tuple[float, ...]:
    if "levels_m" not in item:
        # Boards every 0.35 m from 0.1 m, keeping a 0.25 m gap below the top board.
        return tuple(float(z) for z in np.arange(0.10, height - 0.25 + 1e-9, 0.35))
    raw = item["levels_m"]
    if not (isinstance(raw, list) and all(_is_number(v) for v in raw)):
        raise chk.fail(
            f"{field}.levels_m", f"must be a list of board heights in metres, got {_show(raw)}"
        )
    levels = tuple(float(v) for v in raw)
    for j, z in enumerate(levels):
        if not SHELF_PANEL_THICKNESS_M <= z <= height - 2 * SHELF_PANEL_THICKNESS_M:
            raise chk.fail(
                f"{field}.levels_m[{j}]",
                f"must lie between {SHELF_PANEL_THICKNESS_M} m and {height - 2 * SHELF_PANEL_THICKNESS_M:.2f} m "
                f"(below the top board), got {z}",
            )
        if j and z <= levels[j - 1] + SHELF_PANEL_THICKNESS_M:
            raise chk.fail(
                f"{field}.levels_m[{j}]",
                f"boards must rise by more than their thickness, got {z} after {levels[j - 1]}",
            )
    return levels


def _shelf(
    part: Any, length: float, depth: float, height: float, levels_m: tuple[float, ...]
) -> tuple[list[Box], tuple[_Surface, ...]]:
    t, tb = SHELF_PANEL_THICKNESS_M, SHELF_BACK_THICKNESS_M
    half_l, half_d = length / 2.0, depth / 2.0
    inner_l = length - 2 * t
    board_d = depth - tb
    board_y = -tb / 2.0
    parts = [
        part(-half_l + t / 2.0, 0, t, depth, 0.0, height, "side0"),
        part(half_l - t / 2.0, 0, t, depth, 0.0, height, "side1"),
        part(0, half_d - tb / 2.0, inner_l, tb, 0.0, height - t, "back"),
        part(0, board_y, inner_l, board_d, height - t, height, "top"),
    ]
    surfaces = []
    inner_x, inner_y = (-half_l + t, half_l - t), (-half_d, half_d - tb)
    for j, z in enumerate(levels_m):
        parts.append(part(0, board_y, inner_l, board_d, z - t, z, f"board{j}"))
        ceiling = (levels_m[j + 1] if j + 1 < len(levels_m) else height) - t
        surfaces.append(_Surface(z, inner_x, inner_y, ceiling))
    return parts, tuple(surfaces)


def _object(
    chk: _Checker,
    item: Any,
    field: str,
    index: int,
    furniture: dict[str, _Furniture],
    bounds: tuple[float, ...],
) -> Box:
    chk.mapping(item, field, _OBJECT_KEYS, ("kind", "position"))
    kind = chk.choice(item["kind"], f"{field}.kind", list(OBJECT_DEFAULTS))
    default_size, default_color = OBJECT_DEFAULTS[kind]
    name = chk.name(item["name"], f"{field}.name") if "name" in item else f"{kind}{index}"
    px, py = chk.numbers(item["position"], f"{field}.position", 2, what="[x, y]")
    size = (
        chk.numbers(
            item["size"],
            f"{field}.size",
            3,
            positive=True,
            what="[length, width, height] in metres",
        )
        if "size" in item
        else default_size
    )
    color = chk.color(item["color"], f"{field}.color") if "color" in item else default_color
    if ("on" in item) == ("z_m" in item):
        raise chk.fail(f"{field}.on", "give exactly one of on: <furniture name> or z_m: <height>")
    if "level" in item and "on" not in item:
        raise chk.fail(f"{field}.level", "a level needs on: <shelf name>")
    support: _Furniture | None = None
    if "on" in item:
        target = item["on"]
        if not isinstance(target, str) or target not in furniture:
            known = ", ".join(furniture) or "none defined"
            raise chk.fail(
                f"{field}.on",
                f"{_show(target)} is not a furniture name defined above (known: {known})",
            )
        support = furniture[target]
    yaw_default = math.degrees(support.yaw_rad) if support else 0.0
    yaw = math.radians(chk.number(item.get("yaw_deg", yaw_default), f"{field}.yaw_deg"))
    corners = _rect_corners((px, py), size[:2], yaw)
    if support is None:
        base_z = chk.number(item["z_m"], f"{field}.z_m", non_negative=True)
        _inside_bounds(chk, corners, field, bounds, "its footprint")
    else:
        surface = support.top
        if "level" in item:
            level = item["level"]
            if support.kind != "shelf":
                raise chk.fail(
                    f"{field}.level",
                    f"only shelves have levels; {support.name!r} is a {support.kind}",
                )
            if not (
                isinstance(level, int)
                and not isinstance(level, bool)
                and 0 <= level < len(support.levels)
            ):
                raise chk.fail(
                    f"{field}.level",
                    f"must be a board index 0..{len(support.levels) - 1} of {support.name!r}, got {_show(level)}",
                )
            surface = support.levels[level]
        c, s = math.cos(support.yaw_rad), math.sin(support.yaw_rad)
        rel = corners - np.asarray(support.center_xy_m)
        local = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], axis=1)
        (x_lo, x_hi), (y_lo, y_hi) = surface.x_range_m, surface.y_range_m
        eps = 1e-6
        if not (
            np.all(local[:, 0] >= x_lo - eps)
            and np.all(local[:, 0] <= x_hi + eps)
            and np.all(local[:, 1] >= y_lo - eps)
            and np.all(local[:, 1] <= y_hi + eps)
        ):
            where = f"board {item['level']}" if "level" in item else "top"
            raise chk.fail(
                f"{field}.position",
                f"{_show([px, py])} does not put the {kind} wholly on the {where} of {support.name!r}",
            )
        if surface.ceiling_z_m is not None and surface.z_m + size[2] > surface.ceiling_z_m + eps:
            raise chk.fail(
                f"{field}.size",
                f"a {size[2]} m tall {kind} does not fit under the board above (free height "
                f"{surface.ceiling_z_m - surface.z_m:.2f} m on board {item['level']} of {support.name!r})",
            )
        base_z = surface.z_m
    return Box(
        center_xy_m=(px, py),
        size_xyz_m=(size[0], size[1], size[2]),
        base_z_m=base_z,
        yaw_rad=yaw,
        color_rgb=color,
        kind="object",
        name=name,
    )


def _start(chk: _Checker, item: Any, bounds: tuple[float, ...]) -> Pose2D:
    chk.mapping(item, "start", _START_KEYS, ("x_m", "y_m"))
    x = chk.number(item["x_m"], "start.x_m")
    y = chk.number(item["y_m"], "start.y_m")
    theta = chk.number(item.get("theta_deg", 0.0), "start.theta_deg")
    if not (bounds[0] < x < bounds[2] and bounds[1] < y < bounds[3]):
        raise chk.fail("start", f"({x}, {y}) lies outside the world bounds {_show(list(bounds))}")
    return Pose2D(x, y, math.radians(theta))


# --- geometry and wording helpers ------------------------------------------------------------------


def _wall_center(wall: _Wall) -> tuple[float, float]:
    return ((wall.a_xy_m[0] + wall.b_xy_m[0]) / 2.0, (wall.a_xy_m[1] + wall.b_xy_m[1]) / 2.0)


def _wall_yaw(wall: _Wall) -> float:
    return math.atan2(wall.b_xy_m[1] - wall.a_xy_m[1], wall.b_xy_m[0] - wall.a_xy_m[0])


def _rect_corners(center: tuple[float, float], size: tuple[float, ...], yaw: float) -> np.ndarray:
    """(4, 2) corners of a rectangle of ``size`` (along yaw, across) centred at ``center``."""
    hl, hw = size[0] / 2.0, size[1] / 2.0
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(center)


def _inside_bounds(
    chk: _Checker, points: np.ndarray, field: str, bounds: tuple[float, ...], what: str
) -> None:
    eps = 1e-6
    x0, y0, x1, y1 = bounds
    if not (
        np.all(points[:, 0] >= x0 - eps)
        and np.all(points[:, 0] <= x1 + eps)
        and np.all(points[:, 1] >= y0 - eps)
        and np.all(points[:, 1] <= y1 + eps)
    ):
        worst = points[
            np.argmax(
                np.maximum.reduce(
                    [x0 - points[:, 0], points[:, 0] - x1, y0 - points[:, 1], points[:, 1] - y1]
                )
            )
        ]
        raise chk.fail(
            field,
            f"{what} reaches ({worst[0]:.3f}, {worst[1]:.3f}), outside the world bounds {_show(list(bounds))}",
        )


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _count_word(n: int) -> str:
    return {2: "two", 3: "three", 4: "four"}.get(n, str(n))


def _show(value: Any) -> str:
    """A value as the user wrote it (YAML-ish), short."""
    if isinstance(value, list):
        text = "[" + ", ".join(_show(v) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {_show(v)}" for k, v in value.items()) + "}"
    elif value is None:
        text = "nothing"
    else:
        text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 80 else text[:77] + "..."
