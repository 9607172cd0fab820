"""The voxel-grid point cloud: one point per voxel, chunks of new voxels only."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.mapping.cloud import VoxelCloud
from planner.mission.snapshot import CloudChunk


def _reference(batches, voxel):
    """Per batch: {voxel (i, j, k): colour of the batch's first point in it} for voxels new then."""
    seen, chunks = set(), []
    for pts, cols in batches:
        new = {}
        ijk = np.floor(np.asarray(pts, dtype=np.float64) / voxel).astype(np.int64)
        for key, col in zip(map(tuple, ijk.tolist()), cols.tolist(), strict=True):
            if key not in seen and key not in new:
                new[key] = tuple(col)
        seen |= set(new)
        chunks.append(new)
    return chunks


def _as_dict(chunk, voxel):
    ijk = np.floor(chunk.points_xyz_m.astype(np.float64) / voxel).astype(np.int64)
    out = dict(zip(map(tuple, ijk.tolist()), map(tuple, chunk.colors_rgb.tolist()), strict=True))
    assert len(out) == len(chunk.points_xyz_m)  # no voxel twice within a chunk
    return out


def test_points_in_one_voxel_become_its_centre_with_the_first_colour():
    cloud = VoxelCloud(0.1)
    pts = np.array([[0.01, 0.02, 0.03], [0.09, 0.05, 0.01], [0.15, 0.0, 0.0], [-0.001, 0.0, 0.099]])
    cols = np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]], dtype=np.uint8)
    chunk = cloud.add(pts, cols)
    assert isinstance(chunk, CloudChunk) and chunk.index == 0
    assert chunk.points_xyz_m.dtype == np.float32 and chunk.colors_rgb.dtype == np.uint8
    np.testing.assert_allclose(
        chunk.points_xyz_m, [[0.05, 0.05, 0.05], [0.15, 0.05, 0.05], [-0.05, 0.05, 0.05]], rtol=1e-6
    )
    assert chunk.colors_rgb.tolist() == [[1, 2, 3], [7, 8, 9], [10, 11, 12]]
    assert len(cloud) == 3
    with pytest.raises(ValueError):
        chunk.points_xyz_m[0, 0] = 1.0  # chunks are immutable


