"""The background cloud integrator: the same cloud as adding in line, views that wait for their
observations, and worker errors raised to whoever waits."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pytest

from planner.mapping.cloud import VoxelCloud
from planner.mapping.cloud_integrator import CloudIntegrator, CloudView


@dataclass(frozen=True)
class _Image:
    points_xyz_m: np.ndarray
    colors_rgb: np.ndarray
    image_width_px: int


def _observations(rng: np.random.Generator, count: int, images: int = 3) -> list[list[_Image]]:
    """``count`` observations of ``images`` 8x10-pixel images each, points in a 1 m cube (many
    shared voxels between images and observations)."""
    out = []
    for _ in range(count):
        batch = []
        for _ in range(images):
            points = rng.uniform(0.0, 1.0, (80, 3)).astype(np.float32)
            colors = rng.integers(0, 256, (80, 3), dtype=np.uint8)
            batch.append(_Image(points, colors, 10))
        out.append(batch)
    return out


def _in_line(observations: list[list[_Image]], voxel_m: float) -> VoxelCloud:
    cloud = VoxelCloud(voxel_m)
    for batch in observations:
        for image in batch:
            cloud.add(image.points_xyz_m, image.colors_rgb, row_stride=image.image_width_px)
    return cloud


@pytest.mark.parametrize("background", [True, False])
def test_the_cloud_and_every_view_match_adding_in_line(background):
    observations = _observations(np.random.default_rng(3), 6)
    integrator = CloudIntegrator(VoxelCloud(0.1), background=background)
    views = [integrator.submit(iter(batch)) for batch in observations]
    for k, view in enumerate(views, start=1):
        expected = _in_line(observations[:k], 0.1)
        chunks = view.chunks()
        assert len(chunks) == 3 * k
        assert view.points() == len(expected)
        for got, want in zip(chunks, expected.chunks, strict=True):
            np.testing.assert_array_equal(got.points_xyz_m, want.points_xyz_m)
            np.testing.assert_array_equal(got.colors_rgb, want.colors_rgb)
    whole = integrator.cloud
    np.testing.assert_array_equal(whole.points(), _in_line(observations, 0.1).points())
    np.testing.assert_array_equal(whole.colors(), _in_line(observations, 0.1).colors())
    integrator.close()


def test_a_view_waits_for_its_observation_and_not_for_later_ones():
    observations = _observations(np.random.default_rng(4), 2)
    release = threading.Event()

    def held(batch):  # images that arrive only when released, like a camera still casting
        release.wait(timeout=30)
        yield from batch

    integrator = CloudIntegrator(VoxelCloud(0.1))
    first = integrator.submit(iter(observations[0]))
    assert first.points() > 0 and first.ready
    second = integrator.submit(held(observations[1]))
    assert not second.ready
    # The first view reads at once, and still shows only the first observation's voxels.
    assert first.points() == len(_in_line(observations[:1], 0.1))
    assert len(first.chunks()) == 3
    release.set()
    assert second.points() == len(_in_line(observations, 0.1))
    assert second.ready
    integrator.close()


def test_the_empty_view_and_a_view_before_any_observation_are_empty():
    assert CloudView.empty().chunks() == () and CloudView.empty().points() == 0
    integrator = CloudIntegrator(VoxelCloud(0.1))
    view = integrator.view()
    assert view.ready and view.chunks() == () and view.points() == 0
    integrator.close()


@pytest.mark.parametrize("background", [True, False])
def test_a_worker_error_reaches_the_waiter_and_later_observations_still_land(background):
    rng = np.random.default_rng(5)
    good = _observations(rng, 1)[0]
    bad = [_Image(np.full((4, 3), np.nan, np.float32), np.zeros((4, 3), np.uint8), 2)]
    integrator = CloudIntegrator(VoxelCloud(0.1), background=background)
    failed = integrator.submit(iter(bad))
    after = integrator.submit(iter(good))
    with pytest.raises(ValueError, match="finite"):
        failed.points()
    with pytest.raises(ValueError, match="finite"):
        integrator.flush()
    with pytest.raises(ValueError, match="finite"):
        after.points()  # it comes after the failure: reading it says so
    integrator.close()  # finishes what is queued
    # The failed observation added nothing; the next one is whole.
    assert len(integrator._cloud) == len(_in_line([good], 0.1))
