"""The simulated RGB-D camera: Embree ray casting of a coloured mesh."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from planner.params import Params
from planner.sim.camera import RgbdCamera
from planner.sim.world import Pose2D

SMALL = {"width_px": 64, "height_px": 48}


def _box(center, extents, rgb):
    box = trimesh.creation.box(extents=extents)
    box.apply_translation(center)
    box.visual.face_colors = np.tile([*rgb, 255], (len(box.faces), 1)).astype(np.uint8)
    return box


def _scene(*boxes):
    mesh = trimesh.util.concatenate(list(boxes))
    assert len(mesh.visual.face_colors) == len(mesh.faces)
    return mesh


def _room():
    """A 10 x 8 m room, 3 m high, with a desk, a shelf and two objects, all in distinct colours."""
    parts = [
        _box((0, 0, -0.05), (10, 8, 0.1), (150, 150, 150)),  # floor, top at z = 0
        _box((0, 4.05, 1.5), (10, 0.1, 3), (200, 10, 10)),  # north wall
        _box((0, -4.05, 1.5), (10, 0.1, 3), (10, 200, 10)),  # south wall
        _box((5.05, 0, 1.5), (0.1, 8, 3), (10, 10, 200)),  # east wall
        _box((-5.05, 0, 1.5), (0.1, 8, 3), (200, 200, 10)),  # west wall
        _box((2.5, 1.0, 0.375), (1.2, 0.6, 0.75), (120, 60, 20)),  # desk
        _box((2.5, 1.0, 0.85), (0.2, 0.2, 0.2), (255, 0, 255)),  # box on the desk
        _box((-3.0, -2.0, 1.0), (0.4, 1.5, 2.0), (0, 255, 255)),  # shelf
    ]
    return _scene(*parts)


def _camera_frame(camera, pose, pan, points):
    """Points in the camera body frame C (x optical axis, y left, z up)."""
    rot = camera.rotation(pose, pan)
    return (points.astype(np.float64) - camera.origin(pose)) @ rot


def _on_own_face(mesh, points, faces, tol=1e-5):
    """Whether each point lies on the triangle it claims (in its plane and inside it)."""
    tri = mesh.triangles[faces]
    p = points.astype(np.float64)
    normal = mesh.face_normals[faces]
    plane = np.abs(np.einsum("ij,ij->i", p - tri[:, 0], normal))
    bary = trimesh.triangles.points_to_barycentric(tri, p)
    inside = np.all(bary >= -1e-4, axis=1)
    return (plane < tol) & inside


def _distance_to_mesh(mesh, points):
    """Exact distance from each point to the nearest triangle (brute force over all faces)."""
    n_faces = len(mesh.faces)
    tri = np.repeat(mesh.triangles[None], len(points), axis=0).reshape(-1, 3, 3)
    pts = np.repeat(points, n_faces, axis=0)
    nearest = trimesh.triangles.closest_point(tri, pts)
    return np.linalg.norm(nearest - pts, axis=1).reshape(len(points), n_faces).min(axis=1)


def test_a_wall_at_a_known_distance_gives_that_depth_everywhere():
    # A wall whose face x = 3 faces the camera at the origin: every pixel's depth is 3 m exactly.
    mesh = _scene(_box((3.5, 0, 1.0), (1.0, 10.0, 10.0), (10, 20, 30)))
    cam = RgbdCamera(mesh, **SMALL, mount_height_m=1.0, tilt_rad=0.0)
    cap = cam.capture(Pose2D(0.0, 0.0, 0.0), 0.0)
    assert len(cap) == 64 * 48  # the wall fills the image
    assert cap.points_xyz_m.dtype == np.float32 and cap.points_xyz_m.shape == (64 * 48, 3)
    assert np.allclose(cap.points_xyz_m[:, 0], 3.0, atol=1e-5)
    depth = _camera_frame(cam, Pose2D(0, 0, 0), 0.0, cap.points_xyz_m)[:, 0]
    assert np.allclose(depth, 3.0, atol=1e-5)
    assert np.all(cap.colors_rgb == [10, 20, 30]) and cap.colors_rgb.dtype == np.uint8
    assert cap.face_index.dtype == np.int64
    assert np.array_equal(cap.pixel_index, np.arange(64 * 48)) and cap.image_width_px == 64
    # the image's corner rays are half a pixel inside the field of view
    corner = cap.points_xyz_m[0]  # pixel (u, v) = (0, 0): top left, looking left and up
    fx = 32 / math.tan(cam.hfov_rad / 2)
    assert corner[1] == pytest.approx(3.0 * 31.5 / fx, abs=1e-5)
    assert corner[2] > 1.0


def test_colours_are_the_hit_faces_colours():
    mesh = _room()
    colors = np.random.default_rng(0).integers(0, 256, size=(len(mesh.faces), 4)).astype(np.uint8)
    mesh.visual.face_colors = colors
    cam = RgbdCamera(mesh, **SMALL, mount_height_m=1.1, tilt_rad=math.radians(-15))
    for pan in (0.0, 1.3, -2.0):
        cap = cam.capture(Pose2D(0.3, -0.2, 0.4), pan)
        assert len(cap) > 0
        assert np.array_equal(cap.colors_rgb, colors[cap.face_index, :3])


@pytest.mark.parametrize(
    "pose", [Pose2D(0.3, -0.2, 0.4), Pose2D(-2.0, 1.5, -2.5), Pose2D(3.9, -3.0, 2.0)]
)
def test_every_point_lies_on_a_surface_within_range_and_field_of_view(pose):
    mesh = _room()
    cam = RgbdCamera(
        mesh,
        width_px=160,
        height_px=120,
        min_range_m=0.5,
        max_range_m=4.0,
        tilt_rad=math.radians(-20),
    )
    caps = cam.observe(pose, 7)
    assert [c.pan_rad for c in caps] == pytest.approx([2 * math.pi * k / 7 for k in range(7)])
    total = 0
    for cap in caps:
        pts = cap.points_xyz_m
        total += len(cap)
        # on the mesh: on the very face Embree reported, and (independently) nearest-surface distance
        assert _on_own_face(mesh, pts, cap.face_index).all()
        sample = pts[:: max(1, len(pts) // 100)].astype(np.float64)
        assert np.max(_distance_to_mesh(mesh, sample)) < 1e-4
        # range and field of view in the camera frame
        q = _camera_frame(cam, pose, cap.pan_rad, pts)
        assert np.all(q[:, 0] >= 0.5 - 1e-5) and np.all(q[:, 0] <= 4.0 + 1e-5)
        assert np.all(np.abs(q[:, 1]) <= q[:, 0] * math.tan(cam.hfov_rad / 2) + 1e-6)
        assert np.all(np.abs(q[:, 2]) <= q[:, 0] * math.tan(cam.vfov_rad / 2) + 1e-6)
        assert np.all(np.diff(cap.pixel_index) > 0)
        assert np.allclose(cap.origin_xyz_m, [pose.x_m, pose.y_m, 1.1])
    assert total > 7 * 160 * 120 * 0.3


def test_occluded_and_too_near_surfaces_are_not_returned():
    front = _box((3.0, 0.0, 1.0), (0.2, 6.0, 6.0), (255, 0, 0))  # covers the whole view
    back = _box((6.0, 0.0, 1.0), (0.2, 2.0, 2.0), (0, 255, 0))
    mesh = _scene(front, back)
    cam = RgbdCamera(mesh, **SMALL, mount_height_m=1.0)
    cap = cam.capture(Pose2D(0.0, 0.0, 0.0), 0.0)
    assert len(cap) == 64 * 48
    assert np.all(cap.face_index < len(front.faces))
    # closer than min range: the near wall is invalid and the wall behind it stays hidden
    cam_near = RgbdCamera(mesh, **SMALL, mount_height_m=1.0, min_range_m=3.5)
    assert len(cam_near.capture(Pose2D(0.0, 0.0, 0.0), 0.0)) == 0
    # farther than max range: nothing
    cam_far = RgbdCamera(mesh, **SMALL, mount_height_m=1.0, max_range_m=2.5)
    assert len(cam_far.capture(Pose2D(0.0, 0.0, 0.0), 0.0)) == 0


def test_pan_turns_counter_clockwise_and_tilt_negative_looks_down():
    floor = _box((0, 0, -0.05), (40, 40, 0.1), (90, 90, 90))
    north = _box((0, 5.0, 1.0), (2.0, 0.2, 2.0), (0, 0, 255))
    mesh = _scene(floor, north)
    north_faces = np.arange(len(floor.faces), len(mesh.faces))
    cam = RgbdCamera(mesh, **SMALL, mount_height_m=1.0, tilt_rad=0.0)
    heading_east = Pose2D(0.0, 0.0, 0.0)
    assert not np.isin(cam.capture(heading_east, 0.0).face_index, north_faces).any()
    looking_north = cam.capture(heading_east, math.pi / 2)
    assert np.isin(looking_north.face_index, north_faces).any()
    # the same by heading instead of pan
    assert np.isin(cam.capture(Pose2D(0.0, 0.0, math.pi / 2), 0.0).face_index, north_faces).any()
    # straight down from 1 m: the floor at depth 1 m right below
    down = RgbdCamera(mesh, **SMALL, mount_height_m=1.0, tilt_rad=-math.pi / 2)
    cap = down.capture(Pose2D(0.0, 0.0, 0.0), 0.0)
    assert len(cap) == 64 * 48
    assert np.allclose(cap.points_xyz_m[:, 2], 0.0, atol=1e-5)
    assert np.abs(cap.points_xyz_m[:, :2]).max() < 1.0
    # slight downward tilt: the bottom image row sees the floor, the top row does not
    tilted = RgbdCamera(mesh, **SMALL, mount_height_m=1.0, tilt_rad=math.radians(-10))
    cap = tilted.capture(Pose2D(0.0, 0.0, 0.0), 0.0)
    rows = cap.pixel_index // 64
    assert rows.max() == 47 and np.all(
        cap.points_xyz_m[rows == 47, 2] == pytest.approx(0.0, abs=1e-5)
    )


def test_from_params_and_bad_arguments():
    mesh = _room()
    cam = RgbdCamera.from_params(mesh, Params())
    assert (cam.width_px, cam.height_px) == (640, 480)
    assert cam.hfov_rad == pytest.approx(math.radians(57)) and cam.tilt_rad == pytest.approx(
        math.radians(-15)
    )
    assert (cam.min_range_m, cam.max_range_m) == (0.5, 8.0)
    with pytest.raises(ValueError, match="min_range_m"):
        RgbdCamera(mesh, min_range_m=3.0, max_range_m=2.0)
    with pytest.raises(ValueError, match="hfov_rad"):
        RgbdCamera(mesh, hfov_rad=4.0)
    with pytest.raises(ValueError, match="pan_positions"):
        cam.observe(Pose2D(0, 0), 0)
    # The camera builds its own Embree scene: trimesh's ray backend on the mesh does not matter.
    slow = _room()
    slow.ray = trimesh.ray.ray_triangle.RayMeshIntersector(slow)
    a = RgbdCamera(slow, width_px=32, height_px=24).capture(Pose2D(0, 0), 0.0)
    b = RgbdCamera(_room(), width_px=32, height_px=24).capture(Pose2D(0, 0), 0.0)
    np.testing.assert_allclose(a.points_xyz_m, b.points_xyz_m)


@pytest.mark.parametrize("threads", [2, 3, 5])
def test_threaded_capture_is_bit_identical_to_single_threaded(threads):
    # Bands of pixel rows cast on the camera's pool must change nothing: same points, colours,
    # faces, pixels, in the same order and dtype (47 rows do not split evenly into 2, 3 or 5 bands).
    mesh = _room()
    single = RgbdCamera(mesh, width_px=40, height_px=47, tilt_rad=-0.3, threads=1)
    pooled = RgbdCamera(mesh, width_px=40, height_px=47, tilt_rad=-0.3, threads=threads)
    pose = Pose2D(0.4, -0.7, 2.2)
    observations = (single.observe(pose, 7), pooled.observe(pose, 7))
    captures = (single.capture(pose, 1.1), pooled.capture(pose, 1.1))
    try:
        for a, b in [*zip(*observations, strict=True), captures]:
            assert len(a) > 0 and a.pan_rad == b.pan_rad
            for field in ("points_xyz_m", "colors_rgb", "face_index", "pixel_index"):
                x, y = getattr(a, field), getattr(b, field)
                assert x.dtype == y.dtype and np.array_equal(x, y), field
                assert not y.flags.writeable
            assert np.all(np.diff(b.pixel_index) > 0)
    finally:
        pooled.close()
    # A closed camera starts its pool again on the next capture.
    assert np.array_equal(pooled.capture(pose, 1.1).points_xyz_m, captures[0].points_xyz_m)
    pooled.close()


def test_threads_must_be_a_positive_integer():
    with pytest.raises(ValueError, match="threads"):
        RgbdCamera(_room(), width_px=8, height_px=6, threads=0)
    with pytest.raises(ValueError, match="threads"):
        RgbdCamera(_room(), width_px=8, height_px=6, threads=1.5)
    assert RgbdCamera(_room(), width_px=8, height_px=6).threads >= 1
