"""The YAML world format, the bundled worlds env_a / env_b, and the coloured scene mesh."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy import ndimage

from planner.errors import WorldFileError
from planner.params import Params
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.loaders import WORLDS_DIR, bundled_worlds, check_start, clearance_m, load_world
from planner.sim.scene import build_scene, export_mesh
from planner.sim.world_file import KNEEHOLE_WIDTH_M, load_world_file

PARAMS = Params()

BASE = """
name: tiny
size: [6, 4]
walls:
  - {from: [0.1, 0.1], to: [5.9, 0.1], thickness_m: 0.2}
  - {from: [5.9, 0.1], to: [5.9, 3.9], thickness_m: 0.2}
  - {from: [5.9, 3.9], to: [0.1, 3.9], thickness_m: 0.2}
  - {from: [0.1, 3.9], to: [0.1, 0.1], thickness_m: 0.2}
  - {from: [3, 0.2], to: [3, 3.8]}
doorways:
  - {center: [3, 2], width_m: 1.0}
furniture:
  - {name: desk1, kind: desk, center: [1.0, 3.43], size: [1.4, 0.7], height_m: 0.75}
  - {name: books, kind: shelf, center: [5.6, 2.0], size: [0.9, 0.35], height_m: 1.85, yaw_deg: -90,
     levels_m: [0.1, 0.45, 0.8]}
  - {name: cab, kind: cabinet, center: [4.5, 0.5], size: [0.8, 0.45], height_m: 1.0, yaw_deg: 180}
objects:
  - {kind: phone, on: desk1, position: [0.8, 3.4]}
  - {kind: book, on: books, level: 1, position: [5.6, 2.1], size: [0.04, 0.2, 0.26], color: "#2846a0"}
  - {kind: cup, on: cab, position: [4.5, 0.5]}
  - {kind: box, z_m: 0, position: [2.0, 1.0], size: [0.2, 0.2, 0.2]}
