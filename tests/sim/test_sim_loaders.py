"""Loaders: ROS map_server maps, HouseExpo plans, dispatch by name or file, and start poses.

Real plans from ``../shared/maps`` (beside the repository; CI lays it out the same way) are all loaded
and checked against the sizes in their SOURCES.md; the rules themselves are checked on tiny hand-written
PGM / YAML / JSON files with known answers.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from planner.errors import StartPoseError, WorldFileError
from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.params import Params
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.houseexpo import HOUSEEXPO_MARGIN_M, load_houseexpo
from planner.sim.loaders import (
    check_start,
    clearance_m,
    default_start,
    load_world,
    parse_start,
    resolve_start,
)
from planner.sim.ros_map import IMPORTED_WALL_HEIGHT_M, load_ros_map, merge_rectangles
from planner.sim.scene import build_scene
from planner.sim.world import Pose2D, World

MAPS = Path(__file__).resolve().parents[2] / ".." / "shared" / "maps"
PARAMS = Params()


def _sources_table(heading: str) -> list[list[str]]:
    text = (MAPS / "SOURCES.md").read_text()
    section = text.split(heading, 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| `")]
    return [[cell.strip().strip("`") for cell in row.strip("|").split("|")] for row in rows]


def _leading_number(text: str) -> float:
    match = re.match(r"[0-9.]+", text)
    assert match, text
    return float(match.group(0))


def _size_pair(text: str) -> tuple[float, float]:
    a, b = re.match(r"([0-9.]+)x([0-9.]+)", text).groups()
    return float(a), float(b)


ROS_ROWS = _sources_table("## ROS map_server maps") if MAPS.is_dir() else []
HOUSEEXPO_ROWS = _sources_table("## HouseExpo floor plans") if MAPS.is_dir() else []


def test_shared_maps_are_there():
    assert MAPS.is_dir(), (
        f"the real floor plans are expected at {MAPS} (shared/ beside the repository)"
    )
    assert len(ROS_ROWS) == 7 and len(HOUSEEXPO_ROWS) == 7
    assert sorted(p.stem for p in (MAPS / "ros").glob("*.yaml")) == sorted(r[0] for r in ROS_ROWS)
    assert sorted(p.name for p in (MAPS / "houseexpo").glob("*.json")) == sorted(
        r[0] for r in HOUSEEXPO_ROWS
    )


# --- the real plans ---------------------------------------------------------------------------------


@pytest.mark.parametrize("row", ROS_ROWS, ids=[r[0] for r in ROS_ROWS])
def test_every_ros_map_loads_at_its_documented_size(row):
    name, px, m_per_px, size_m = row[:4]
    world = load_world(str(MAPS / "ros" / f"{name}.yaml"))
    assert world.raster is not None and world.metadata["format"] == "ros_map"
    cols, rows = (int(v) for v in px.split("x"))
    assert world.raster.spec.shape == (rows, cols)
    assert world.raster.spec.resolution_m == pytest.approx(_leading_number(m_per_px), rel=2e-3)
    width, height = _size_pair(size_m)
    assert world.width_m == pytest.approx(width, abs=0.06) and world.height_m == pytest.approx(
        height, abs=0.06
    )
    gt = ground_truth_grid(world, PARAMS.grid_resolution_m, PARAMS.lidar_height_m)
    assert set(np.unique(gt.cells)) == {Cell.FREE, Cell.OCCUPIED}
    # Unknown cells are solid, and no free cell of the ground truth is solid in the raster.
    src_free = ground_truth_grid(
        World(name="free", source="", bounds_xy_m=world.bounds_xy_m, raster=world.raster), 0.05, 0.3
    ).free
    np.testing.assert_array_equal(gt.free, src_free)
    if gt.spec == world.raster.spec:
        assert not np.any(gt.free & (world.raster.cells != Cell.FREE))
    start = default_start(world, gt, PARAMS.robot_radius_m)
    check_start(start, gt, PARAMS.robot_radius_m)
    # Blocks cover exactly the solid raster cells, at the documented height.
    assert all(b.kind == "block" and b.size_xyz_m[2] == IMPORTED_WALL_HEIGHT_M for b in world.boxes)
    area = sum(b.size_xyz_m[0] * b.size_xyz_m[1] for b in world.boxes)
    solid_area = np.count_nonzero(world.raster.cells != Cell.FREE) * world.raster.spec.cell_area_m2
    assert area == pytest.approx(solid_area, rel=1e-9)


def test_the_largest_ros_maps_build_a_scene():
    for name in ("fr_intel", "stage_willow_full"):
        world = load_world(str(MAPS / "ros" / f"{name}.yaml"))
        scene = build_scene(world)
        assert len(scene.mesh.faces) == 12 * (len(world.boxes) + 1)
        assert len(world.boxes) < world.raster.cells.size / 20  # merged, not one box per pixel


def test_willow_grey_outside_is_unknown_not_free():
    world = load_world(str(MAPS / "ros" / "stage_willow_full.yaml"))
    top_left = world.raster.cells[-1, 0]  # image pixel (0, 0), value 206 with free_thresh 0.1
    assert top_left == Cell.UNKNOWN


@pytest.mark.parametrize("row", HOUSEEXPO_ROWS, ids=[r[0][:8] for r in HOUSEEXPO_ROWS])
def test_every_houseexpo_plan_loads_at_its_documented_size(row):
    name, rooms, size_m = row[:3]
    path = MAPS / "houseexpo" / name
    world = load_world(str(path))
    verts = np.array(json.loads(path.read_text())["verts"])
    width, height = _size_pair(size_m)
    span = verts.max(axis=0) - verts.min(axis=0)
    assert span[0] == pytest.approx(width, abs=0.06) and span[1] == pytest.approx(height, abs=0.06)
    assert world.width_m >= span[0] + 2 * HOUSEEXPO_MARGIN_M - 1e-9
    assert world.metadata["room_num"] == rooms
    gt = ground_truth_grid(world, PARAMS.grid_resolution_m, PARAMS.lidar_height_m)
    assert gt.spec == world.raster.spec  # the raster is laid out on the default grid
    # The margin is solid all round; the free area is a little under the polygon's area.
    margin = round(HOUSEEXPO_MARGIN_M / 0.05) - 1
    assert not gt.free[:margin].any() and not gt.free[-margin:].any()
    assert not gt.free[:, :margin].any() and not gt.free[:, -margin:].any()
    x, y = verts[:, 0], verts[:, 1]
    polygon_area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert 0.75 * polygon_area < gt.free_area_m2() < polygon_area
    check_start(default_start(world, gt, PARAMS.robot_radius_m), gt, PARAMS.robot_radius_m)


# --- ROS maps: known answers on tiny files -----------------------------------------------------------


def _pgm_p5(path: Path, pixels: np.ndarray, maxval: int = 255, comment: bool = True) -> None:
    rows, cols = pixels.shape
    note = "# a comment\n" if comment else ""
    header = f"P5\n{note}{cols} {rows}\n{maxval}\n".encode()
    dtype = ">u2" if maxval > 255 else np.uint8
    path.write_bytes(header + pixels.astype(dtype).tobytes())


def _pgm_p2(path: Path, pixels: np.ndarray, maxval: int = 255) -> None:
    rows, cols = pixels.shape
    body = "\n".join(" ".join(str(v) for v in row) for row in pixels)
    path.write_text(f"P2\n# ascii\n{cols} {rows}\n{maxval}\n{body}\n")


def _ros_yaml(tmp_path: Path, image: str = "m.pgm", **fields) -> Path:
    data = {
        "image": image,
        "resolution": 0.1,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    data.update(fields)
    lines = [f"{k}: {json.dumps(v)}" for k, v in data.items() if v is not None]
    path = tmp_path / "m.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


# Grey levels: p = (255 - v) / 255 -> 0 (p 1.0) occupied, 100 (p 0.61) between, 180 (p 0.29) between,
# 210 (p 0.18) free, 254 free, 255 free.
GREYS = np.array([[0, 100, 180], [210, 254, 255]])


@pytest.mark.parametrize("writer", [_pgm_p5, _pgm_p2])
def test_trinary_thresholds_and_row_flip(tmp_path, writer):
    writer(tmp_path / "m.pgm", GREYS)
    world = load_ros_map(_ros_yaml(tmp_path))
    # Image row 0 is the top: it becomes raster row 1 (the larger y).
    expected_top = [Cell.OCCUPIED, Cell.UNKNOWN, Cell.UNKNOWN]
    expected_bottom = [Cell.FREE, Cell.FREE, Cell.FREE]
    np.testing.assert_array_equal(world.raster.cells, [expected_bottom, expected_top])
    assert world.bounds_xy_m == pytest.approx((0.0, 0.0, 0.3, 0.2))


def test_negate_inverts_the_grey_scale(tmp_path):
    _pgm_p5(tmp_path / "m.pgm", GREYS)
    world = load_ros_map(_ros_yaml(tmp_path, negate=1))
    # p = v / 255: 0 free, 100 (0.39) between, 180 (0.71) occupied, 210.. occupied.
    np.testing.assert_array_equal(
        world.raster.cells, [[Cell.OCCUPIED] * 3, [Cell.FREE, Cell.UNKNOWN, Cell.OCCUPIED]]
    )


def test_scale_mode_takes_graded_cells_as_occupied(tmp_path):
    _pgm_p5(tmp_path / "m.pgm", GREYS)
    world = load_ros_map(_ros_yaml(tmp_path, mode="scale"))
    np.testing.assert_array_equal(world.raster.cells, [[Cell.FREE] * 3, [Cell.OCCUPIED] * 3])


def test_thresholds_move_the_classes(tmp_path):
    _pgm_p5(tmp_path / "m.pgm", GREYS)
    # free below 0.3 makes 180 (p 0.294) free; occupied above 0.6 makes 100 (p 0.608) occupied.
    world = load_ros_map(_ros_yaml(tmp_path, occupied_thresh=0.6, free_thresh=0.3))
    np.testing.assert_array_equal(world.raster.cells[1], [Cell.OCCUPIED, Cell.OCCUPIED, Cell.FREE])


@pytest.mark.parametrize("maxval", [15, 1000])
def test_other_maxvals_scale_the_grey_levels(tmp_path, maxval):
    pixels = np.round(GREYS * maxval / 255).astype(int)
    (_pgm_p5 if maxval > 255 else _pgm_p2)(tmp_path / "m.pgm", pixels, maxval=maxval)
    world = load_ros_map(_ros_yaml(tmp_path))
    assert world.raster.cells[1, 0] == Cell.OCCUPIED and world.raster.cells[0, 2] == Cell.FREE


def test_png_images_are_averaged_like_map_server(tmp_path):
    from PIL import Image

    rgb = np.zeros((2, 3, 3), dtype=np.uint8)
    rgb[..., :] = GREYS[..., None]
    rgb[0, 0] = (255, 0, 0)  # mean 85: p 0.67, occupied
    Image.fromarray(rgb).save(tmp_path / "m.png")
    world = load_ros_map(_ros_yaml(tmp_path, image="m.png"))
    assert world.raster.cells[1, 0] == Cell.OCCUPIED and world.raster.cells[0, 0] == Cell.FREE


def test_origin_and_resolution_place_the_map(tmp_path):
    pixels = np.full((4, 5), 255)
    pixels[0, 4] = 0  # top-right pixel
    _pgm_p5(tmp_path / "m.pgm", pixels)
    world = load_ros_map(_ros_yaml(tmp_path, resolution=0.25, origin=[-1.0, 2.0, 0.0]))
    assert world.bounds_xy_m == pytest.approx((-1.0, 2.0, 0.25, 3.0))
    gt = ground_truth_grid(world, 0.05, 0.3)
    # The pixel spans x 0..0.25, y 2.75..3.0.
    for xy, solid in (((0.1, 2.9), True), ((-0.1, 2.9), False), ((0.1, 2.6), False)):
        r, c = gt.spec.world_to_cell(np.array(xy))
        assert gt.occupied[r, c] == solid, xy


def test_image_is_relative_to_the_yaml_folder(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    _pgm_p5(tmp_path / "maps" / "m.pgm", GREYS)
    path = _ros_yaml(tmp_path / "maps")
    assert path.parent.name == "maps"
    monkeypatch.chdir(tmp_path)
    assert load_world("maps/m.yaml").raster.spec.shape == (2, 3)


def test_one_pixel_walls_of_a_ros_map_do_not_leak(tmp_path):
    # Two rooms split by a one-pixel wall at 0.0368 m/px (like stage_hospital_section).
    pixels = np.full((30, 61), 255)
    pixels[[0, -1], :] = 0
    pixels[:, [0, -1, 30]] = 0
    _pgm_p5(tmp_path / "m.pgm", pixels)
    world = load_ros_map(_ros_yaml(tmp_path, resolution=0.0368))
    for res in (0.05, 0.1):
        gt = ground_truth_grid(world, res, 0.3)
        _, count = ndimage.label(gt.free, structure=np.ones((3, 3)))
        assert count == 2, res


def test_merge_rectangles_covers_exactly():
    rng = np.random.default_rng(3)
    for _ in range(50):
        mask = rng.random((rng.integers(1, 15), rng.integers(1, 15))) < 0.6
        cover = np.zeros(mask.shape, dtype=int)
        for r0, r1, c0, c1 in merge_rectangles(mask):
            cover[r0:r1, c0:c1] += 1
        np.testing.assert_array_equal(cover, mask.astype(int))
    full = merge_rectangles(np.ones((40, 30), dtype=bool))
    assert full == [(0, 40, 0, 30)]


ROS_BAD = [
    # (yaml overrides, image writer or None, file named, field, words)
    ({"image": None}, "yaml", "image", "missing"),
    ({"image": "nothere.pgm"}, "image", "image", "no such image file"),
    ({"mode": "raw"}, "yaml", "mode", "'raw' is not supported"),
    ({"mode": "fancy"}, "yaml", "mode", "trinary, scale or raw"),
    ({"occupied_thresh": 0.1, "free_thresh": 0.5}, "yaml", "free_thresh", "out of order"),
    ({"occupied_thresh": 1.5}, "yaml", "occupied_thresh", "[0, 1]"),
    ({"resolution": -0.05}, "yaml", "resolution", "positive"),
    ({"resolution": None}, "yaml", "resolution", "missing"),
    ({"origin": [0, 0]}, "yaml", "origin", "three numbers"),
    ({"origin": [0, 0, 0.5]}, "yaml", "origin", "yaw 0.5 rad is not supported"),
    ({"negate": 2}, "yaml", "negate", "0 or 1"),
    ({"mystery": 1}, "yaml", "mystery", "unknown key"),
]


@pytest.mark.parametrize(
    ("fields", "which", "field", "words"), ROS_BAD, ids=[c[2] + "-" + c[3][:12] for c in ROS_BAD]
)
def test_bad_ros_yaml_names_the_file_and_the_field(tmp_path, fields, which, field, words):
    _pgm_p5(tmp_path / "m.pgm", GREYS)
    path = _ros_yaml(tmp_path, **fields)
    with pytest.raises(WorldFileError) as info:
        load_world(str(path))
    err = info.value
    named = str(path) if which == "yaml" else str(tmp_path / fields["image"])
    assert (err.path, err.field) == (named, field)
    assert words in err.problem


@pytest.mark.parametrize(
    ("content", "field", "words"),
    [
        (b"P5\n3 2\n255\n" + bytes(5), "pixels", "needs 6 bytes, file has 5"),
        (b"P2\n3 2\n255\n0 0 0 0 0\n", "pixels", "needs 6 values, file has 5"),
        (b"P2\n3 2\n255\n0 0 0 0 0 x\n", "pixels", "whole numbers"),
        (b"P2\n3 2\n15\n0 0 0 0 0 16\n", "pixels", "exceeds maxval 15"),
        (b"P5\n3\n", "header", "expected height"),
        (b"P5\n3 2\n0\n" + bytes(6), "header", "maxval must be 1..65535"),
        (b"P6\n3 2\n255\n" + bytes(18), "header", "not a PGM image"),
        (b"P5\n0 2\n255\n", "header", "at least one pixel"),
    ],
    ids=[
        "truncated-p5",
        "truncated-p2",
        "p2-text",
        "over-maxval",
        "short-header",
        "maxval-0",
        "ppm",
        "empty",
    ],
)
def test_bad_pgm_names_the_image_and_the_problem(tmp_path, content, field, words):
    (tmp_path / "m.pgm").write_bytes(content)
    with pytest.raises(WorldFileError) as info:
        load_ros_map(_ros_yaml(tmp_path))
    assert (info.value.path, info.value.field) == (str(tmp_path / "m.pgm"), field)
    assert words in info.value.problem


# --- HouseExpo: known answers --------------------------------------------------------------------


# Two rooms, A (x 0..2) and B (x 2.1..4.1), y 0..3, split by a 0.1 m slit wall traced into the outline
# from the north wall down to y = 1.1, with a 0.2 m stub up from the south wall: the only way between
# them is the 0.9 m doorway at y 0.2..1.1.
SLIT_PLAN = np.array(
    [[0, 0], [2.0, 0], [2.0, 0.2], [2.1, 0.2], [2.1, 0], [4.1, 0], [4.1, 3], [2.1, 3], [2.1, 1.1],
     [2.0, 1.1], [2.0, 3], [0, 3]]
)  # fmt: skip


def _write_plan(tmp_path: Path, verts, **extra) -> Path:
    path = tmp_path / "plan.json"
    verts = np.asarray(verts, dtype=float).tolist()
    path.write_text(
        json.dumps(
            {"verts": verts, "id": "abc", "room_category": {"Room": [[-9, -9, 99, 99]]}, **extra}
        )
    )
    return path


@pytest.mark.parametrize("offset_m", [0.0, 0.013, 0.025, 0.04])
@pytest.mark.parametrize("angle_deg", [0.0, 30.0])
def test_slit_walls_stay_closed_except_at_openings(tmp_path, offset_m, angle_deg):
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    rot = np.array([[c, -s], [s, c]])
    world = load_houseexpo(_write_plan(tmp_path, SLIT_PLAN @ rot.T + offset_m))
    for res in (0.05, 0.1, 0.02):
        gt = ground_truth_grid(world, res, 0.3)
        rows, cols = np.indices(gt.spec.shape)
        centres = gt.spec.cell_to_world(np.stack([rows, cols], axis=-1))
        plan_xy = (centres - offset_m) @ rot  # back into the plan's own frame
        a = tuple(gt.spec.world_to_cell(np.array([1.0, 2.5]) @ rot.T + offset_m))
        b = tuple(gt.spec.world_to_cell(np.array([3.1, 2.5]) @ rot.T + offset_m))
        labels, _ = ndimage.label(gt.free, structure=np.ones((3, 3)))
        assert labels[a] == labels[b] != 0, f"the doorway is open at {res} m"
        # Block the doorway (and a cell around it): nothing else joins the rooms.
        doorway = (
            (plan_xy[..., 0] > 1.9)
            & (plan_xy[..., 0] < 2.2)
            & (plan_xy[..., 1] > 0.1)
            & (plan_xy[..., 1] < 1.2)
        )
        labels, _ = ndimage.label(gt.free & ~doorway, structure=np.ones((3, 3)))
        assert labels[a] != labels[b], f"leak through the slit at {res} m"


def test_houseexpo_ignores_room_boxes(tmp_path):
    world = load_houseexpo(_write_plan(tmp_path, [[0, 0], [3, 0], [3, 2], [0, 2]]))
    assert world.name == "abc" and world.width_m == pytest.approx(3 + 2 * HOUSEEXPO_MARGIN_M)
    assert world.raster.free_area_m2() == pytest.approx(
        6.0
    )  # edges on grid lines: every inside cell


HOUSEEXPO_BAD = [
    ("{", "", "not valid JSON"),
    ("[1, 2]", "", "must be a JSON object"),
    ('{"id": "x"}', "verts", "missing"),
    ('{"verts": 5}', "verts", "list of [x, y] points"),
    ('{"verts": [[0, 0], [1, 0, 2], [1, 1]]}', "verts[1]", "two numbers"),
    ('{"verts": [[0, 0], [1, 0]]}', "verts", "at least 3 distinct points"),
    ('{"verts": [[0, 0], [1, 1], [2, 2]]}', "verts", "enclose no area"),
    ('{"verts": [[0, 0], [1, 0], [1, true]]}', "verts[2]", "two numbers"),
    ('{"verts": [[0, 0], [1, 0], [1, 1]], "walls": []}', "walls", "unknown key"),
]


@pytest.mark.parametrize(
    ("text", "field", "words"), HOUSEEXPO_BAD, ids=[c[2][:16] for c in HOUSEEXPO_BAD]
)
def test_bad_houseexpo_names_the_file_and_the_field(tmp_path, text, field, words):
    path = tmp_path / "plan.json"
    path.write_text(text)
    with pytest.raises(WorldFileError) as info:
        load_world(str(path))
    assert (info.value.path, info.value.field) == (str(path), field)
    assert words in info.value.problem


# --- dispatch -------------------------------------------------------------------------------------


def test_dispatch_by_name_and_by_file(tmp_path):
    assert load_world("env_b").metadata["format"] == "yaml"
    _pgm_p5(tmp_path / "m.pgm", GREYS)
    assert load_world(str(_ros_yaml(tmp_path))).metadata["format"] == "ros_map"
    assert (
        load_world(str(_write_plan(tmp_path, [[0, 0], [1, 0], [1, 1]]))).metadata["format"]
        == "houseexpo"
    )
    yml = tmp_path / "w.yml"
    yml.write_text("size: [2, 2]\n")
    assert load_world(str(yml)).name == "w"


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda d: "no_such_world", "no such world or file; bundled worlds: env_a, env_b"),
        (lambda d: str(d / "missing.yaml"), "no such world or file"),
        (lambda d: str(d), "is a folder"),
        (
            lambda d: (d / "m.pgm").write_bytes(b"P5\n1 1\n255\n\0") and str(d / "m.pgm"),
            "give the ROS map YAML",
        ),
        (lambda d: (d / "w.txt").write_text("x") and str(d / "w.txt"), "unsupported format .txt"),
    ],
    ids=["unknown-name", "missing-file", "folder", "image", "suffix"],
)
def test_dispatch_errors(tmp_path, make, words):
    target = make(tmp_path)
    with pytest.raises(WorldFileError) as info:
        load_world(target)
    assert info.value.path == target and words in info.value.problem


# --- start poses -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "pose"),
    [
        ("1,2", Pose2D(1.0, 2.0, 0.0)),
        (" 1.5 , -2 , 90 ", Pose2D(1.5, -2.0, math.pi / 2)),
        ("0,0,-180", Pose2D(0.0, 0.0, -math.pi)),
    ],
)
def test_parse_start(text, pose):
    got = parse_start(text)
    assert (got.x_m, got.y_m) == (pose.x_m, pose.y_m) and got.theta_rad == pytest.approx(
        pose.theta_rad
    )


@pytest.mark.parametrize("text", ["1", "1,2,3,4", "a,b", "1,,2", "nan,1", "1,inf"])
def test_parse_start_rejects_malformed_text(text):
    with pytest.raises(StartPoseError, match="start"):
        parse_start(text)


def _raster_world(grid: OccupancyGrid) -> World:
    return World(name="r", source="test", bounds_xy_m=grid.spec.extent_xy_m(), raster=grid)


def test_default_start_prefers_the_largest_reachable_region(ascii_grid):
    # A 3x3-cell closet at the centre and a big room to the left: the closet is too small for the
    # robot at 0.1 m cells, so the start is in the big room, at its cell nearest the centre.
    text = "\n".join(["#" * 21] + ["#" + "." * 9 + "#" * 11] * 9 + ["#" * 21])
    grid = ascii_grid(text, resolution_m=0.1)
    world = _raster_world(grid)
    gt = ground_truth_grid(world, 0.1, 0.3)
    start = default_start(world, gt, 0.25)
    # Room interior x 0.1..1.0, y 0.1..1.0; clearance >= 0.4 m leaves only its centre cell (0.55, 0.55).
    assert (start.x_m, start.y_m, start.theta_rad) == pytest.approx((0.55, 0.55, 0.0))


def test_default_start_picks_the_bigger_component_over_the_nearer_one(ascii_grid):
    big = ["#" * 30] + ["#" + "." * 12 + "#" * 17] * 12 + ["#" * 30]
    for r in range(4, 10):  # a small 6x6 room right of the centre
        big[r] = big[r][:16] + "." * 6 + big[r][22:]
    grid = ascii_grid("\n".join(big), resolution_m=0.1)
    world = _raster_world(grid)
    start = default_start(world, ground_truth_grid(world, 0.1, 0.3), 0.2)
    assert start.x_m < 1.3  # in the 12x12 room, not the small one nearer the centre at x 1.6..2.2


def test_default_start_without_room_is_an_error(ascii_grid):
    grid = ascii_grid("#####\n#...#\n#####", resolution_m=0.05)
    world = _raster_world(grid)
    with pytest.raises(StartPoseError, match="no free cell"):
        default_start(world, ground_truth_grid(world, 0.05, 0.3), 0.25)


def test_check_start_reasons(ascii_grid):
    grid = ascii_grid(
        "\n".join(["#" * 20] + ["#" + "." * 18 + "#"] * 18 + ["#" * 20]), resolution_m=0.1
    )
    world = _raster_world(grid)
    gt = ground_truth_grid(world, 0.1, 0.3)
    assert check_start(Pose2D(1.0, 1.0), gt, 0.25) == Pose2D(1.0, 1.0)
    with pytest.raises(StartPoseError, match=r"start \(0\.050, 1\.000\) is on an occupied cell"):
        check_start(Pose2D(0.05, 1.0), gt, 0.25)
    with pytest.raises(
        StartPoseError, match=r"start \(0\.150, 1\.000\) has only 0\.05 m clearance"
    ):
        check_start(Pose2D(0.15, 1.0), gt, 0.25)
    with pytest.raises(StartPoseError, match="outside the map"):
        check_start(Pose2D(5.0, 1.0), gt, 0.25)
    np.testing.assert_allclose(clearance_m(gt)[10, :4], [0.0, 0.05, 0.15, 0.25])


def test_resolve_start_order():
    world = load_world("env_a")
    gt = ground_truth_grid(world, 0.05, 0.3)
    assert resolve_start(world, gt, 0.25) == world.start
    override = Pose2D(10.0, 10.0, 1.0)
    assert resolve_start(world, gt, 0.25, override) == override
    bare = World(name="b", source="", bounds_xy_m=world.bounds_xy_m, boxes=world.boxes)
    assert resolve_start(bare, gt, 0.25) == default_start(bare, gt, 0.25)
    with pytest.raises(StartPoseError):
        resolve_start(world, gt, 0.25, Pose2D(0.05, 0.05))


def test_clearance_counts_outside_the_grid_as_solid():
    gt = OccupancyGrid(GridSpec(0.1, 0.0, 0.0, 5, 5), np.zeros((5, 5), dtype=np.uint8))
    np.testing.assert_allclose(clearance_m(gt)[2], [0.05, 0.15, 0.25, 0.15, 0.05])
