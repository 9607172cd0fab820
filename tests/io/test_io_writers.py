"""Exports other tools open: ROS maps (PGM + YAML) and binary PLY clouds, written atomically."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
import trimesh
import yaml
from conftest import grid_from_ascii

from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.io.atomic import atomic_write_bytes, atomic_writer
from planner.io.ply import read_ply, write_ply
from planner.io.rosmap import write_ros_map
from planner.sim.ros_map import load_ros_map

MAP = """
#######?
#.....#?
#..?..##
#......#
########
"""


def test_ros_map_round_trips_through_the_map_server_loader(tmp_path):
    grid = grid_from_ascii(MAP, resolution_m=0.05)
    grid = OccupancyGrid(GridSpec(0.05, -1.25, 3.5, grid.spec.rows, grid.spec.cols), grid.cells)
    pgm, yml = write_ros_map(grid, tmp_path / "robot_map")
    assert (pgm.name, yml.name) == ("robot_map.pgm", "robot_map.yaml")
    loaded = load_ros_map(yml).raster
    assert loaded.spec == grid.spec
    assert np.array_equal(loaded.cells, grid.cells)


def test_pgm_and_yaml_are_what_map_saver_writes(tmp_path):
    grid = grid_from_ascii(MAP, resolution_m=0.1)
    pgm, yml = write_ros_map(grid, tmp_path / "m.yaml")  # a suffix is replaced
    raw = pgm.read_bytes()
    assert raw.startswith(b"P5\n")
    header_lines = raw.split(b"\n", 4)
    assert header_lines[2] == b"8 5" and header_lines[3] == b"255"
    pixels = np.frombuffer(header_lines[4], dtype=np.uint8).reshape(5, 8)
    # first image row = top line of the picture = largest y
    assert pixels[0].tolist() == [0] * 7 + [205]
    assert pixels[2].tolist() == [0, 254, 254, 205, 254, 254, 0, 0]
    assert set(np.unique(pixels).tolist()) == {0, 205, 254}
    meta = yaml.safe_load(yml.read_text())
    assert meta == {
        "image": "m.pgm",
        "mode": "trinary",
        "resolution": 0.1,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    # map_server's rule p = (255 - v) / 255 against these thresholds gives back the three classes
    p = (255 - pixels.astype(float)) / 255
    classes = np.where(p > 0.65, Cell.OCCUPIED, np.where(p < 0.196, Cell.FREE, Cell.UNKNOWN))
    assert np.array_equal(classes[::-1], grid.cells)


def test_ply_round_trip_and_opens_in_trimesh(tmp_path):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(500, 3)).astype(np.float32)
    cols = rng.integers(0, 256, size=(500, 3)).astype(np.uint8)
    path = write_ply(tmp_path / "cloud.ply", pts, cols)
    assert (
        path.stat().st_size == len(path.read_bytes())
        and path.read_bytes().count(b"end_header\n") == 1
    )
    body = path.read_bytes().split(b"end_header\n", 1)[1]
    assert len(body) == 500 * 15
    back_pts, back_cols = read_ply(path)
    assert np.array_equal(back_pts, pts) and np.array_equal(back_cols, cols)
    cloud = trimesh.load(path)
    assert isinstance(cloud, trimesh.PointCloud)
    assert np.allclose(cloud.vertices, pts)
    assert np.array_equal(np.asarray(cloud.colors)[:, :3], cols)
    # an empty cloud is a valid file too
    empty = write_ply(tmp_path / "empty.ply", np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint8))
    p0, c0 = read_ply(empty)
    assert p0.shape == (0, 3) and c0.shape == (0, 3)


def test_ply_rejects_bad_input_before_touching_the_file(tmp_path):
    target = tmp_path / "cloud.ply"
    with pytest.raises(ValueError, match="uint8"):
        write_ply(target, np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        write_ply(target, np.full((1, 3), np.inf), np.zeros((1, 3), dtype=np.uint8))
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\nend_header\n")
    with pytest.raises(ValueError, match="binary_little_endian"):
        read_ply(tmp_path / "bad.ply")


def test_an_error_mid_write_leaves_the_old_file_and_no_partial_file(tmp_path):
    target = tmp_path / "map.pgm"
    target.write_bytes(b"old contents")

    def chunks():
        yield b"new first half"
        raise RuntimeError("disk went away")

    with pytest.raises(RuntimeError, match="disk went away"):
        atomic_write_bytes(target, chunks())
    assert target.read_bytes() == b"old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.pgm"]
    # a new file never appears half written either
    with pytest.raises(KeyError), atomic_writer(tmp_path / "new.ply") as f:
        f.write(b"partial")
        raise KeyError("boom")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.pgm"]


def test_atomic_files_get_ordinary_permissions(tmp_path):
    umask = os.umask(0o022)
    try:
        path = atomic_write_bytes(tmp_path / "x.bin", b"abc")
    finally:
        os.umask(umask)
    assert path.read_bytes() == b"abc"
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
