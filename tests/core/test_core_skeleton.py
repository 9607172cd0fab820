"""Skeleton (distance transform + Laplacian + thinning) and junction templates (Sec. II-C-1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from planner.core.junctions import detect_junctions, junction_pixels, junction_templates
from planner.core.skeleton import neighbour_code, neighbourhood_tables, skeletonize_free_space, thin

EIGHT = np.ones((3, 3), dtype=bool)


def corridors(shape, *boxes):
    """A free mask that is the union of (r0, r1, c0, c1) boxes; everything else occupied."""
    free = np.zeros(shape, dtype=bool)
    for r0, r1, c0, c1 in boxes:
        free[r0:r1, c0:c1] = True
    return free


def holes(mask):
    """Bounded 4-connected components of the complement (the loops a set makes)."""
    _, n = ndimage.label(~np.pad(mask, 1))
    return n - 1  # the padded border joins every unbounded part into one component


def components(mask):
    return ndimage.label(mask, structure=EIGHT)[1]


def near(junctions, rc, tol):
    return np.hypot(junctions[:, 0] - rc[0], junctions[:, 1] - rc[1]) <= tol


# --- the corridor shapes of the issue ----------------------------------------------------------------

STRAIGHT = corridors((30, 60), (10, 20, 0, 60))
T_SHAPE = corridors((40, 60), (5, 15, 2, 58), (5, 38, 25, 35))  # bar along the top, stem down
X_SHAPE = corridors((50, 60), (20, 30, 2, 58), (2, 48, 25, 35))
L_SHAPE = corridors((40, 60), (5, 15, 5, 50), (5, 38, 40, 50))


def test_straight_corridor_is_one_centre_line_without_junctions():
    skel = skeletonize_free_space(STRAIGHT)
    assert skel.any() and not (skel & ~STRAIGHT).any()
    assert components(skel) == 1
    rows = np.nonzero(skel)[0]
    assert set(rows.tolist()) <= {14, 15}  # the two centre rows of a 10-cell-wide corridor
    assert skel.sum(axis=0).max() == 1  # one pixel wide
    assert detect_junctions(skel).shape == (0, 2)


def test_t_junction_found_once_at_the_crossing():
    j = detect_junctions(skeletonize_free_space(T_SHAPE))
    assert j.shape == (1, 2)
    assert near(j, (9.5, 29.5), 3.0).all(), j


def test_x_junction_found_once_at_the_crossing():
    j = detect_junctions(skeletonize_free_space(X_SHAPE))
    assert j.shape == (1, 2)
    assert near(j, (24.5, 29.5), 2.0).all(), j


def test_l_corner_has_no_junction_and_its_corner_spur_is_pruned():
    skel = skeletonize_free_space(L_SHAPE)
    assert detect_junctions(skel).shape == (0, 2)
    _, _, count = neighbourhood_tables()
    ends = skel & (count[neighbour_code(skel)] == 1)
    assert ends.sum() == 2  # one line from arm to arm: no branch into the outer corner
    # without pruning the medial axis branches into the outer corner (a Y at the bend) and into the
    # corners of both dead ends
    raw = detect_junctions(
        skeletonize_free_space(L_SHAPE, spur_clearance_ratio=0.0, min_spur_length_px=0)
    )
    assert raw.shape[0] == 3 and near(raw, (9.5, 44.5), 3.0).sum() == 1, raw


def test_closed_dead_ends_leave_no_fork():
    # the T with closed ends: each dead end's two corner branches are spurs and go
    j = detect_junctions(skeletonize_free_space(T_SHAPE))
    assert j.shape[0] == 1


def test_square_room_centre_is_a_junction_rectangular_room_has_none():
    square = corridors((40, 40), (3, 35, 3, 35))
    j = detect_junctions(skeletonize_free_space(square))
    assert j.shape == (1, 2) and near(j, (18.5, 18.5), 1.5).all(), j
    rect = corridors((40, 60), (3, 35, 3, 55))
    skel = skeletonize_free_space(rect)
    assert detect_junctions(skel).shape == (0, 2)
    rows, cols = np.nonzero(skel)
    assert set(rows.tolist()) <= {18, 19} and cols.min() > 3 and cols.max() < 55


def test_room_with_a_door_meets_the_corridor_at_a_junction():
    # a room below a corridor, joined by a door in the room's top wall
    free = corridors((50, 60), (2, 10, 2, 58), (10, 14, 26, 34), (14, 46, 10, 50))
    j = detect_junctions(skeletonize_free_space(free))
    # the door branch meets the corridor line and the room's centre line
    assert near(j, (5.5, 29.5), 3.0).any() and near(j, (29.5, 29.5), 5.0).any(), j


def test_loop_around_an_obstacle_is_kept():
    free = corridors((40, 40), (2, 38, 2, 38))
    free[15:25, 15:25] = False  # a table in the middle
    skel = skeletonize_free_space(free)
    assert holes(skel) == 1 and components(skel) == 1


def test_a_speck_is_filled_but_a_table_is_not():
    free = corridors((40, 40), (2, 38, 2, 38))
    free[20, 20] = False
    assert holes(skeletonize_free_space(free)) == 0
    assert holes(skeletonize_free_space(free, max_hole_area_px=0)) == 1


def test_edge_cases_and_validation():
    assert not skeletonize_free_space(np.zeros((5, 5), dtype=bool)).any()
    one = np.zeros((5, 5), dtype=bool)
    one[2, 2] = True
    # no ridge pixel with enough clearance: the component thins to a point, which is no junction
    assert np.array_equal(skeletonize_free_space(one), one)
    assert detect_junctions(one).shape == (0, 2)
    with pytest.raises(ValueError, match="bool"):
        skeletonize_free_space(np.ones((5, 5), dtype=np.uint8))
    with pytest.raises(ValueError, match="2-D"):
        skeletonize_free_space(np.ones((5, 5, 2), dtype=bool))
    with pytest.raises(ValueError, match="ridge_threshold"):
        skeletonize_free_space(STRAIGHT, ridge_threshold=-1.0)
    with pytest.raises(ValueError, match="merge_distance_px"):
        detect_junctions(STRAIGHT, merge_distance_px=-1)
    with pytest.raises(ValueError, match="bool"):
        detect_junctions(STRAIGHT.astype(int))


# --- templates ------------------------------------------------------------------------------------------


def _pattern(*cells):
    p = np.zeros((3, 3), dtype=np.uint8)
    p[1, 1] = 1
    for r, c in cells:
        p[r, c] = 1
    return p


def _rotations(p):
    return [np.rot90(p, k) for k in range(4)]


def test_template_bank_holds_t_y_x_and_rotations_but_no_line_corner_or_end():
    bank = {t.tobytes() for t in junction_templates()}
    assert all(t[1, 1] == 1 for t in junction_templates())
    t_shape = _pattern((1, 0), (1, 2), (2, 1))
    t_diag = _pattern((0, 0), (0, 2), (2, 2))  # T rotated by 45 degrees
    y_shape = _pattern((0, 1), (2, 0), (2, 2))
    y_skew = _pattern((0, 1), (1, 2), (2, 0))
    x_shape = _pattern((0, 1), (1, 0), (1, 2), (2, 1))
    x_diag = _pattern((0, 0), (0, 2), (2, 0), (2, 2))
    for shape in (t_shape, t_diag, y_shape, y_skew, x_shape, x_diag):
        for rot in [*_rotations(shape), *_rotations(shape[:, ::-1])]:
            assert np.ascontiguousarray(rot).tobytes() in bank
    line, diag_line = _pattern((1, 0), (1, 2)), _pattern((0, 0), (2, 2))
    corner, end, thick = (
        _pattern((0, 1), (1, 2)),
        _pattern((1, 0)),
        _pattern((0, 0), (0, 1), (0, 2)),
    )
    for shape in (line, diag_line, corner, end, thick):
        for rot in _rotations(shape):
            assert np.ascontiguousarray(rot).tobytes() not in bank
    # single-pixel-arm members: 8 T + 8 Y rotations and 2 X
    arms_alone = [t for t in junction_templates() if not _has_adjacent_ring_pixels(t)]
    assert len(arms_alone) == 18


def _has_adjacent_ring_pixels(t):
    ring = [t[0, 1], t[0, 2], t[1, 2], t[2, 2], t[2, 1], t[2, 0], t[1, 0], t[0, 0]]
    return any(ring[i] and ring[i - 1] for i in range(8))


def test_every_template_matches_as_the_centre_of_its_own_patch():
    for t in junction_templates()[::5]:
        patch = np.zeros((5, 5), dtype=bool)
        patch[1:4, 1:4] = t.astype(bool)
        assert junction_pixels(patch)[2, 2]


def test_merge_distance_joins_close_detections_only():
    skel = np.zeros((20, 40), dtype=bool)
    skel[10, 2:38] = True  # a line with two branches going down, 4 and 20 pixels apart
    for c in (10, 14, 30):
        skel[11:18, c] = True
    assert detect_junctions(skel, merge_distance_px=0).shape[0] == 3
    j = detect_junctions(skel, merge_distance_px=4.5)
    assert j.shape[0] == 2 and skel[j[:, 0], j[:, 1]].all()
    assert (np.diff(j[:, 1]) > 0).all()


def test_two_by_two_block_is_a_junction():
    skel = np.zeros((9, 9), dtype=bool)
    skel[4:6, 4:6] = True
    for k in range(1, 4):  # four diagonal arms
        skel[4 - k, 4 - k] = skel[4 - k, 5 + k] = skel[5 + k, 4 - k] = skel[5 + k, 5 + k] = True
    assert detect_junctions(skel).shape == (1, 2)


# --- topology invariants -----------------------------------------------------------------------------


@st.composite
def rooms_with_obstacles(draw):
    rows, cols = draw(st.integers(12, 40)), draw(st.integers(12, 40))
    free = np.zeros((rows, cols), dtype=bool)
    free[1:-1, 1:-1] = True
    for _ in range(draw(st.integers(0, 6))):
        r, c = draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))
        h, w = draw(st.integers(1, 8)), draw(st.integers(1, 8))
        free[r : r + h, c : c + w] = draw(st.booleans())
    return free


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rooms_with_obstacles())
def test_thinning_with_end_points_kept_preserves_topology(mask):
    thinned = thin(mask, keep_end_points=True)
    assert not (thinned & ~mask).any()
    assert components(thinned) == components(mask)
    assert holes(thinned) == holes(mask)
    # thin: nothing left to delete
    assert np.array_equal(thin(thinned, keep_end_points=True), thinned)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rooms_with_obstacles())
def test_skeleton_keeps_every_loop_and_never_splits_a_component(free):
    skel = skeletonize_free_space(free, max_hole_area_px=0)
    assert not (skel & ~free).any()
    assert holes(skel) == holes(free)
    free_labels, _ = ndimage.label(free, structure=EIGHT)
    skel_labels, n_skel = ndimage.label(skel, structure=EIGHT)
    # each skeleton component lies in its own free component
    owners = [np.unique(free_labels[skel_labels == k]) for k in range(1, n_skel + 1)]
    assert all(o.size == 1 for o in owners)
    assert len({int(o[0]) for o in owners}) == n_skel
    # one pixel wide: nothing but end points and branch points could still be thinned away
    assert np.array_equal(thin(skel, keep_end_points=True), skel)
