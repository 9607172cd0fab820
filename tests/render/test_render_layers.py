"""The layer renderer on hand-made snapshots: known pixels, orientation (row = +y), colours, files."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.mapping.cloud_integrator import CloudView
from planner.mission.snapshot import EMPTY_XY, Layers, Metrics, Snapshot, frozen
from planner.params import Params
from planner.render import layers as L
from planner.sim.world import Pose2D

MAP = """
#########
#..?....#
#.......#
#.......#
#########
"""


def make_snapshot(grid: OccupancyGrid, pose: Pose2D | None = None, **layer_overrides) -> Snapshot:
    """A snapshot of ``grid`` with empty layers except those given."""
    shape = grid.spec.shape
    base = {
        "informative": np.zeros(shape, bool),
        "observed": np.zeros(shape, bool),
        "skeleton": np.zeros(shape, bool),
        "junctions_xy_m": EMPTY_XY,
        "aux_candidates_xy_m": EMPTY_XY,
        "coverage_count": np.zeros(shape, np.uint16),
        "viewpoints_xy_m": EMPTY_XY,
        "visited_viewpoints_xy_m": EMPTY_XY,
        "frontier_clusters_xy_m": (),
        "exploration_target_xy_m": None,
        "route_xy_m": EMPTY_XY,
        "route_kinds": (),
        "path_xy_m": EMPTY_XY,
        "lidar_endpoints_xy_m": EMPTY_XY,
    }
    base.update(layer_overrides)
    for key, value in base.items():
        if isinstance(value, np.ndarray):
            base[key] = frozen(value)
    pose = pose or Pose2D(0.0, 0.0, 0.0)
    return Snapshot(
        world_name="test",
        strategy="integrated",
        seed=0,
        step=0,
        event="reset",
        status="running",
        status_reason="",
        pose=pose,
        trail_xy_m=frozen(np.array([[pose.x_m, pose.y_m]])),
        grid=grid,
        layers=Layers(**base),
        metrics=Metrics(0.0, 0.0, 0, grid.free_area_m2(), 0.0, CloudView.empty(), 0, 0.0),
        cloud=CloudView.empty(),
        history=(),
        timeline=(),
        params=Params(),
    )


@pytest.fixture
def grid(ascii_grid) -> OccupancyGrid:
    # 1 m cells make metric positions easy to read: cell (r, c) has its centre at (c + 0.5, r + 0.5).
    return ascii_grid(MAP, resolution_m=1.0)


def centre(r: int, c: int) -> np.ndarray:
    return np.array([[c + 0.5, r + 0.5]])


def near(pixel: np.ndarray, rgba: tuple[int, ...], tol: int = 40) -> bool:
    """An anti-aliased pixel close to a colour and nearly opaque."""
    return bool(np.abs(pixel[:3].astype(int) - rgba[:3]).max() <= tol and pixel[3] >= 200)


def test_occupancy_colours_each_class_distinctly(grid):
    img = L.render_layer(make_snapshot(grid), "occupancy", px_per_cell=1)
    assert img.shape == (5, 9, 4) and img.dtype == np.uint8
    assert tuple(img[1, 1]) == L.FREE_RGBA
    assert tuple(img[0, 0]) == L.OCCUPIED_RGBA
    # '?' is on the second text line, i.e. row 3 of 0-4 (rows count from the bottom, +y).
    assert tuple(img[3, 3]) == L.UNKNOWN_RGBA
    assert len({L.FREE_RGBA, L.OCCUPIED_RGBA, L.UNKNOWN_RGBA}) == 3


def test_row_grows_with_y_and_png_is_north_up(grid):
    snap = make_snapshot(grid)
    img = L.render_layer(snap, "occupancy", px_per_cell=2)
    # the unknown cell (row 3, col 3) becomes the 2x2 block at rows 6-7, cols 6-7
    assert (img[6:8, 6:8] == L.UNKNOWN_RGBA).all()
    assert (img[2:4, 6:8] == L.FREE_RGBA).all()
    png = cv2.imdecode(np.frombuffer(L.encode_png(img), np.uint8), cv2.IMREAD_UNCHANGED)
    rgba = cv2.cvtColor(png, cv2.COLOR_BGRA2RGBA)
    # north up: the '?' sits on the file's second cell row from the top (pixel rows 2-3)
    assert (rgba[2:4, 6:8] == L.UNKNOWN_RGBA).all()
    assert (rgba[::-1] == img).all()


def test_upscale_repeats_cells_exactly():
    a = np.arange(6, dtype=np.uint8).reshape(2, 3)
    up = L.upscale(a, 3)
    assert up.shape == (6, 9)
    assert (up == np.repeat(np.repeat(a, 3, 0), 3, 1)).all()
    with pytest.raises(ValueError, match="px_per_cell"):
        L.upscale(a, 0)


def test_default_scale_targets_about_a_kilopixel():
    assert L.default_px_per_cell(GridSpec(0.05, 0, 0, 400, 200)) == 3
    assert L.default_px_per_cell(GridSpec(0.05, 0, 0, 4000, 200)) == 1


def test_mask_layers_colour_only_their_cells(grid):
    informative = np.zeros(grid.spec.shape, bool)
    informative[1, 1] = True
    observed = np.zeros(grid.spec.shape, bool)
    observed[3, 7] = True
    snap = make_snapshot(grid, informative=informative, observed=observed)
    inf = L.render_layer(snap, "informative", 1)
    assert tuple(inf[1, 1]) == L.INFORMATIVE_RGBA
    assert inf[..., 3].sum() == L.INFORMATIVE_RGBA[3]
    obs = L.render_layer(snap, "observed", 1)
    assert tuple(obs[3, 7]) == L.OBSERVED_RGBA and obs[1, 1, 3] == 0


def test_markers_land_on_their_cell(grid):
    snap = make_snapshot(
        grid,
        viewpoints_xy_m=centre(1, 2),
        visited_viewpoints_xy_m=centre(3, 6),
    )
    k = 40
    img = L.render_layer(snap, "viewpoints", k)
    assert tuple(img[1 * k + k // 2, 2 * k + k // 2]) == L.VIEWPOINT_RGBA
    assert tuple(img[3 * k + k // 2, 6 * k + k // 2]) == L.VISITED_RGBA
    # far from both markers nothing is drawn
    assert img[1 * k + k // 2, 7 * k + k // 2, 3] == 0


def test_robot_is_red_at_its_pose_with_trail(grid):
    pose = Pose2D(6.5, 1.5, np.pi / 2)
    snap = replace(
        make_snapshot(grid, pose=pose),
        trail_xy_m=frozen(np.array([[1.5, 1.5], [6.5, 1.5]])),
    )
    k = 40  # 0.25 m robot radius = 10 px
    img = L.render_layer(snap, "robot", k)
    row, col = int(1.5 * k), int(6.5 * k)
    # south of the centre is robot red; the heading (+y) line is white and points north (row up)
    assert tuple(img[row - 6, col]) == L.ROBOT_RGBA
    assert tuple(img[row + 6, col][:3]) == (255, 255, 255)
    assert near(img[row - 1, 3 * k + 20], L.TRAIL_RGBA)


def test_route_draws_numbered_targets_from_the_robot(grid):
    snap = make_snapshot(
        grid,
        pose=Pose2D(1.5, 1.5),
        route_xy_m=np.vstack([centre(1, 4), centre(3, 7)]),
        route_kinds=("observation", "exploration"),
    )
    k = 40  # ring radius 0.2 m = 8 px, line 0.06 m = 2 px
    img = L.render_layer(snap, "route", k)
    # the green leg from the robot to target 1 runs along y = 1.5 m
    assert near(img[int(1.5 * k), 3 * k], L.ROUTE_RGBA)
    # each target gets a ring in its kind's colour: sample its rim 0.2 m west of the centre
    assert near(img[int(1.5 * k), int(4.5 * k) - 8], L.VIEWPOINT_RGBA)
    assert near(img[int(3.5 * k), int(7.5 * k) - 8], L.EXPLORATION_RGBA)
    # the number is drawn above-right (north-east) of its target, in the kind's colour
    label = img[int(1.5 * k) + 8 : int(2.5 * k) + 8, int(4.5 * k) + 8 : int(5.5 * k)]
    assert (np.abs(label[..., :3].astype(int) - L.VIEWPOINT_RGBA[:3]).max(-1) < 10).sum() > 20
    south = img[int(0.5 * k) : int(1.5 * k) - 10, int(4.5 * k) + 8 : int(5.5 * k)]
    assert south[..., 3].max() == 0


def test_skeleton_and_junctions(grid):
    skeleton = np.zeros(grid.spec.shape, bool)
    skeleton[2, 1:8] = True
    snap = make_snapshot(grid, skeleton=skeleton, junctions_xy_m=centre(2, 4))
    k = 40
    img = L.render_layer(snap, "skeleton", k)
    assert tuple(img[2 * k + 1, 1 * k + 1]) == L.SKELETON_RGBA
    assert img[1 * k + 5, 1 * k + 5, 3] == 0
    # the junction is an open green circle of 0.2 m (8 px) around the cell centre
    r, c = int(2.5 * k), int(4.5 * k)
    assert near(img[r, c + 8], L.JUNCTION_RGBA) and near(img[r + 8, c], L.JUNCTION_RGBA)
    assert tuple(img[r, c]) == L.SKELETON_RGBA


def test_coverage_heat_map_orders_counts_and_marks_holes(grid):
    informative = np.zeros(grid.spec.shape, bool)
    informative[1, 1:4] = True
    count = np.zeros(grid.spec.shape, np.uint16)
    count[1, 1], count[1, 2] = 1, 5
    count[3, 5] = 7  # not informative: ignored
    snap = make_snapshot(grid, informative=informative, coverage_count=count)
    img = L.render_layer(snap, "coverage", 1)
    low, high = img[1, 1], img[1, 2]
    # viridis: low counts are dark blue-purple, the maximum is bright yellow
    assert low[2] > low[1] and high[0] > 200 and high[1] > 200
    assert tuple(img[1, 3]) == L.UNCOVERED_RGBA
    assert img[3, 5, 3] == 0


def test_frontier_clusters_get_distinct_colours(grid):
    snap = make_snapshot(
        grid,
        frontier_clusters_xy_m=(np.vstack([centre(1, 1), centre(1, 2)]), centre(3, 7)),
        exploration_target_xy_m=np.array([7.5, 3.5]),
    )
    img = L.render_layer(snap, "frontiers", 1)
    assert tuple(img[1, 1]) == tuple(img[1, 2]) == L.FRONTIER_RGBA[0]
    assert tuple(img[3, 7])[:3] != L.FRONTIER_RGBA[0][:3]


def test_over_is_porter_duff():
    bottom = np.array([[[0, 0, 255, 255]]], np.uint8)
    opaque = np.array([[[255, 0, 0, 255]]], np.uint8)
    clear = np.zeros((1, 1, 4), np.uint8)
    half = np.array([[[255, 0, 0, 128]]], np.uint8)
    assert (L.over(bottom, opaque) == opaque).all()
    assert (L.over(bottom, clear) == bottom).all()
    mixed = L.over(bottom, half)[0, 0]
    assert mixed[3] == 255 and abs(int(mixed[0]) - 128) <= 1 and abs(int(mixed[2]) - 127) <= 1


def test_bad_input_is_named(grid):
    snap = make_snapshot(grid)
    with pytest.raises(ValueError, match="unknown layer 'nope'"):
        L.render_layer(snap, "nope")
    wrong = make_snapshot(grid, informative=np.zeros((2, 2), bool))
    with pytest.raises(ValueError, match="layer informative has shape"):
        L.render_layer(wrong, "informative", 1)
    with pytest.raises(ValueError, match="viewpoints_xy_m"):
        L.render_layer(make_snapshot(grid, viewpoints_xy_m=np.zeros((3, 3))), "viewpoints", 1)


def test_every_layer_renders_on_an_empty_snapshot(grid):
    snap = make_snapshot(grid)
    for name in L.LAYER_NAMES:
        img = L.render_layer(snap, name, 3)
        assert img.shape == (15, 27, 4) and img.dtype == np.uint8, name
    assert L.render_composite(snap, px_per_cell=3).shape == (15, 27, 4)


def test_write_figures_writes_decodable_north_up_pngs(grid, tmp_path):
    informative = np.zeros(grid.spec.shape, bool)
    informative[3, 1] = True
    snap = make_snapshot(grid, informative=informative, viewpoints_xy_m=centre(1, 4))
    written = L.write_figures(snap, tmp_path, px_per_cell=4)
    assert set(written) == set(L.FIGURES)
    for path in written.values():
        assert path.exists() and path.stat().st_size > 0
    fig4 = cv2.cvtColor(
        cv2.imread(str(written["fig04_informative_region"]), cv2.IMREAD_UNCHANGED),
        cv2.COLOR_BGRA2RGBA,
    )
    assert fig4.shape == (20, 36, 4)
    # informative row 3 is the file's pixel rows 4-7 (north up); green over black free space
    px = fig4[5, 5]
    assert px[1] > px[0] and px[1] > px[2]
    assert tuple(fig4[13, 5]) == L.FREE_RGBA


@settings(max_examples=40, deadline=None)
@given(
    cells=arrays(
        np.uint8,
        st.tuples(st.integers(1, 12), st.integers(1, 12)),
        elements=st.sampled_from([0, 1, 2]),
    ),
    k=st.integers(1, 4),
)
def test_occupancy_image_is_a_pure_per_cell_lookup(cells, k):
    img = L.occupancy_rgba(cells, k)
    assert img.shape == (cells.shape[0] * k, cells.shape[1] * k, 4)
    colour = np.array([L.FREE_RGBA, L.OCCUPIED_RGBA, L.UNKNOWN_RGBA], np.uint8)
    assert [Cell.FREE, Cell.OCCUPIED, Cell.UNKNOWN] == [0, 1, 2]
    blocks = img.reshape(cells.shape[0], k, cells.shape[1], k, 4)
    assert (blocks == colour[cells][:, None, :, None, :]).all()
