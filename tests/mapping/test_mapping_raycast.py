"""The exact grid traversal shared by the LIDAR and the mapper."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.grid import GridSpec
from planner.mapping.raycast import entry_distance_m, to_cell_units, traverse_grid


def _ray_cells(trav, b):
    sl = slice(trav.offsets[b], trav.offsets[b + 1])
    return list(zip(trav.rows[sl].tolist(), trav.cols[sl].tolist(), strict=True))


def _segment_interval_in_cell(p0, d, t0, t1, row, col, interior=False):
    """Parameter interval [lo, hi] of the segment p0 + t d, t in [t0, t1], inside the closed cell
    (``interior``: a segment running along one of the cell's edges does not count as inside)."""
    lo, hi = t0, t1
    for axis, lo_edge in ((0, col), (1, row)):
        if d[axis] == 0:
            inside = (
                lo_edge < p0[axis] < lo_edge + 1 if interior else lo_edge <= p0[axis] <= lo_edge + 1
            )
            if not inside:
                return 1.0, 0.0
            continue
        with np.errstate(over="ignore"):
            ta = (lo_edge - p0[axis]) / d[axis]
            tb = (lo_edge + 1 - p0[axis]) / d[axis]
        lo, hi = max(lo, min(ta, tb)), min(hi, max(ta, tb))
    return lo, hi


def test_horizontal_ray_known_cells():
    spec = GridSpec(1.0, 0.0, 0.0, 5, 8)
    trav = traverse_grid(spec, np.array([1.5, 2.5]), np.array([[1.0, 0.0]]), np.array([3.0]))
    assert _ray_cells(trav, 0) == [(2, 1), (2, 2), (2, 3), (2, 4)]
    assert trav.end_inside.tolist() == [True]


def test_negative_direction_and_zero_length():
    spec = GridSpec(0.5, -1.0, -1.0, 6, 6)
    dirs = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])
    # origin (0.1, 0.1) m is cell (2, 2)
    trav = traverse_grid(spec, np.array([0.1, 0.1]), dirs, np.array([1.0, 0.6, 0.0]))
    assert _ray_cells(trav, 0) == [(2, 2), (2, 1), (2, 0)]
    assert _ray_cells(trav, 1) == [(2, 2), (1, 2)]
    assert _ray_cells(trav, 2) == [(2, 2)]


def test_ray_exactly_through_corners_stays_4_connected():
    spec = GridSpec(1.0, 0.0, 0.0, 10, 10)
    s = math.sqrt(0.5)
    trav = traverse_grid(
        spec, np.array([0.5, 0.5]), np.array([[s, s]]), np.array([4 * math.sqrt(2)])
    )
    cells = _ray_cells(trav, 0)
    assert cells[0] == (0, 0) and cells[-1] == (4, 4)
    steps = np.abs(np.diff(np.array(cells), axis=0)).sum(axis=1)
    assert np.all(steps == 1)
    # each diagonal cell and one side cell per corner: 5 diagonal cells + 4 side cells
    assert len(cells) == 9


def test_ray_clipped_by_grid_edge_and_entering_from_outside():
    spec = GridSpec(1.0, 0.0, 0.0, 3, 4)
    dirs = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    # ray 0 from inside leaves through the east edge; ray 1 starts west of the grid and enters;
    # ray 2 runs north above... it starts outside and never meets the grid.
    trav = traverse_grid(spec, np.array([-2.0, 1.5]), dirs[:2], np.array([10.0, 3.0]))
    assert _ray_cells(trav, 0) == [(1, 0), (1, 1), (1, 2), (1, 3)]
    assert _ray_cells(trav, 1) == [(1, 0)]
    assert trav.end_inside.tolist() == [False, True]
    miss = traverse_grid(spec, np.array([5.0, 0.5]), dirs[2:], np.array([10.0]))
    assert miss.cells.size == 0 and miss.offsets.tolist() == [0, 0]


def test_starts_skip_the_beginning():
    spec = GridSpec(1.0, 0.0, 0.0, 1, 10)
    trav = traverse_grid(
        spec, np.array([0.5, 0.5]), np.array([[1.0, 0.0]]), np.array([6.0]), np.array([3.2])
    )
    assert _ray_cells(trav, 0) == [(0, 3), (0, 4), (0, 5), (0, 6)]


