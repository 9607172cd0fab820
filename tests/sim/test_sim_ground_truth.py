"""Ground truth: boxes cut at the scan height, conservative raster resampling, polygon masks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.sim.ground_truth import (
    close_diagonal_gaps,
    footprint_corners_xy,
    ground_truth_grid,
    polygon_interior_mask,
    polygon_overlap_mask,
    resample_solid_conservative,
)
from planner.sim.world import Box, World


def _world(boxes=(), raster=None, bounds=(0.0, 0.0, 1.0, 1.0)) -> World:
    return World(name="t", source="test", bounds_xy_m=bounds, boxes=tuple(boxes), raster=raster)


def _box(cx, cy, sx, sy, base=0.0, h=1.0, yaw=0.0, kind="wall") -> Box:
    return Box(center_xy_m=(cx, cy), size_xyz_m=(sx, sy, h), base_z_m=base, yaw_rad=yaw, kind=kind)


def _point_in_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of (N, 2) points against an (M, 2) polygon (a slow, obvious reference)."""
    inside = np.zeros(len(xy), dtype=bool)
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        crosses = (y0 > xy[:, 1]) != (y1 > xy[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = x0 + (xy[:, 1] - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (xy[:, 0] < x_at)
    return inside


def _distance_to_outline(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(N,) distance from each point to the nearest edge of the polygon."""
    a = poly[None, :, :]
    ab = np.roll(poly, -1, axis=0)[None, :, :] - a
    t = np.clip(
        np.einsum("nek,nek->ne", xy[:, None, :] - a, np.broadcast_to(ab, (len(xy), *ab.shape[1:])))
        / np.einsum("ek,ek->e", ab[0], ab[0]),
        0,
        1,
    )
    nearest = a + t[..., None] * ab
    return (
        np.min(np.linalg.norm(xy[:, None, :] - nearest, axis=2), axis=1) if len(xy) else np.zeros(0)
    )


def test_axis_aligned_box_marks_exactly_the_cells_it_covers():
    # 0.1 m cells; box x 0.2..0.5, y 0.1..0.3: edges on cell boundaries must not mark neighbours.
    gt = ground_truth_grid(_world([_box(0.35, 0.2, 0.3, 0.2)]), 0.1, 0.3)
    expected = np.zeros((10, 10), dtype=bool)
    expected[1:3, 2:5] = True
    np.testing.assert_array_equal(gt.occupied, expected)
    assert set(np.unique(gt.cells)) <= {Cell.FREE, Cell.OCCUPIED}


def test_a_box_smaller_than_a_cell_still_marks_it():
    gt = ground_truth_grid(_world([_box(0.53, 0.47, 0.01, 0.01)]), 0.1, 0.3)
    assert gt.occupied.sum() == 1 and gt.occupied[4, 5]


def test_yaw_of_90_degrees_swaps_the_footprint():
    gt = ground_truth_grid(_world([_box(0.5, 0.5, 0.6, 0.2, yaw=math.pi / 2)]), 0.1, 0.3)
    rows, cols = np.nonzero(gt.occupied)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (2, 7, 4, 5)


@pytest.mark.parametrize(
    ("base", "height", "scan", "hit"),
    [
        (0.0, 0.75, 0.3, True),
        (0.72, 0.03, 0.3, False),
        (0.1, 0.2, 0.3, True),
        (0.3, 0.5, 0.3, True),
        (0.31, 0.5, 0.3, False),
    ],
)
def test_only_boxes_whose_height_range_contains_the_scan_plane_count(base, height, scan, hit):
    gt = ground_truth_grid(_world([_box(0.5, 0.5, 0.2, 0.2, base=base, h=height)]), 0.1, scan)
    assert bool(gt.occupied.any()) is hit


@settings(max_examples=40, deadline=None)
@given(
    cx=st.floats(0.3, 0.7),
    cy=st.floats(0.3, 0.7),
    sx=st.floats(0.02, 0.4),
    sy=st.floats(0.02, 0.4),
    yaw=st.floats(-math.pi, math.pi),
)
def test_rotated_box_cover_is_conservative_and_tight(cx, cy, sx, sy, yaw):
    box = _box(cx, cy, sx, sy, yaw=yaw)
    gt = ground_truth_grid(_world([box]), 0.05, 0.3)
    corners = footprint_corners_xy(box)
    # Conservative: every cell containing a point of the footprint is occupied (dense samples).
    u, v = np.meshgrid(np.linspace(-0.499, 0.499, 41), np.linspace(-0.499, 0.499, 41))
    c, s = math.cos(yaw), math.sin(yaw)
    px = cx + c * u.ravel() * sx - s * v.ravel() * sy
    py = cy + s * u.ravel() * sx + c * v.ravel() * sy
    rc = gt.spec.world_to_cell(np.stack([px, py], axis=1))
    assert gt.occupied[rc[:, 0], rc[:, 1]].all()
    # Tight: an occupied cell's centre lies within half a cell diagonal of the footprint.
    rows, cols = np.nonzero(gt.occupied)
    centres = gt.spec.cell_to_world(np.stack([rows, cols], axis=1))
    local = (centres - [cx, cy]) @ np.array([[c, -s], [s, c]])
    excess = np.maximum(np.abs(local) - [sx / 2, sy / 2], 0.0)
    assert np.all(np.hypot(excess[:, 0], excess[:, 1]) <= 0.05 * math.sqrt(2) / 2 + 1e-9)
    assert corners.shape == (4, 2)


def test_raster_with_the_same_spec_is_taken_as_is_and_unknown_is_solid(ascii_grid):
    raster = ascii_grid("##??\n#..#\n#..#\n####", resolution_m=0.1)
    gt = ground_truth_grid(_world(raster=raster, bounds=raster.spec.extent_xy_m()), 0.1, 0.3)
    assert gt.spec == raster.spec
    np.testing.assert_array_equal(gt.free, raster.free)
    assert not gt.unknown.any()


def test_resampling_to_finer_cells_keeps_each_pixel(ascii_grid):
    raster = ascii_grid("#.\n.#", resolution_m=0.1)
    spec = GridSpec(0.05, 0.0, 0.0, 4, 4)
    solid = resample_solid_conservative(raster, spec)
    np.testing.assert_array_equal(solid, np.kron(raster.occupied, np.ones((2, 2), dtype=bool)))


def test_resampling_to_coarser_cells_keeps_a_single_solid_pixel():
    cells = np.full((9, 9), Cell.FREE, dtype=np.uint8)
    cells[4, 7] = Cell.OCCUPIED
    raster = OccupancyGrid(GridSpec(0.0368, 0.0, 0.0, 9, 9), cells)  # 0.3312 m square
    solid = resample_solid_conservative(raster, GridSpec(0.1, 0.0, 0.0, 4, 4))
    # Pixel (4, 7) spans x 0.2576..0.2944, y 0.1472..0.184: inside target cell (1, 2). Target row 3
    # and column 3 reach past the raster's edge, where nothing is known to be free.
    expected = np.zeros((4, 4), dtype=bool)
    expected[1, 2] = True
    expected[3, :] = True
    expected[:, 3] = True
    np.testing.assert_array_equal(solid, expected)


def test_one_pixel_wall_never_leaks_at_any_resolution():
    # A one-pixel wall (a diagonal staircase) at 0.0368 m/px splits a free square in two.
    n = 60
    cells = np.full((n, n), Cell.FREE, dtype=np.uint8)
    cells[np.arange(n), np.arange(n)] = Cell.OCCUPIED  # 8-connected diagonal
    raster = OccupancyGrid(GridSpec(0.0368, 0.0, 0.0, n, n), cells)
    world = _world(raster=raster, bounds=raster.spec.extent_xy_m())
    for res in (0.0368, 0.02, 0.05, 0.1):
        gt = ground_truth_grid(world, res, 0.3)
        labels, _ = ndimage.label(gt.free, structure=np.ones((3, 3)))
        below = gt.spec.world_to_cell(np.array([1.5, 0.3]))
        above = gt.spec.world_to_cell(np.array([0.3, 1.5]))
        assert gt.free[tuple(below)] and gt.free[tuple(above)]
        assert labels[tuple(below)] != labels[tuple(above)], f"leak at {res} m"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.booleans(), min_size=36, max_size=36))
def test_closing_diagonal_gaps_leaves_no_corner_only_contact(bits):
    solid = np.array(bits, dtype=bool).reshape(6, 6)
    before = solid.copy()
    close_diagonal_gaps(solid)
    assert (solid | before).sum() == solid.sum()  # only adds
    a, b, c, d = solid[:-1, :-1], solid[:-1, 1:], solid[1:, :-1], solid[1:, 1:]
    assert not np.any(a & d & ~b & ~c) and not np.any(b & c & ~a & ~d)


def test_polygon_masks_on_a_known_square():
    spec = GridSpec(0.1, 0.0, 0.0, 10, 10)
    square = np.array([[0.2, 0.2], [0.5, 0.2], [0.5, 0.5], [0.2, 0.5]])
    interior = polygon_interior_mask(spec, square)
    overlap = polygon_overlap_mask(spec, square)
    expected = np.zeros((10, 10), dtype=bool)
    expected[2:5, 2:5] = True
    np.testing.assert_array_equal(interior, expected)  # edges on grid lines cut no cell
    np.testing.assert_array_equal(overlap, expected)
    shifted = square + 0.05
    inner = polygon_interior_mask(spec, shifted)
    outer = polygon_overlap_mask(spec, shifted)
    assert inner.sum() == 4 and outer.sum() == 16  # 2x2 wholly inside, 4x4 touched


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.05, 0.95), st.floats(0.05, 0.95)), min_size=3, max_size=8, unique=True
    )
)
def test_polygon_masks_agree_with_point_in_polygon(points):
    # Sort by angle about the centroid so the polygon is simple.
    pts = np.array(points)
    ang = np.arctan2(pts[:, 1] - pts[:, 1].mean(), pts[:, 0] - pts[:, 0].mean())
    poly = pts[np.argsort(ang)]
    x, y = poly[:, 0], poly[:, 1]
    assume(
        0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) > 1e-3
    )  # a real polygon
    spec = GridSpec(0.05, 0.0, 0.0, 20, 20)
    interior = polygon_interior_mask(spec, poly)
    overlap = polygon_overlap_mask(spec, poly)
    assert not np.any(interior & ~overlap)
    # A cell wholly inside has its centre and (nudged a hair inwards) all its corners inside.
    rows, cols = np.nonzero(interior)
    for dr, dc in ((0, 0), (0, 1), (1, 0), (1, 1), (0.5, 0.5)):
        xy = np.stack([(cols + dc) * 0.05, (rows + dr) * 0.05], axis=1)
        assert np.all(_point_in_polygon(xy + 1e-7 * (0.5 - np.array([dc, dr])), poly))
    # Every cell containing a sample point of the polygon is in the overlap mask.
    g = (np.arange(200) + 0.5) / 200
    sx, sy = np.meshgrid(g, g)
    samples = np.stack([sx.ravel(), sy.ravel()], axis=1)
    inside = samples[_point_in_polygon(samples, poly)]
    rc = spec.world_to_cell(inside)
    assert overlap[rc[:, 0], rc[:, 1]].all()
    # Tight: an overlap cell's centre is inside the polygon or within half a cell diagonal of its outline.
    rows, cols = np.nonzero(overlap)
    centres = spec.cell_to_world(np.stack([rows, cols], axis=1))
    outside = ~_point_in_polygon(centres, poly)
    dist = _distance_to_outline(centres[outside], poly)
    assert np.all(dist <= 0.05 * math.sqrt(2) / 2 + 1e-9)


def test_bad_arguments_are_rejected():
    with pytest.raises(ValueError, match="resolution_m"):
        ground_truth_grid(_world(), 0.0, 0.3)
    with pytest.raises(ValueError, match="scan_height_m"):
        ground_truth_grid(_world(), 0.05, -1.0)
    with pytest.raises(ValueError, match="polygon_xy_m"):
        polygon_interior_mask(GridSpec(0.1, 0, 0, 2, 2), np.zeros((2, 2)))
