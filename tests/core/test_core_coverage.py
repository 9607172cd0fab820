"""Coverage of a viewpoint (Sec. II-C-2): known answers on tiny grids, exactness against the reference."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.bench.coverage import procedural_office_grid
from planner.core.coverage import CoverageModel, SensorModel, _segment_meets_square
from planner.core.coverage_reference import reference_covered, supercover_offsets
from planner.core.informative import informative_region
from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.params import Params

RES_M = 0.1  # tiny grids use 0.1 m cells: the paper's 0.5 m minimum range is 5 cells


def sensor(
    min_range_m: float = 0.5,
    max_range_m: float = 8.0,
    pans: int = 7,
    hfov_deg: float = 57.0,
    max_incidence_deg: float = 80.0,
    pan_offset_rad: float = 0.0,
) -> SensorModel:
    return SensorModel(
        min_range_m,
        max_range_m,
        pans,
        math.radians(hfov_deg),
        math.radians(max_incidence_deg),
        pan_offset_rad,
    )


def room(rows: int, cols: int) -> np.ndarray:
    """(rows, cols) uint8 cells: free inside a one-cell occupied wall."""
    cells = np.full((rows, cols), Cell.OCCUPIED, dtype=np.uint8)
    cells[1:-1, 1:-1] = Cell.FREE
    return cells


def grid_of(cells: np.ndarray, resolution_m: float = RES_M) -> OccupancyGrid:
    return OccupancyGrid(GridSpec(resolution_m, 0.0, 0.0, *cells.shape), cells)


def centre_xy(grid: OccupancyGrid, row: int, col: int) -> np.ndarray:
    return grid.spec.cell_to_world(np.array([row, col]))


def as_cells(grid: OccupancyGrid, flat: np.ndarray) -> set[tuple[int, int]]:
    return {(int(i) // grid.spec.cols, int(i) % grid.spec.cols) for i in flat}


def model_and_covered(grid, region, sens, row, col):
    fast = CoverageModel(grid, region, sens).covered(centre_xy(grid, row, col))
    ref = reference_covered(grid, region, sens, centre_xy(grid, row, col))
    np.testing.assert_array_equal(fast, ref)
    return fast


# --- known answers on tiny grids ---------------------------------------------------------------------


def test_viewpoint_behind_a_wall_covers_nothing_on_the_other_side():
    cells = room(21, 41)
    cells[:, 20] = Cell.OCCUPIED  # a one-cell wall, no door: two rooms
    grid = grid_of(cells)
    region = informative_region(grid, 0.5)
    right = np.zeros(grid.spec.shape, dtype=bool)
    right[:, 21:] = True
    from_left = model_and_covered(grid, region, sensor(), 10, 10)
    from_right = model_and_covered(grid, region, sensor(), 10, 30)
    assert from_left.size > 0 and not (right.ravel()[from_left]).any()
    # The same cells are seen from their own side: the wall, not the sensor, hid them.
    assert right.ravel()[from_right].sum() > 100


def test_no_ray_slips_between_diagonally_touching_wall_cells(ascii_grid):
    # A one-cell diagonal wall (8-connected); the 45 degree rays through its corners must not pass.
    text = textwrap.dedent(
        """
        ##############
        #............#
        #...........##
        #..........#.#
        #.........#..#
        #........#...#
        #.......#....#
        #......#.....#
        #.....#......#
        #....#.......#
        #...#........#
        #..#.........#
        #.#..........#
        ##############
        """
    )
    grid = ascii_grid(text, resolution_m=RES_M)
    region = informative_region(grid, 0.3)
    # Wall cells are (row, col) = (k - 1, k). From a viewpoint with row + col even, the 45 deg ray
    # towards the north-west passes exactly through the corners where two wall cells touch.
    for row, col in [(3, 8), (6, 10), (2, 6), (1, 9)]:
        assert grid.free[row, col] and row - col < -1
        covered = model_and_covered(grid, region, sensor(min_range_m=0.0), row, col)
        seen = as_cells(grid, covered)
        assert seen and all(r - c < 0 for r, c in seen), (
            f"viewpoint {(row, col)} sees across the wall"
        )


def test_grazing_angle_is_refused_and_head_on_is_covered():
    cells = room(22, 62)  # 6 m x 2 m of free space; south wall is row 0
    grid = grid_of(cells)
    region = informative_region(grid, 0.3)
    row_next_to_wall = 1
    sens = sensor()
    grazing = as_cells(grid, model_and_covered(grid, region, sens, 3, 5))
    head_on = as_cells(grid, model_and_covered(grid, region, sens, 15, 40))
    # From (3, 5) the cell (1, 40) is 35 cells along and 2 cells across: 86.7 deg incidence.
    assert (row_next_to_wall, 40) not in grazing
    assert (row_next_to_wall, 40) in head_on
    # Along the wall, exactly the cells at <= 80 deg incidence and in range are covered.
    cos80 = math.cos(math.radians(80))
    expected = set()
    for col in range(1, 61):
        dx, dy = col - 5, row_next_to_wall - 3
        d = math.hypot(dx, dy)
        if 0.5 <= RES_M * d <= 8.0 and -dy / d >= cos80 + 1e-9:
            expected.add((row_next_to_wall, col))
    got = {(r, c) for r, c in grazing if r == row_next_to_wall}
    assert got == expected
    assert max(c for _, c in got) == 16  # atan(11 / 2) = 79.7 deg; 12 / 2 gives 80.5 deg


def test_min_and_max_range_are_respected():
    cells = room(43, 43)
    grid = grid_of(cells)
    region = informative_region(grid, 3.0)  # every free cell of the room is informative
    assert region.mask[1:-1, 1:-1].all()
    covered = as_cells(
        grid, model_and_covered(grid, region, sensor(min_range_m=0.5, max_range_m=1.5), 21, 21)
    )
    expected = {
        (r, c)
        for r in range(1, 42)
        for c in range(1, 42)
        if 25 <= (r - 21) ** 2 + (c - 21) ** 2 <= 225
    }
    assert covered == expected
    assert all(math.hypot(r - 21, c - 21) * RES_M >= 0.5 for r, c in covered)


def test_one_pan_covers_only_its_wedge():
    grid = grid_of(room(43, 43))
    region = informative_region(grid, 3.0)
    half = math.radians(57) / 2
    for offset in (0.0, math.pi / 2):
        sens = sensor(pans=1, hfov_deg=57, max_range_m=1.9, pan_offset_rad=offset)
        covered = as_cells(grid, model_and_covered(grid, region, sens, 21, 21))
        assert covered
        for r, c in covered:
            bearing = math.atan2(r - 21, c - 21)
            assert abs(math.remainder(bearing - offset, 2 * math.pi)) <= half + 1e-12
        # Every in-range cell well inside the wedge is covered, none well outside.
        for r in range(1, 42):
            for c in range(1, 42):
                d = math.hypot(r - 21, c - 21)
                if not 5 <= d <= 19:
                    continue
                off_axis = abs(math.remainder(math.atan2(r - 21, c - 21) - offset, 2 * math.pi))
                if off_axis < half - 0.01:
                    assert (r, c) in covered
                elif off_axis > half + 0.01:
                    assert (r, c) not in covered


def test_seven_pans_of_57_degrees_see_the_full_circle():
    grid = grid_of(room(43, 43))
    region = informative_region(grid, 3.0)
    full = model_and_covered(grid, region, sensor(max_range_m=1.5), 21, 21)
    wide = model_and_covered(grid, region, sensor(max_range_m=1.5, pans=1, hfov_deg=360), 21, 21)
    np.testing.assert_array_equal(full, wide)


def test_unknown_cells_block_the_line_of_sight():
    cells = room(21, 41)
    cells[5:16, 20] = Cell.UNKNOWN  # a patch of unknown between viewpoint and the east wall
    grid = grid_of(cells)
    region = informative_region(grid, 0.5)
    covered = as_cells(grid, model_and_covered(grid, region, sensor(), 10, 10))
    # East-wall band cells straight behind the patch are hidden...
    assert not {(r, 39) for r in range(8, 13)} & covered
    # ...and visible once the patch is known free.
    cells[5:16, 20] = Cell.FREE
    grid_free = grid_of(cells)
    region_free = informative_region(grid_free, 0.5)
    covered_free = as_cells(grid_free, model_and_covered(grid_free, region_free, sensor(), 10, 10))
    assert {(r, 39) for r in range(8, 13)} <= covered_free


def test_viewpoint_off_free_space_covers_nothing():
    cells = room(21, 21)
    cells[10, 10] = Cell.OCCUPIED
    cells[5, 5] = Cell.UNKNOWN
    grid = grid_of(cells)
    region = informative_region(grid, 0.5)
    model = CoverageModel(grid, region, sensor())
    for xy in (
        centre_xy(grid, 10, 10),
        centre_xy(grid, 5, 5),
        centre_xy(grid, 0, 3),
        np.array([-5.0, 1.0]),
    ):
        assert model.covered(xy).size == 0
        assert reference_covered(grid, region, sensor(), xy).size == 0
    assert model.covered(centre_xy(grid, 15, 15)).size > 0


def test_a_viewpoint_stands_for_its_whole_cell():
    grid = grid_of(room(21, 21))
    region = informative_region(grid, 0.5)
    model = CoverageModel(grid, region, sensor())
    centre = centre_xy(grid, 8, 12)
    a = model.covered(centre)
    b = model.covered(centre + np.array([0.049, -0.049]))
    np.testing.assert_array_equal(a, b)


def test_output_is_sorted_unique_int64_inside_the_mask():
    grid = grid_of(
        procedural_office_grid(np.random.default_rng(3), size_m=6.0, resolution_m=RES_M).cells
    )
    region = informative_region(grid, 1.0)
    model = CoverageModel(grid, region, SensorModel.from_params(Params()))
    for r, c in np.argwhere(grid.free)[::97]:
        out = model.covered(centre_xy(grid, r, c))
        assert out.dtype == np.int64
        assert np.all(np.diff(out) > 0)
        assert region.mask.ravel()[out].all()


def test_sensor_from_params_and_validation():
    s = SensorModel.from_params(Params())
    assert (s.min_range_m, s.max_range_m, s.pan_positions) == (0.5, 8.0, 7)
    assert s.hfov_rad == pytest.approx(math.radians(57)) and s.max_incidence_rad == pytest.approx(
        math.radians(80)
    )
    np.testing.assert_allclose(s.pan_directions_xy()[0], [1.0, 0.0])
    with pytest.raises(ValueError, match="max_range_m"):
        sensor(min_range_m=2.0, max_range_m=1.0)
    with pytest.raises(ValueError, match="pan_positions"):
        sensor(pans=0)
    with pytest.raises(ValueError, match="hfov_rad"):
        sensor(hfov_deg=0.0)
    with pytest.raises(ValueError, match="max_incidence_rad"):
        sensor(max_incidence_deg=95.0)
    grid = grid_of(room(10, 10))
    region = informative_region(grid, 0.5)
    with pytest.raises(ValueError, match="viewpoint_xy_m"):
        CoverageModel(grid, region, s).covered(np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="viewpoints_xy_m"):
        CoverageModel(grid, region, s).covered_many(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="angle_bins"):
        CoverageModel(grid, region, s, angle_bins=100)
    other = informative_region(grid_of(room(12, 10)), 0.5)
    with pytest.raises(ValueError, match="region"):
        CoverageModel(grid, other, s)


# --- line of sight primitive --------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(
    tx=st.integers(-12, 12),
    ty=st.integers(-12, 12),
    bx=st.integers(-13, 13),
    by=st.integers(-13, 13),
)
def test_segment_square_test_agrees_with_the_supercover_listing(tx, ty, bx, by):
    listed = (bx, by) in set(supercover_offsets(tx, ty))
    assert bool(_segment_meets_square(*(np.array([v]) for v in (tx, ty, bx, by)))[0]) == listed


def test_supercover_includes_corner_touches():
    # The segment to (2, 2) passes through the corners of (1, 0) and (0, 1): both are listed.
    assert set(supercover_offsets(2, 2)) == {(0, 0), (1, 0), (0, 1), (1, 1), (2, 1), (1, 2), (2, 2)}
    assert list(supercover_offsets(0, -3)) == [(0, 0), (0, -1), (0, -2), (0, -3)]
    assert set(supercover_offsets(3, 1)) == {(0, 0), (1, 0), (2, 1), (3, 1), (1, 1), (2, 0)}


# --- exactness against the reference and invariants ---------------------------------------------------


def random_map(
    seed: int, rows: int, cols: int, p_occupied: float, p_unknown: float
) -> OccupancyGrid:
    """A room with random clutter: blobs of occupied and unknown cells."""
    rng = np.random.default_rng(seed)
    cells = room(rows, cols)
    inner = cells[1:-1, 1:-1]
    u = rng.random(inner.shape)
    inner[u < p_occupied] = Cell.OCCUPIED
    inner[(u >= p_occupied) & (u < p_occupied + p_unknown)] = Cell.UNKNOWN
    return grid_of(cells)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(3, 28),
    cols=st.integers(3, 28),
    p_occupied=st.floats(0.0, 0.25),
    p_unknown=st.floats(0.0, 0.1),
    min_range_m=st.floats(0.0, 0.6),
    span_m=st.floats(0.2, 3.0),
    pans=st.integers(1, 8),
    hfov_deg=st.floats(10.0, 120.0),
    max_incidence_deg=st.floats(30.0, 90.0),
    pan_offset_rad=st.floats(-math.pi, math.pi),
    band_m=st.floats(0.1, 1.5),
)
def test_fast_model_equals_reference_on_random_maps(
    seed,
    rows,
    cols,
    p_occupied,
    p_unknown,
    min_range_m,
    span_m,
    pans,
    hfov_deg,
    max_incidence_deg,
    pan_offset_rad,
    band_m,
):
    grid = random_map(seed, rows, cols, p_occupied, p_unknown)
    region = informative_region(grid, band_m)
    sens = sensor(
        min_range_m, min_range_m + span_m, pans, hfov_deg, max_incidence_deg, pan_offset_rad
    )
    model = CoverageModel(grid, region, sens)
    free = np.argwhere(grid.free)
    rng = np.random.default_rng(seed)
    for r, c in free[rng.permutation(len(free))[:4]]:
        xy = centre_xy(grid, r, c)
        np.testing.assert_array_equal(model.covered(xy), reference_covered(grid, region, sens, xy))


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    p_occupied=st.floats(0.0, 0.3),
    p_unknown=st.floats(0.0, 0.1),
    angle_bins=st.sampled_from([4, 8, 64, 512]),
)
def test_result_does_not_depend_on_the_angle_bins(seed, p_occupied, p_unknown, angle_bins):
    # Coarse bins leave most targets to the exact segment test: that path must agree too.
    grid = random_map(seed, 26, 26, p_occupied, p_unknown)
    region = informative_region(grid, 0.8)
    sens = sensor(min_range_m=0.0, max_range_m=3.0)
    coarse = CoverageModel(grid, region, sens, angle_bins=angle_bins)
    fine = CoverageModel(grid, region, sens)
    free = np.argwhere(grid.free)
    rng = np.random.default_rng(seed)
    for r, c in free[rng.permutation(len(free))[:3]]:
        xy = centre_xy(grid, r, c)
        expected = reference_covered(grid, region, sens, xy)
        np.testing.assert_array_equal(coarse.covered(xy), expected)
        np.testing.assert_array_equal(fine.covered(xy), expected)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fast_model_equals_reference_on_office_maps(seed):
    # 8 m x 8 m at 0.05 m (160 x 160 cells), the paper's sensor: realistic clutter and long rays.
    grid = procedural_office_grid(np.random.default_rng(seed), size_m=8.0, resolution_m=0.05)
    region = informative_region(grid, 1.0)
    sens = SensorModel.from_params(Params())
    model = CoverageModel(grid, region, sens)
    free = np.argwhere(grid.free)
    rng = np.random.default_rng(seed)
    for r, c in free[rng.choice(len(free), size=2, replace=False)]:
        xy = centre_xy(grid, r, c)
        fast = model.covered(xy)
        assert fast.size > 0
        np.testing.assert_array_equal(fast, reference_covered(grid, region, sens, xy))


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_viewpoints=st.integers(1, 6),
    p_occupied=st.floats(0.0, 0.2),
    p_unknown=st.floats(0.0, 0.1),
)
def test_coverage_only_grows_as_viewpoints_are_added(seed, n_viewpoints, p_occupied, p_unknown):
    grid = random_map(seed, 24, 30, p_occupied, p_unknown)
    region = informative_region(grid, 0.6)
    model = CoverageModel(grid, region, sensor(max_range_m=2.0))
    rng = np.random.default_rng(seed)
    free = np.argwhere(grid.free)
    viewpoints = grid.spec.cell_to_world(
        free[rng.choice(len(free), size=min(n_viewpoints, len(free)), replace=False)]
    )
    sets = model.covered_many(viewpoints)
    mask = region.mask.ravel()
    previous_count = np.zeros(grid.spec.shape, dtype=np.uint16)
    union = np.zeros(0, dtype=np.int64)
    for k in range(1, len(viewpoints) + 1):
        count = model.coverage_count(viewpoints[:k])
        assert count.dtype == np.uint16 and count.shape == grid.spec.shape
        assert np.all(count >= previous_count)  # elementwise: more viewpoints never see less
        assert np.all((count > 0) >= (previous_count > 0))  # the support is monotone
        grown = np.union1d(union, sets[k - 1])
        assert np.isin(union, grown).all() and grown.size >= union.size
        np.testing.assert_array_equal(np.flatnonzero(count.ravel()), grown)
        assert mask[sets[k - 1]].all()  # only informative cells are ever covered
        previous_count, union = count, grown
    assert int(previous_count.sum()) == sum(s.size for s in sets)
    assert model.coverage_count(np.zeros((0, 2))).sum() == 0


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), p_occupied=st.floats(0.0, 0.3))
def test_shared_offset_tables_change_nothing(seed, p_occupied):
    # A model built with an earlier model's tables (another map, another grid width) answers exactly
    # like one built from scratch; a different sensor or bin count is not shared but rebuilt.
    earlier = CoverageModel(
        random_map(seed + 1, 31, 17, 0.1, 0.0),
        informative_region(random_map(seed + 1, 31, 17, 0.1, 0.0), 0.8),
        sensor(max_range_m=2.0),
    )
    grid = random_map(seed, 24, 28, p_occupied, 0.05)
    region = informative_region(grid, 0.8)
    sens = sensor(max_range_m=2.0)
    fresh = CoverageModel(grid, region, sens)
    shared = CoverageModel(grid, region, sens, tables_from=earlier)
    assert shared._target_bin is earlier._target_bin
    other = CoverageModel(grid, region, sensor(max_range_m=2.5), tables_from=earlier)
    assert other._target_bin is not earlier._target_bin
    assert CoverageModel(grid, region, sens, angle_bins=64, tables_from=earlier)._nbins == 64
    reference_other = CoverageModel(grid, region, sensor(max_range_m=2.5))
    for r, c in np.argwhere(grid.free)[:6]:
        xy = centre_xy(grid, r, c)
        np.testing.assert_array_equal(shared.covered(xy), fresh.covered(xy))
        np.testing.assert_array_equal(other.covered(xy), reference_other.covered(xy))