start: {x_m: 1.5, y_m: 1.5, theta_deg: 90}
"""


def _write(tmp_path: Path, text: str, name: str = "w.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _boxes(world, prefix):
    return [b for b in world.boxes if b.name.startswith(prefix)]


# --- the format: known answers ---------------------------------------------------------------------


def test_tiny_world_loads_with_every_part(tmp_path):
    world = load_world_file(_write(tmp_path, BASE))
    assert world.name == "tiny" and world.bounds_xy_m == (0.0, 0.0, 6.0, 4.0)
    assert world.start is not None and world.start.theta_rad == pytest.approx(math.pi / 2)
    # The middle wall (index 4) is cut by the doorway into two pieces and a lintel.
    pieces = sorted(_boxes(world, "wall4."), key=lambda b: b.center_xy_m[1])
    assert len(pieces) == 2
    assert pieces[0].size_xyz_m[0] == pytest.approx(1.5 - 0.2 + 0.075)  # y 0.125 .. 1.5
    assert pieces[1].size_xyz_m[0] == pytest.approx(3.875 - 2.5)  # y 2.5 .. 3.875
    (lintel,) = _boxes(world, "wall4/lintel")
    assert lintel.base_z_m == pytest.approx(2.1) and lintel.top_z_m == pytest.approx(2.5)
    assert lintel.size_xyz_m[0] == pytest.approx(1.0)
    # Objects stand on what they are on.
    objects = {b.name: b for b in world.boxes if b.kind == "object"}
    assert objects["phone0"].base_z_m == pytest.approx(0.75)
    assert objects["book1"].base_z_m == pytest.approx(0.45) and objects["book1"].color_rgb == (
        40,
        70,
        160,
    )
    assert objects["cup2"].base_z_m == pytest.approx(1.0)
    assert objects["box3"].base_z_m == 0.0
    assert objects["book1"].yaw_rad == pytest.approx(-math.pi / 2)  # the shelf's yaw by default


def test_ground_truth_of_the_tiny_world_at_the_lidar_height(tmp_path):
    world = load_world_file(_write(tmp_path, BASE))
    gt = ground_truth_grid(world, 0.05, PARAMS.lidar_height_m)

    def occ(x, y):
        r, c = gt.spec.world_to_cell(np.array([x, y]))
        return bool(gt.occupied[r, c])

    assert occ(3.0, 1.0) and occ(3.0, 3.0)  # the middle wall
    assert not occ(3.0, 2.0)  # its doorway
    assert not occ(3.0, 1.56) and not occ(3.0, 2.44)  # the full 1 m gap
    # Pedestal desk: pedestals and the modesty panel are cut, the kneehole in front of it is free.
    assert occ(0.5, 3.43) and occ(1.5, 3.43)
    assert occ(1.0, 3.77)  # the panel at the back of the kneehole
    assert not occ(1.0, 3.3)  # in the kneehole
    # Bookcase: side panels and back at 0.3 m (no board spans that height), open front between them.
    assert occ(5.6, 1.56) and occ(5.6, 2.44) and occ(5.77, 2.0)
    assert not occ(5.5, 2.0)
    assert occ(4.5, 0.5)  # cabinet block
    assert not occ(2.0, 1.0)  # a 0.2 m box on the floor stays under the scan plane
    assert not occ(1.5, 1.5)


def test_desk_top_shows_only_at_its_height(tmp_path):
    world = load_world_file(_write(tmp_path, BASE))
    at_top = ground_truth_grid(world, 0.05, 0.74)
    r, c = at_top.spec.world_to_cell(np.array([1.0, 3.3]))
    assert at_top.occupied[r, c]  # the slab covers the kneehole
    above = ground_truth_grid(world, 0.05, 0.8)
    r, c = above.spec.world_to_cell(np.array([0.5, 3.43]))
    assert not above.occupied[r, c]


def test_kneehole_is_narrower_than_the_robot():
    assert KNEEHOLE_WIDTH_M < 2 * PARAMS.robot_radius_m


@pytest.mark.parametrize("style", ["legs", "block"])
def test_other_desk_styles_and_tables(tmp_path, style):
    text = BASE.replace("height_m: 0.75}", f"height_m: 0.75, style: {style}}}")
    text = text.replace(
        "objects:",
        "  - {name: t, kind: table, center: [1.5, 0.8], size: [1.0, 0.6], height_m: 0.7}\nobjects:",
    )
    world = load_world_file(_write(tmp_path, text))
    desk = _boxes(world, "desk1/")
    assert len(desk) == (6 if style == "legs" else 1)
    assert len(_boxes(world, "t/")) == 5  # top and four legs
    gt = ground_truth_grid(world, 0.05, 0.3)
    r, c = gt.spec.world_to_cell(np.array([1.5, 0.8]))
    assert not gt.occupied[r, c]  # under the table, between its legs
    r, c = gt.spec.world_to_cell(np.array([1.0, 3.43]))
    assert gt.occupied[r, c] == (style == "block")


def test_rotated_furniture_keeps_its_parts_together(tmp_path):
    text = BASE.replace(
        "center: [4.5, 0.5], size: [0.8, 0.45], height_m: 1.0, yaw_deg: 180",
        "center: [4.3, 1.2], size: [0.8, 0.45], height_m: 1.0, yaw_deg: 30",
    )
    text = text.replace(
        "{kind: cup, on: cab, position: [4.5, 0.5]}", "{kind: cup, on: cab, position: [4.3, 1.2]}"
    )
    world = load_world_file(_write(tmp_path, text))
    (block,) = _boxes(world, "cab/")
    assert block.yaw_rad == pytest.approx(math.radians(30))
    gt = ground_truth_grid(world, 0.05, 0.3)
    corner = np.array([4.3, 1.2]) + 0.39 * np.array(
        [math.cos(math.radians(30)), math.sin(math.radians(30))]
    )
    r, c = gt.spec.world_to_cell(corner)
    assert gt.occupied[r, c]


def test_default_shelf_levels(tmp_path):
    text = BASE.replace("yaw_deg: -90,\n     levels_m: [0.1, 0.45, 0.8]}", "yaw_deg: -90}")
    text = text.replace("level: 1,", "level: 4,")
    world = load_world_file(_write(tmp_path, text))
    boards = sorted(b.top_z_m for b in _boxes(world, "books/board"))
    np.testing.assert_allclose(boards, [0.10, 0.45, 0.80, 1.15, 1.50])


def test_readme_example_loads(tmp_path):
    readme = (WORLDS_DIR / "README.md").read_text()
    block = re.search(r"## The format\s+```yaml\n(.*?)```", readme, re.S)
    assert block is not None
    world = load_world_file(_write(tmp_path, block.group(1), "my_office.yaml"))
    assert world.name == "my_office" and world.width_m == 8 and world.height_m == 6
    assert sum(b.kind == "object" for b in world.boxes) == 4
    gt = ground_truth_grid(world, 0.05, 0.3)
    check_start(world.start, gt, PARAMS.robot_radius_m)


# --- the format: every bad input names the file and the field --------------------------------------

BAD_CASES = [
    # (replace this, with this, field, words in the problem)
    ("name: tiny", "name: tiny\ncolour: red", "colour", "unknown key"),
    ("size: [6, 4]", "size: [6, 4]\nbounds: [0, 0, 6, 4]", "size", "exactly one of"),
    (
        "size: [6, 4]",
        "size: [-6, 4]",
        "size",
        "two positive numbers [width, height] in metres, got [-6, 4]",
    ),
    ("size: [6, 4]", "size: six", "size", "got 'six'"),
    (
        "{name: desk1, kind: desk, center: [1.0, 3.43], size: [1.4, 0.7]",
        "{name: desk1, kind: desk, center: [1.0, 3.43], size: [-1, 2]",
        "furniture[0].size",
        "must be two positive numbers [length, depth] in metres, got [-1, 2]",
    ),
    (
        "kind: desk,",
        "kind: sofa,",
        "furniture[0].kind",
        "must be one of desk, shelf, cabinet, table, got 'sofa'",
    ),
    ("height_m: 0.75}", "height_m: -0.75}", "furniture[0].height_m", "positive"),
    ("height_m: 0.75}", "height_m: 0.75, legs: 4}", "furniture[0].legs", "unknown key"),
    (
        "height_m: 0.75}",
        "height_m: 0.75, style: fancy}",
        "furniture[0].style",
        "pedestal, legs, block",
    ),
    (
        "height_m: 0.75}",
        "height_m: 0.75, levels_m: [0.3]}",
        "furniture[0].levels_m",
        "only shelves",
    ),
    ("center: [1.0, 3.43]", "center: [1.0, 3.8]", "furniture[0]", "outside the world bounds"),
    (
        "size: [1.4, 0.7], height_m: 0.75",
        "size: [0.7, 0.7], height_m: 0.75",
        "furniture[0].size",
        "pedestal desk needs a length",
    ),
    (
        "levels_m: [0.1, 0.45, 0.8]",
        "levels_m: [0.1, 0.8, 0.45]",
        "furniture[1].levels_m[2]",
        "rise",
    ),
    (
        "levels_m: [0.1, 0.45, 0.8]",
        "levels_m: [0.1, 0.45, 1.84]",
        "furniture[1].levels_m[2]",
        "below the top board",
    ),
    ("levels_m: [0.1, 0.45, 0.8]", "levels_m: 3", "furniture[1].levels_m", "list of board heights"),
    ("{name: cab,", "{name: desk1,", "furniture[2].name", "used twice"),
    ('color: "#2846a0"', "color: [300, 0, 0]", "objects[1].color", "0-255"),
    ("on: desk1,", "on: desk9,", "objects[0].on", "'desk9' is not a furniture name"),
    (
        "{kind: phone, on: desk1, position: [0.8, 3.4]}",
        "{kind: phone, on: desk1, position: [2.5, 3.4]}",
        "objects[0].position",
        "wholly on the top of 'desk1'",
    ),
    (
        "{kind: phone, on: desk1,",
        "{kind: phone, on: desk1, level: 0,",
        "objects[0].level",
        "only shelves have levels",
    ),
    ("level: 1,", "level: 3,", "objects[1].level", "board index 0..2"),
    (
        "size: [0.04, 0.2, 0.26]",
        "size: [0.04, 0.2, 0.4]",
        "objects[1].size",
        "does not fit under the board above",
    ),
    ("{kind: box, z_m: 0,", "{kind: box,", "objects[3].on", "exactly one of on"),
    ("{kind: box, z_m: 0,", "{kind: box, z_m: 0, on: cab,", "objects[3].on", "exactly one of on"),
    ("{kind: cup,", "{kind: mug,", "objects[2].kind", "book, phone, cup, box"),
    (
        "{center: [3, 2], width_m: 1.0}",
        "{center: [2, 2], width_m: 1.0}",
        "doorways[0].center",
        "lies on no wall",
    ),
    (
        "{center: [3, 2], width_m: 1.0}",
        "{center: [3, 2], width_m: 0}",
        "doorways[0].width_m",
        "positive",
    ),
    (
        "{from: [3, 0.2], to: [3, 3.8]}",
        "{from: [3, 0.2], to: [3, 0.2]}",
        "walls[4].to",
        "must differ",
    ),
    (
        "{from: [3, 0.2], to: [3, 3.8]}",
        "{from: [3, 0.2], to: [3, 4.5]}",
        "walls[4]",
        "outside the world bounds",
    ),
    (
        "{from: [3, 0.2], to: [3, 3.8]}",
        "{from: [3, 0.2], to: [3]}",
        "walls[4].to",
        "two numbers [x, y]",
    ),
    ("{from: [3, 0.2], to: [3, 3.8]}", "{from: [3, 0.2]}", "walls[4].to", "missing"),
    (
        "start: {x_m: 1.5, y_m: 1.5, theta_deg: 90}",
        "start: {x_m: 7.5, y_m: 1.5}",
        "start",
        "outside the world bounds",
    ),
    (
        "start: {x_m: 1.5, y_m: 1.5, theta_deg: 90}",
        "start: {x_m: 1.5, y_m: 1.5, theta: 90}",
        "start.theta",
        "unknown key",
    ),
    (
        "start: {x_m: 1.5, y_m: 1.5, theta_deg: 90}",
        "start: {x_m: 1.5, y_m: true}",
        "start.y_m",
        "must be a number, got True",
    ),
    (
        "walls:",
        "defaults: {wall_thickness_m: -0.1}\nwalls:",
        "defaults.wall_thickness_m",
        "positive",
    ),
]


@pytest.mark.parametrize(("old", "new", "field", "words"), BAD_CASES, ids=[c[2] for c in BAD_CASES])
def test_bad_world_files_name_the_file_and_the_field(tmp_path, old, new, field, words):
    assert old in BASE
    path = _write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(WorldFileError) as info:
        load_world_file(path)
    err = info.value
    assert err.path == str(path)
    assert err.field == field
    assert words in err.problem
    assert str(err).startswith(f"{path}: {field}: ")


def test_not_yaml_or_not_a_mapping(tmp_path):
    with pytest.raises(WorldFileError, match=r"not valid YAML at line 2"):
        load_world_file(_write(tmp_path, "name: x\nsize: [1, 2]]\n"))
    with pytest.raises(WorldFileError, match="must be a YAML mapping"):
        load_world_file(_write(tmp_path, "- 1\n- 2\n"))


# --- the bundled worlds ----------------------------------------------------------------------------


@pytest.fixture(scope="module", params=["env_a", "env_b"])
def bundled(request):
    world = load_world(request.param)
    gt = ground_truth_grid(world, PARAMS.grid_resolution_m, PARAMS.lidar_height_m)
    return world, gt


def test_bundled_worlds_are_listed():
    assert {"env_a", "env_b"} <= set(bundled_worlds())


def test_bundled_world_sizes_follow_the_paper(bundled):
    world, gt = bundled
    expected = {"env_a": (20.0, 20.0), "env_b": (10.0, 20.0)}[world.name]
    assert (world.width_m, world.height_m) == expected
    assert gt.spec.shape == (round(expected[1] / 0.05), round(expected[0] / 0.05))


def test_bundled_start_is_in_a_corridor_with_room(bundled):
    world, gt = bundled
    assert world.start is not None
    check_start(world.start, gt, PARAMS.robot_radius_m)
    x, y = world.start.x_m, world.start.y_m
    in_corridor = {"env_a": 9 < y < 11 or 9 < x < 11, "env_b": 4 < x < 6}[world.name]
    assert in_corridor


def test_bundled_doorways_are_wide_enough(bundled):
    world, _ = bundled
    assert len(world.doorways) >= 7
    assert all(d.width_m >= 0.9 for d in world.doorways)


def test_every_room_is_reachable_and_has_free_floor(bundled):
    world, gt = bundled
    # Where the robot's centre may be: free cells with clearance of its radius.
    reach = clearance_m(gt) >= PARAMS.robot_radius_m
    labels, _ = ndimage.label(reach, structure=np.ones((3, 3)))
    r, c = gt.spec.world_to_cell(np.array([world.start.x_m, world.start.y_m]))
    reachable = labels == labels[r, c]
    assert reachable.sum() / reach.sum() > 0.99  # no room (or corridor) is cut off
    assert gt.free_area_m2() / (world.width_m * world.height_m) > 0.75
    # Room centres are open floor (a 1 m clearance), reachable from the start.
    rooms = {
        "env_a": [
            (2.25, 4.5),
            (6.75, 4.5),
            (4.5, 15.5),
            (15.5, 17.75),
            (15.5, 13.25),
            (13.25, 4.5),
            (17.75, 4.5),
        ],
        "env_b": [(2, 2.5), (2, 7.5), (2, 12.5), (2, 17.5), (8, 3.25), (8, 10), (8, 16.75)],
    }[world.name]
    clear = clearance_m(gt)
    for x, y in rooms:
        r, c = gt.spec.world_to_cell(np.array([x, y]))
        assert reachable[r, c] and clear[r, c] > 1.0, (x, y)


def test_objects_stand_along_the_walls_where_they_can_be_seen(bundled):
    world, gt = bundled
    objects = [b for b in world.boxes if b.kind == "object"]
    assert len(objects) > {"env_a": 600, "env_b": 400}[world.name]
    assert {b.name.rstrip("0123456789") for b in objects} == {"book", "phone", "cup", "box"}
    walls = [b for b in world.boxes if b.kind == "wall"]
    wall_gt = ground_truth_grid(
        type(world)(name="walls", source="", bounds_xy_m=world.bounds_xy_m, boxes=tuple(walls)),
        0.05,
        0.3,
    )
    dist_to_wall_m = ndimage.distance_transform_edt(~wall_gt.occupied) * 0.05
    rc = gt.spec.world_to_cell(np.array([b.center_xy_m for b in objects]))
    # Inside the informative band: within 1 m of a wall (furniture stands against the walls) ...
    assert np.all(dist_to_wall_m[rc[:, 0], rc[:, 1]] <= PARAMS.informative_distance_m)
    # ... and a free cell the robot can stand on is within 1.5 m of each of them.
    stand = clearance_m(gt) >= PARAMS.robot_radius_m
    dist_to_stand_m = ndimage.distance_transform_edt(~stand) * 0.05
    assert np.all(dist_to_stand_m[rc[:, 0], rc[:, 1]] <= 1.5)


# --- the scene mesh --------------------------------------------------------------------------------


def test_scene_faces_follow_the_boxes(tmp_path):
    world = load_world_file(_write(tmp_path, BASE))
    scene = build_scene(world)
    mesh = scene.mesh
    n = len(world.boxes) + 1
    assert mesh.faces.shape == (12 * n, 3) and mesh.vertices.shape == (8 * n, 3)
    assert scene.informative_faces.shape == (12 * n,) and scene.face_box.shape == (12 * n,)
    assert (
        mesh.visual.face_colors.shape == (12 * n, 4) and mesh.visual.face_colors.dtype == np.uint8
    )
    # Outward normals: each face's normal points away from its box's centre.
    centres = mesh.vertices.reshape(n, 8, 3).mean(axis=1)
    tri_centres = mesh.triangles.mean(axis=1)
    outward = np.einsum("ij,ij->i", mesh.face_normals, tri_centres - np.repeat(centres, 12, axis=0))
    assert np.all(outward > 0)
    # Each box is a closed box of its own volume.
    volumes = [
        trimesh.Trimesh(
            mesh.vertices[8 * i : 8 * i + 8], mesh.faces[12 * i : 12 * i + 12] - 8 * i
        ).volume
        for i in range(n - 1)
    ]
    np.testing.assert_allclose(volumes, [np.prod(b.size_xyz_m) for b in world.boxes], rtol=1e-9)
    # Colours are the boxes' colours; the floor is last and under z = 0.
    for i, box in enumerate(world.boxes):
        assert tuple(mesh.visual.face_colors[12 * i, :3]) == box.color_rgb
    assert np.all(scene.face_box[-12:] == -1)
    assert mesh.vertices[-8:, 2].max() == pytest.approx(0.0)


def test_informative_faces_are_object_faces_and_support_tops(tmp_path):
    world = load_world_file(_write(tmp_path, BASE))
    scene = build_scene(world)
    normals = scene.mesh.face_normals
    for i, box in enumerate(world.boxes):
        flags = scene.informative_faces[12 * i : 12 * i + 12]
        up = normals[12 * i : 12 * i + 12, 2] > 0.99
        part = box.name.rsplit("/", 1)[-1]
        if box.kind == "object":
            assert flags.all()
        elif box.kind in ("desk", "shelf") and (part == "top" or part.startswith("board")):
            np.testing.assert_array_equal(flags, up)
        else:
            assert not flags.any(), box.name
    # The desk top and three boards plus the bookcase top, and every object face.
    n_objects = sum(b.kind == "object" for b in world.boxes)
    assert scene.informative_faces.sum() == 2 * (1 + 3 + 1) + 12 * n_objects


@pytest.mark.parametrize("suffix", [".ply", ".glb"])
def test_export_mesh_keeps_geometry_and_colours(tmp_path, suffix):
    world = load_world_file(_write(tmp_path, BASE))
    scene = build_scene(world)
    out = export_mesh(scene, tmp_path / f"scene{suffix}")
    data = out.read_bytes()
    if suffix == ".ply":
        assert data.startswith(b"ply\nformat binary_little_endian")
    else:
        assert data[:4] == b"glTF"
    loaded = trimesh.load(out, force="mesh", process=False)
    assert len(loaded.faces) == len(scene.mesh.faces)
    np.testing.assert_allclose(loaded.bounds, scene.mesh.bounds, atol=1e-5)
    colours = loaded.visual.face_colors if suffix == ".ply" else loaded.visual.vertex_colors
    wanted = (
        scene.mesh.visual.face_colors
        if suffix == ".ply"
        else np.repeat(scene.mesh.visual.face_colors[::12], 8, axis=0)
    )
    assert {tuple(c) for c in colours[:, :3]} == {tuple(c) for c in wanted[:, :3]}


def test_export_mesh_rejects_other_suffixes(tmp_path):
    scene = build_scene(load_world_file(_write(tmp_path, BASE)))
    with pytest.raises(ValueError, match=r"\.ply or \.glb"):
        export_mesh(scene, tmp_path / "scene.obj")