def test_bad_inputs_raise():
    spec = GridSpec(1.0, 0.0, 0.0, 3, 3)
    with pytest.raises(ValueError, match="lengths_m"):
        traverse_grid(spec, np.array([0.5, 0.5]), np.array([[1.0, 0.0]]), np.array([-1.0]))
    with pytest.raises(ValueError, match="directions_xy"):
        traverse_grid(spec, np.array([0.5, 0.5]), np.array([1.0, 0.0]), np.array([1.0]))
    with pytest.raises(ValueError, match="origin_xy_m"):
        traverse_grid(spec, np.array([np.nan, 0.5]), np.array([[1.0, 0.0]]), np.array([1.0]))


@settings(max_examples=150, deadline=None)
@given(
    rows=st.integers(1, 12),
    cols=st.integers(1, 12),
    res=st.sampled_from([0.05, 0.25, 1.0]),
    ox=st.floats(-3.0, 15.0),
    oy=st.floats(-3.0, 15.0),
    snap=st.booleans(),
    angles=st.lists(st.floats(-math.pi, math.pi), min_size=1, max_size=12),
    lengths=st.lists(st.floats(0.0, 20.0), min_size=12, max_size=12),
)
def test_traversal_is_exact_and_4_connected(rows, cols, res, ox, oy, snap, angles, lengths):
    spec = GridSpec(res, 0.0, 0.0, rows, cols)
    if snap:  # cell centres and corners make rays pass exactly through grid corners
        ox, oy = round(ox * 2) / 2, round(oy * 2) / 2
    origin = np.array([ox, oy]) * res
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    lens = np.array(lengths[: len(angles)]) * res
    trav = traverse_grid(spec, origin, dirs, lens)
    p0 = to_cell_units(spec, origin)
    for b in range(len(angles)):
        cells = _ray_cells(trav, b)
        d, t1 = dirs[b], lens[b] / res
        if cells:
            arr = np.array(cells)
            assert np.all(
                (arr[:, 0] >= 0) & (arr[:, 0] < rows) & (arr[:, 1] >= 0) & (arr[:, 1] < cols)
            )
            # 4-connected, no cell twice in a row
            assert np.all(np.abs(np.diff(arr, axis=0)).sum(axis=1) == 1)
            assert len(set(cells)) == len(cells)
        # every listed cell touches the segment; every cell the segment really passes through is listed
        listed = set(cells)
        for r in range(rows):
            for c in range(cols):
                lo, hi = _segment_interval_in_cell(p0, d, 0.0, t1, r, c, interior=True)
                if hi - lo > 1e-7:
                    assert (r, c) in listed, (r, c, cells)
                if (r, c) in listed:
                    lo, hi = _segment_interval_in_cell(p0, d, 0.0, t1, r, c)
                    assert hi - lo >= -1e-7, (r, c)
        end = p0 + t1 * d
        inside_end = (0 <= end[0] <= cols) and (0 <= end[1] <= rows)
        margin = min(end[0], cols - end[0], end[1], rows - end[1])
        if abs(margin) > 1e-6:
            assert bool(trav.end_inside[b]) == (inside_end and bool(cells)), (b, end)


def test_entry_distance_matches_geometry():
    spec = GridSpec(0.1, 0.0, 0.0, 10, 10)
    origin = np.array([0.05, 0.05])
    dirs = np.array([[1.0, 0.0], [math.sqrt(0.5), math.sqrt(0.5)], [0.0, 1.0]])
    t = entry_distance_m(spec, origin, dirs, np.array([0, 3, 0]), np.array([4, 3, 0]))
    assert t == pytest.approx([0.35, math.sqrt(2) * 0.25, 0.0])


def test_nearly_axis_parallel_rays_are_handled_without_warnings():
    spec = GridSpec(1.0, 0.0, 0.0, 4, 4)
    dirs = np.array([[1.0, 1e-310], [1e-310, 1.0], [-1.0, -1e-300]])
    trav = traverse_grid(spec, np.array([2.0, 2.0]), dirs, np.array([5.0, 5.0, 5.0]))
    assert _ray_cells(trav, 0) == [(2, 2), (2, 3)]
    assert _ray_cells(trav, 1) == [(2, 2), (3, 2)]
    assert _ray_cells(trav, 2) == [(1, 1), (1, 0)]
