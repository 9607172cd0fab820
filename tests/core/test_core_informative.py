"""Informative region (Sec. II-B): the band along occupied cells, its normals and distances."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.core.informative import informative_mask, informative_region, without_observed
from planner.grid import Cell, GridSpec, OccupancyGrid


def room_grid(inner_cells: int, resolution_m: float) -> OccupancyGrid:
    """A square room of ``inner_cells`` free cells per side inside a one-cell occupied wall."""
    n = inner_cells + 2
    cells = np.full((n, n), Cell.OCCUPIED, dtype=np.uint8)
    cells[1:-1, 1:-1] = Cell.FREE
    return OccupancyGrid(GridSpec(resolution_m, 0.0, 0.0, n, n), cells)


def random_grid(
    seed: int, rows: int, cols: int, p_occupied: float, p_unknown: float
) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    u = rng.random((rows, cols))
    cells = np.full((rows, cols), Cell.FREE, dtype=np.uint8)
    cells[u < p_occupied] = Cell.OCCUPIED
    cells[(u >= p_occupied) & (u < p_occupied + p_unknown)] = Cell.UNKNOWN
    return OccupancyGrid(GridSpec(0.1, 0.0, 0.0, rows, cols), cells)


def test_three_metre_room_gives_the_one_metre_band_and_no_interior():
    # 3 m x 3 m of free cells at 0.1 m; the band reaches cells whose centre is <= 1.0 m from a wall
    # cell centre: 10 cells along each wall, so the central 10 x 10 cells are not informative.
    grid = room_grid(30, 0.1)
    region = informative_region(grid, 1.0)
    inner = region.mask[1:-1, 1:-1]
    expected = np.ones((30, 30), dtype=bool)
    expected[10:20, 10:20] = False
    np.testing.assert_array_equal(inner, expected)
    assert not region.mask[0].any() and not region.mask[:, 0].any()  # walls are not informative
    assert region.cell_count == 800
    # The band edge: exactly 1.0 m (on it) is in, 1.1 m is out.
    assert region.boundary_distance_m[10, 15] == pytest.approx(1.0)
    assert region.boundary_distance_m[11, 15] == pytest.approx(1.1)


def test_normals_point_into_the_room():
    grid = room_grid(30, 0.1)
    region = informative_region(grid, 1.0)
    n = region.normals_xy
    np.testing.assert_array_equal(n[1, 15], [0.0, 1.0])  # south wall (row 0 is min y): +y
    np.testing.assert_array_equal(n[30, 15], [0.0, -1.0])  # north wall: -y
    np.testing.assert_array_equal(n[15, 1], [1.0, 0.0])  # west wall: +x
    np.testing.assert_array_equal(n[15, 30], [-1.0, 0.0])  # east wall: -x
    np.testing.assert_array_equal(n[5, 15], [0.0, 1.0])  # deeper in the band, still the south wall
    norms = np.linalg.norm(n, axis=-1)
    np.testing.assert_allclose(norms[region.mask], 1.0, atol=1e-6)
    assert np.all(norms[~region.mask] == 0)


def test_unknown_is_not_a_boundary(ascii_grid):
    grid = ascii_grid(
        textwrap.dedent(
            """
        ??????????
        ?........?
        ?........?
        ?........?
        ??????????
        """
        ),
        resolution_m=0.1,
    )
    region = informative_region(grid, 1.0)
    assert region.cell_count == 0
    assert np.all(np.isinf(region.boundary_distance_m))
    assert np.all(region.normals_xy == 0)


def test_band_only_along_the_wall_not_along_the_frontier(ascii_grid):
    grid = ascii_grid(
        textwrap.dedent(
            """
        ????????
        ........
        ........
        ........
        ........
        ########
        """
        ),
        resolution_m=0.1,
    )
    region = informative_region(grid, 0.25)  # two rows of 0.1 m cells
    # Rows are bottom-up: row 0 is the wall, rows 1-2 are within 0.25 m, rows 3-4 are not.
    assert region.mask[1:3].all() and not region.mask[3:].any()
    np.testing.assert_array_equal(region.normals_xy[2, 4], [0.0, 1.0])
    assert region.boundary_distance_m[0, 3] == 0


def test_observed_cells_are_removed():
    grid = room_grid(10, 0.1)
    full = informative_region(grid, 0.3)
    observed = np.zeros(grid.spec.shape, dtype=bool)
    observed[1:4, :] = True
    region = informative_region(grid, 0.3, observed=observed)
    np.testing.assert_array_equal(region.mask, full.mask & ~observed)
    assert region.cell_count < full.cell_count
    assert np.all(region.normals_xy[observed] == 0)
    np.testing.assert_array_equal(region.boundary_distance_m, full.boundary_distance_m)


def test_bad_input_is_refused_with_the_value_named():
    grid = room_grid(4, 0.1)
    with pytest.raises(ValueError, match="informative_distance_m"):
        informative_region(grid, 0.0)
    with pytest.raises(ValueError, match="informative_distance_m"):
        informative_region(grid, float("nan"))
    with pytest.raises(ValueError, match="shape"):
        informative_region(grid, 1.0, observed=np.zeros((3, 3), dtype=bool))
    with pytest.raises(ValueError, match="dtype"):
        informative_region(grid, 1.0, observed=np.zeros(grid.spec.shape, dtype=np.uint8))


def test_single_cell_grids():
    for cls in (Cell.FREE, Cell.OCCUPIED, Cell.UNKNOWN):
        grid = OccupancyGrid(GridSpec(0.1, 0.0, 0.0, 1, 1), np.array([[cls]], dtype=np.uint8))
        region = informative_region(grid, 1.0)
        assert region.cell_count == 0


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(1, 24),
    cols=st.integers(1, 24),
    p_occupied=st.floats(0.0, 0.5),
    p_unknown=st.floats(0.0, 0.3),
    distance_m=st.floats(0.05, 1.5),
)
def test_region_invariants_on_random_maps(seed, rows, cols, p_occupied, p_unknown, distance_m):
    grid = random_grid(seed, rows, cols, p_occupied, p_unknown)
    region = informative_region(grid, distance_m)
    assert region.mask.dtype == np.bool_ and region.normals_xy.dtype == np.float32
    assert region.boundary_distance_m.dtype == np.float32
    # Informative cells are free and within the band; every free cell within the band is informative.
    assert not (region.mask & ~grid.free).any()
    within = region.boundary_distance_m <= distance_m + 1e-4
    np.testing.assert_array_equal(region.mask & ~within, False)
    np.testing.assert_array_equal(
        (grid.free & (region.boundary_distance_m <= distance_m - 1e-4)) & ~region.mask, False
    )
    # Each normal, walked back by the boundary distance, lands on an occupied cell: it points from
    # the nearest boundary cell into free space.
    r, c = np.nonzero(region.mask)
    if r.size:
        steps = region.boundary_distance_m[r, c] / grid.spec.resolution_m
        back_col = np.rint(c - region.normals_xy[r, c, 0] * steps).astype(int)
        back_row = np.rint(r - region.normals_xy[r, c, 1] * steps).astype(int)
        assert np.all(grid.cells[back_row, back_col] == Cell.OCCUPIED)
    # Exactness of the distances against brute force on the occupied cell centres.
    occ = np.argwhere(grid.occupied)
    if occ.size and r.size:
        d = np.sqrt(((np.stack([r, c], 1)[:, None, :] - occ[None]) ** 2).sum(-1)).min(1)
        np.testing.assert_allclose(
            region.boundary_distance_m[r, c], d * grid.spec.resolution_m, rtol=1e-6
        )


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    rows=st.integers(1, 40),
    cols=st.integers(1, 40),
    p_occupied=st.floats(0.0, 0.2),
    p_unknown=st.floats(0.0, 0.3),
    resolution_m=st.sampled_from([0.02, 0.05, 0.1, 0.07]),
    distance_m=st.sampled_from([0.05, 0.1, 0.25, 0.3, 0.5, 0.7, 1.0, 1.5, 2.5]),
)
def test_fast_mask_and_observed_removal_match_the_region_exactly(
    seed, rows, cols, p_occupied, p_unknown, resolution_m, distance_m
):
    grid = random_grid(seed, rows, cols, p_occupied, p_unknown)
    grid = OccupancyGrid(GridSpec(resolution_m, 0.0, 0.0, rows, cols), grid.cells)
    observed = np.random.default_rng(seed).random((rows, cols)) < 0.3
    full = informative_region(grid, distance_m)
    reference = informative_region(grid, distance_m, observed)
    assert np.array_equal(informative_mask(grid, distance_m), full.mask)
    assert np.array_equal(informative_mask(grid, distance_m, observed), reference.mask)
    derived = without_observed(full, observed)
    for field in ("mask", "normals_xy", "boundary_distance_m"):
        a, b = getattr(derived, field), getattr(reference, field)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), field


def test_fast_mask_band_edge_on_a_cell_centre():
    # One occupied cell in the middle of 0.1 m cells, band 0.5 m: offsets (5, 0) and (3, 4) lie
    # exactly on the band's edge and are in; (4, 4) (0.566 m) and (5, 1) are out.
    cells = np.full((21, 21), Cell.FREE, dtype=np.uint8)
    cells[10, 10] = Cell.OCCUPIED
    grid = OccupancyGrid(GridSpec(0.1, 0.0, 0.0, 21, 21), cells)
    mask = informative_mask(grid, 0.5)
    assert mask[10, 15] and mask[13, 14] and mask[14, 13] and mask[5, 10]
    assert not mask[14, 14] and not mask[11, 15] and not mask[10, 10]
    assert np.array_equal(mask, informative_region(grid, 0.5).mask)
    with pytest.raises(ValueError, match="informative_distance_m"):
        informative_mask(grid, 0.0)
    with pytest.raises(ValueError, match="observed"):
        without_observed(informative_region(grid, 0.5), np.zeros((2, 2), dtype=bool))