def test_chunks_hold_only_new_voxels_in_order():
    cloud = VoxelCloud(1.0)
    a = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5]])
    b = np.array([[1.2, 0.1, 0.9], [2.5, 0.5, 0.5], [2.6, 0.4, 0.1]])
    red, blue = np.uint8([[255, 0, 0]] * 2), np.uint8([[0, 0, 255]] * 3)
    c0 = cloud.add(a, red)
    c1 = cloud.add(b, blue)
    c2 = cloud.add(a, blue[:2])
    assert [c.index for c in cloud.chunks] == [0, 1, 2] and cloud.chunks == (c0, c1, c2)
    assert c1.points_xyz_m.tolist() == [[2.5, 0.5, 0.5]] and c1.colors_rgb.tolist() == [[0, 0, 255]]
    assert len(c2.points_xyz_m) == 0 and c2.points_xyz_m.shape == (0, 3)
    assert len(cloud) == 3
    assert cloud.points().tolist() == [[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [2.5, 0.5, 0.5]]
    assert cloud.colors().tolist() == [[255, 0, 0], [255, 0, 0], [0, 0, 255]]


def test_empty_cloud_and_empty_batch():
    cloud = VoxelCloud(0.05)
    assert len(cloud) == 0 and cloud.points().shape == (0, 3) and cloud.colors().shape == (0, 3)
    chunk = cloud.add(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint8))
    assert chunk.index == 0 and chunk.points_xyz_m.shape == (0, 3) and len(cloud) == 0


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    voxel=st.sampled_from([0.02, 0.1, 0.5]),
    sizes=st.lists(st.integers(0, 400), min_size=1, max_size=5),
    spread=st.floats(0.05, 5.0),
)
def test_matches_a_reference_set(seed, voxel, sizes, spread):
    rng = np.random.default_rng(seed)
    batches = []
    for n in sizes:
        pts = rng.normal(0.0, spread, size=(n, 3))
        pts[: n // 3] = np.round(pts[: n // 3] / voxel) * voxel  # some exactly on voxel faces
        cols = rng.integers(0, 256, size=(n, 3)).astype(np.uint8)
        batches.append((pts, cols))
    cloud = VoxelCloud(voxel)
    chunks = [cloud.add(p, c, row_stride=7) for p, c in batches]
    expected = _reference(batches, voxel)
    for chunk, exp in zip(chunks, expected, strict=True):
        assert _as_dict(chunk, voxel) == exp
    assert len(cloud) == sum(len(e) for e in expected)


def test_row_stride_hint_never_changes_the_result():
    rng = np.random.default_rng(3)
    # an "image" of 40 x 30 points on a slanted plane, some pixels missing
    u, v = np.meshgrid(np.arange(40), np.arange(30))
    pts = np.stack([u * 0.01, v * 0.013, 0.2 + 0.005 * u], axis=-1).reshape(-1, 3)
    keep = rng.random(len(pts)) > 0.1
    pts, cols = pts[keep], rng.integers(0, 256, size=(keep.sum(), 3)).astype(np.uint8)
    plain, hinted = VoxelCloud(0.03), VoxelCloud(0.03)
    a, b = plain.add(pts, cols), hinted.add(pts, cols, row_stride=40)
    assert np.array_equal(a.points_xyz_m, b.points_xyz_m) and np.array_equal(
        a.colors_rgb, b.colors_rgb
    )
    with pytest.raises(ValueError, match="row_stride"):
        hinted.add(pts, cols, row_stride=0)


def test_scales_through_many_table_growths():
    rng = np.random.default_rng(7)
    cloud = VoxelCloud(0.01)
    seen = set()
    for _ in range(3):
        pts = rng.uniform(-3.0, 3.0, size=(40_000, 3))
        pts = np.concatenate([pts, pts[:13_000] + 1e-4])  # duplicates within the batch
        cols = rng.integers(0, 256, size=(len(pts), 3)).astype(np.uint8)
        chunk = cloud.add(pts, cols)
        keys = set(map(tuple, np.floor(pts / 0.01).astype(np.int64).tolist()))
        got = set(
            map(
                tuple,
                np.floor(chunk.points_xyz_m.astype(np.float64) / 0.01).astype(np.int64).tolist(),
            )
        )
        assert got == keys - seen
        seen |= keys
    assert (
        len(cloud) == len(seen) and len(cloud) > 100_000
    )  # the table grew from 2^16 slots 3 times


def test_reserve_makes_room_without_changing_anything():
    cloud = VoxelCloud(0.1)
    cloud.add(np.array([[0.05, 0.05, 0.05]]), np.array([[1, 2, 3]], dtype=np.uint8))
    cloud.reserve(500_000)
    chunk = cloud.add(
        np.array([[0.05, 0.05, 0.05], [1.0, 1.0, 1.0]]), np.zeros((2, 3), dtype=np.uint8)
    )
    assert len(cloud) == 2 and len(chunk.points_xyz_m) == 1
    with pytest.raises(ValueError, match="voxels"):
        cloud.reserve(-1)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="voxel_size_m"):
        VoxelCloud(0.0)
    cloud = VoxelCloud(0.02)
    ok = np.zeros((2, 3))
    with pytest.raises(ValueError, match="uint8"):
        cloud.add(ok, np.zeros((2, 3), dtype=np.int64))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        cloud.add(np.zeros((2, 2)), np.zeros((2, 2), dtype=np.uint8))
    with pytest.raises(ValueError, match="finite"):
        cloud.add(np.array([[0.0, np.nan, 0.0]]), np.zeros((1, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="finite"):
        cloud.add(np.array([[0.0, 0.0, -np.inf]]), np.zeros((1, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="voxelised"):
        cloud.add(np.array([[1e5, 0.0, 0.0]]), np.zeros((1, 3), dtype=np.uint8))
    assert cloud.chunks == ()
