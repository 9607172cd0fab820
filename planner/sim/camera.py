"""The robot's RGB-D camera (the paper's Kinect), rendered by ray casting the world mesh with Embree.

The paper builds its 3D map from Kinect images taken at the observation viewpoints: depth range
0.5-8 m, 57 degrees horizontal field of view, seven pan positions per viewpoint (Sec. II-C-2, III-C).
This module produces those images as coloured points in the world frame: one ray per pixel is cast
into the scene mesh with Embree (embreex, called directly), the first triangle hit gives the point
(exact ray-plane intersection with that triangle) and its colour (the face's colour), and a pixel is
kept only when its depth lies in ``[min_range_m, max_range_m]``. Depth is measured along the optical
axis, as a Kinect reports it (not along the ray). Noise, lens distortion and the IR/RGB baseline are
not simulated.

Frames and conventions:

- World frame: x east, y north, z up, metres (``planner.grid``).
- Camera body frame C (right-handed): x along the optical axis, y to the image's left, z to the
  image's top. At pan 0 and tilt 0, C is the robot's frame lifted to ``mount_height_m``: the camera
  looks along the robot's heading (+x of the robot), z up. The optical centre sits above the robot's
  centre (the mount's horizontal offset is ignored).
- Orientation: ``world_R_C = Rz(theta + pan) @ Ry(-tilt)``. Pan turns the camera counter-clockwise
  (seen from above) about +z; tilt pitches it, negative tilt looks down (the optical axis is
  ``(cos tilt, 0, sin tilt)`` in the robot's frame before panning).
- Pixels: ``(u, v)`` with u to the right (columns, 0..W-1) and v down (rows, 0..H-1), pixel centres at
  ``+0.5``, principal point at the image centre, focal lengths ``fx = (W/2) / tan(hfov/2)`` and
  ``fy = (H/2) / tan(vfov/2)``. Pixel ``(u, v)`` looks along ``(1, -(u + 0.5 - W/2)/fx,
  -(v + 0.5 - H/2)/fy)`` in C. (The usual ROS optical frame has z forward, x right, y down:
  ``x_opt = -y_C``, ``y_opt = -z_C``, ``z_opt = x_C``.)
- An observation (:meth:`RgbdCamera.observe`) takes ``pan_positions`` images at pans
  ``2 pi k / pan_positions`` for k = 0, 1, ..., starting at the robot's heading and turning
  counter-clockwise.

Threads: Embree's query releases the GIL, and so do numpy's loops over large arrays, so an image is
cast as ``threads`` contiguous bands of pixel rows on a small thread pool the camera owns (an
observation queues the bands of all its pans at once, and :meth:`RgbdCamera.observe_stream` hands out
each image as soon as it is cast, so the caller can use it while the pool casts the next). Every pixel is computed by the same
expressions whichever band it is in, and the bands are concatenated in pixel order, so the result is
bit-identical to a single-threaded capture (``threads=1``, which uses no pool).
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import trimesh

from planner.params import Params
from planner.sim.world import Pose2D


@dataclass(frozen=True)
class DepthCapture:
    """The valid pixels of one RGB-D image, as coloured world points. Arrays are read-only.

    Attributes:
        points_xyz_m: (N, 3) float32 surface points, world frame, metres.
        colors_rgb: (N, 3) uint8 colour of the face each point lies on.
        face_index: (N,) int64 index into the mesh's faces of the face hit.
        pixel_index: (N,) int64 row-major pixel ``v * width_px + u`` of each point.
        origin_xyz_m: (3,) float64 optical centre, world frame, metres.
        pose: the robot pose the image was taken from.
        pan_rad: the camera's pan relative to the robot's heading.
        image_width_px: the image's width (``pixel_index // image_width_px`` is the row); pass it
            as ``row_stride`` to :meth:`planner.mapping.cloud.VoxelCloud.add` for a faster add.
    """

    points_xyz_m: np.ndarray
    colors_rgb: np.ndarray
    face_index: np.ndarray
    pixel_index: np.ndarray
    origin_xyz_m: np.ndarray
    pose: Pose2D
    pan_rad: float
    image_width_px: int

    def __len__(self) -> int:
        return int(self.face_index.shape[0])


class RgbdCamera:
    """A pinhole RGB-D camera on a pan unit, rendering ``mesh`` with Embree.

    The Embree intersector, the per-pixel ray directions and the per-face tables are built once here
    (so the mesh must not change afterwards); each capture only rotates the directions (a yaw about
    z), casts, and keeps the hits within the depth range.

    Args:
        mesh: the world mesh, world frame, metres, per-face colours in ``mesh.visual.face_colors``.
        width_px, height_px: image size.
        hfov_rad, vfov_rad: horizontal and vertical fields of view, in (0, pi).
        min_range_m, max_range_m: valid depth range along the optical axis, 0 <= min < max.
        mount_height_m: height of the optical centre above the floor (z = 0).
        tilt_rad: pitch, in [-pi/2, pi/2]; negative looks down.
        threads: worker threads that cast one image's pixel bands (see the module docstring);
            None: the CPUs this process may run on, at most ``MAX_THREADS``. 1 casts on the caller's
            thread. Only speed depends on it.
    Raises:
        ValueError: for a bad argument, or when embreex (Embree) is not installed.
    """

    def __init__(
        self,
        mesh: trimesh.Trimesh,
        width_px: int = 640,
        height_px: int = 480,
        hfov_rad: float = math.radians(57.0),
        vfov_rad: float = math.radians(43.0),
        min_range_m: float = 0.5,
        max_range_m: float = 8.0,
        mount_height_m: float = 1.1,
        tilt_rad: float = 0.0,
        threads: int | None = None,
    ) -> None:
        if threads is None:
            threads = default_threads()
        if int(threads) != threads or threads < 1:
            raise ValueError(f"threads must be a positive integer, got {threads}")
        if (
            int(width_px) != width_px
            or width_px < 1
            or int(height_px) != height_px
            or height_px < 1
        ):
            raise ValueError(f"image size must be positive integers, got {width_px}x{height_px}")
        for name, fov in (("hfov_rad", hfov_rad), ("vfov_rad", vfov_rad)):
            if not (0.0 < fov < math.pi):
                raise ValueError(f"{name} must be in (0, pi), got {fov}")
        if not (0.0 <= min_range_m < max_range_m and math.isfinite(max_range_m)):
            raise ValueError(
                f"need 0 <= min_range_m < max_range_m, got {min_range_m}, {max_range_m}"
            )
        if not math.isfinite(mount_height_m):
            raise ValueError(f"mount_height_m must be finite, got {mount_height_m}")
        if not (-math.pi / 2 <= tilt_rad <= math.pi / 2):
            raise ValueError(f"tilt_rad must be in [-pi/2, pi/2], got {tilt_rad}")
        if len(mesh.faces) == 0:
            raise ValueError("mesh has no faces")
        try:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh
        except ImportError as exc:  # pragma: no cover - embreex is a dependency
            raise ValueError("the RGB-D camera needs Embree: install embreex") from exc
        self.mesh = mesh
        self.width_px = int(width_px)
        self.height_px = int(height_px)
        self.hfov_rad = float(hfov_rad)
        self.vfov_rad = float(vfov_rad)
        self.min_range_m = float(min_range_m)
        self.max_range_m = float(max_range_m)
        self.mount_height_m = float(mount_height_m)
        self.tilt_rad = float(tilt_rad)
        self.threads = int(threads)
        # Pixel bands [start, stop) of one image, one per thread, whole image rows each.
        row_cuts = np.linspace(0, self.height_px, min(self.threads, self.height_px) + 1)
        cuts = np.round(row_cuts).astype(int) * self.width_px
        self._bands = [(int(a), int(b)) for a, b in itertools.pairwise(cuts) if b > a]
        # The executor starts its threads on the first threaded capture: a camera that never
        # captures owns none.
        self._pool = self._new_pool()
        # Embree directly (trimesh's wrapper re-normalises and copies every ray, ~40% of a cast):
        # float32 vertices shifted to the mesh's lower corner, as trimesh does, for precision.
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        #: (3,) float64 world-frame offset of Embree's coordinates (Embree point = world - shift).
        self.embree_shift_m = vertices.min(axis=0)
        #: The Embree scene of ``mesh``: ``embree_scene.run(origins, directions)`` with float32
        #: (N, 3) arrays in shifted coordinates and unit directions gives the first face hit, -1 none.
        self.embree_scene = rtcore_scene.EmbreeScene()
        TriangleMesh(
            scene=self.embree_scene,
            vertices=(vertices - self.embree_shift_m).astype(np.float32),
            indices=np.asarray(mesh.faces, dtype=np.int32),
        )
        # Build Embree's BVH now, not inside the first capture.
        self.embree_scene.run(np.zeros((1, 3), np.float32), np.array([[1.0, 0.0, 0.0]], np.float32))

        fx = (width_px / 2) / math.tan(hfov_rad / 2)
        fy = (height_px / 2) / math.tan(vfov_rad / 2)
        u = (np.arange(width_px) + 0.5 - width_px / 2) / fx
        v = (np.arange(height_px) + 0.5 - height_px / 2) / fy
        dirs_c = np.empty((height_px, width_px, 3), dtype=np.float64)
        dirs_c[..., 0] = 1.0
        dirs_c[..., 1] = -u[None, :]
        dirs_c[..., 2] = -v[:, None]
        dirs_c = dirs_c.reshape(-1, 3)
        dirs_c /= np.linalg.norm(dirs_c, axis=1, keepdims=True)
        # (P,) distance along each pixel's unit ray at which its depth (the optical-axis component)
        # reaches the minimum and the maximum range.
        self._min_dist_m = min_range_m / dirs_c[:, 0]
        self._max_dist_m = max_range_m / dirs_c[:, 0]
        # Tilt is fixed, so the rays are pitched once here, in the "yaw frame" Y = Rz(yaw)^T world.
        # Each capture only yaws them; per-face quantities are yawed back instead (F << H*W).
        ct, st = math.cos(tilt_rad), math.sin(tilt_rad)
        pitched = np.empty_like(dirs_c)
        pitched[:, 0] = ct * dirs_c[:, 0] - st * dirs_c[:, 2]
        pitched[:, 1] = dirs_c[:, 1]
        pitched[:, 2] = st * dirs_c[:, 0] + ct * dirs_c[:, 2]
        self._dirs_yaw_frame = pitched.astype(np.float32)
        #: (3, P) float64 the same, one contiguous row per axis for fast per-hit gathers.
        self._dirs_yaw_frame_axes = np.ascontiguousarray(pitched.T)
        # Per-face planes n . p = c (for the exact hit point) and colours, in tables with one extra
        # last entry standing for "no hit" (face index -1): a zero normal and a NaN plane offset
        # make its distance NaN.
        n_faces = len(mesh.faces)
        normals = np.zeros((n_faces + 1, 3))
        normals[:n_faces] = mesh.face_normals
        #: (3, F+1) float64 face normals, one contiguous row per axis.
        self._face_normal_axes = np.ascontiguousarray(normals.T)
        #: (F+1,) float64 plane offsets n . p of each face.
        self._face_offsets = np.full(n_faces + 1, np.nan)
        self._face_offsets[:n_faces] = np.einsum(
            "ij,ij->i", normals[:n_faces], mesh.triangles[:, 0, :]
        )
        #: (F+1, 3) uint8 face colours.
        self._face_rgb = np.zeros((n_faces + 1, 3), dtype=np.uint8)
        self._face_rgb[:n_faces] = np.asarray(mesh.visual.face_colors)[:, :3]

    @classmethod
    def from_params(
        cls, mesh: trimesh.Trimesh, params: Params, threads: int | None = None
    ) -> RgbdCamera:
        """The camera of ``params`` (``camera_*`` and ``depth_*`` fields); ``threads`` as in the
        constructor."""
        return cls(
            mesh,
            width_px=params.camera_width_px,
            height_px=params.camera_height_px,
            hfov_rad=math.radians(params.camera_hfov_deg),
            vfov_rad=math.radians(params.camera_vfov_deg),
            min_range_m=params.depth_min_range_m,
            max_range_m=params.depth_max_range_m,
            mount_height_m=params.camera_mount_height_m,
            tilt_rad=math.radians(params.camera_tilt_deg),
            threads=threads,
        )

    @property
    def pixel_count(self) -> int:
        return self.width_px * self.height_px

    def rotation(self, pose: Pose2D, pan_rad: float) -> np.ndarray:
        """(3, 3) float64 ``world_R_C`` for the robot at ``pose`` with the camera at ``pan_rad``."""
        yaw = pose.theta_rad + pan_rad
        cy, sy = math.cos(yaw), math.sin(yaw)
        ct, st = math.cos(self.tilt_rad), math.sin(self.tilt_rad)
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[ct, 0.0, -st], [0.0, 1.0, 0.0], [st, 0.0, ct]])
        return rz @ ry

    def ray_directions(self, pose: Pose2D, pan_rad: float) -> np.ndarray:
        """(H*W, 3) float32 unit ray direction of every pixel (row-major), world frame."""
        yaw = pose.theta_rad + pan_rad
        return self._yawed_directions(math.cos(yaw), math.sin(yaw), 0, self.pixel_count)

    def embree_origins(self, origin_xyz_m: np.ndarray) -> np.ndarray:
        """(H*W, 3) float32 copies of one world-frame origin in Embree's shifted coordinates."""
        return self._embree_origins(origin_xyz_m, self.pixel_count)

    def _yawed_directions(self, c: float, s: float, start: int, stop: int) -> np.ndarray:
        """(stop - start, 3) float32 world-frame directions of pixels ``start..stop-1`` at the yaw
        with cosine ``c`` and sine ``s``."""
        c32, s32 = np.float32(c), np.float32(s)
        # Element-wise on purpose: a (P, 3) @ (3, 3) matmul goes to a multi-threaded BLAS, which on a
        # busy machine was measured 50x slower than these few passes.
        p = self._dirs_yaw_frame[start:stop]
        dirs = np.empty_like(p)
        np.multiply(p[:, 0], c32, out=dirs[:, 0])
        dirs[:, 0] -= s32 * p[:, 1]
        np.multiply(p[:, 0], s32, out=dirs[:, 1])
        dirs[:, 1] += c32 * p[:, 1]
        dirs[:, 2] = p[:, 2]
        return dirs

    def _embree_origins(self, origin_xyz_m: np.ndarray, count: int) -> np.ndarray:
        origins = np.empty((count, 3), dtype=np.float32)
        origins[:] = (np.asarray(origin_xyz_m, dtype=np.float64) - self.embree_shift_m).astype(
            np.float32
        )
        return origins

    def origin(self, pose: Pose2D) -> np.ndarray:
        """(3,) float64 optical centre for the robot at ``pose``, world frame, metres."""
        return np.array([pose.x_m, pose.y_m, self.mount_height_m])

    def capture(self, pose: Pose2D, pan_rad: float) -> DepthCapture:
        """One RGB-D image from the robot at ``pose`` with the camera panned to ``pan_rad``.

        Returns:
            The pixels whose first hit lies within the depth range, in row-major pixel order.
        """
        return self._cast_images(pose, [float(pan_rad)])[0]

    def observe(self, pose: Pose2D, pan_positions: int) -> list[DepthCapture]:
        """One observation: ``pan_positions`` images at pans ``2 pi k / pan_positions``, k = 0, 1, ...

        Starts at the robot's heading (pan 0) and turns counter-clockwise (see the module docstring).
        """
        return list(self.observe_stream(pose, pan_positions))

    def observe_stream(self, pose: Pose2D, pan_positions: int) -> Iterator[DepthCapture]:
        """:meth:`observe` image by image: every image is queued on the pool now, and the iterator
        yields each one, in pan order, as soon as its bands are cast.

        So a caller can use one image (add it to a cloud) while the pool casts the next ones; the
        images are the same as :meth:`observe`'s, bit for bit.
        """
        if int(pan_positions) != pan_positions or pan_positions < 1:
            raise ValueError(f"pan_positions must be a positive integer, got {pan_positions}")
        return self._stream_images(
            pose, [2.0 * math.pi * k / pan_positions for k in range(int(pan_positions))]
        )

    def close(self) -> None:
        """Stop the worker threads (a later capture starts new ones)."""
        pool, self._pool = self._pool, self._new_pool()
        if pool is not None:
            pool.shutdown(wait=True)

    def _cast_images(self, pose: Pose2D, pans_rad: list[float]) -> list[DepthCapture]:
        """The images at ``pans_rad``, every band of every image queued on the pool at once."""
        return list(self._stream_images(pose, pans_rad))

    def _stream_images(self, pose: Pose2D, pans_rad: list[float]) -> Iterator[DepthCapture]:
        """Queue every band of every image at ``pans_rad`` on the pool now; the iterator yields the
        images in order as their bands complete (on the caller's thread without a pool)."""
        origin = self.origin(pose)
        tables = [self._face_tables(origin, pose.theta_rad + pan) for pan in pans_rad]
        pool = self._pool
        if pool is None or len(pans_rad) * len(self._bands) == 1:
            pending = [
                [(lambda t=table, b=band: self._cast_band(origin, t, b)) for band in self._bands]
                for table in tables
            ]
        else:
            pending = [
                [pool.submit(self._cast_band, origin, table, band).result for band in self._bands]
                for table in tables
            ]
        return self._assembled(origin, pose, pans_rad, pending)

    def _assembled(
        self, origin: np.ndarray, pose: Pose2D, pans_rad: list[float], pending: list[list]
    ) -> Iterator[DepthCapture]:
        """Each image from its bands' results (``pending[i]``: one callable per band), in order."""
        for pan, bands in zip(pans_rad, pending, strict=True):
            parts = [get() for get in bands]
            if len(parts) == 1:
                points, colors, face, pix = parts[0]
            else:
                points, colors, face, pix = (
                    np.concatenate(column) for column in zip(*parts, strict=True)
                )
            own_origin = origin.copy()
            for array in (points, colors, face, pix, own_origin):
                array.flags.writeable = False
            yield DepthCapture(points, colors, face, pix, own_origin, pose, pan, self.width_px)

    def _new_pool(self) -> ThreadPoolExecutor | None:
        if self.threads == 1:
            return None
        return ThreadPoolExecutor(self.threads, thread_name_prefix="rgbd-camera")

    def _face_tables(self, origin: np.ndarray, yaw: float) -> tuple:
        """Per-face quantities of one image (yaw ``yaw``, optical centre ``origin``), shared by its
        bands: ``(c, s, plane_gap, along_x, along_y)`` (see :meth:`_cast_band`)."""
        c, s = math.cos(yaw), math.sin(yaw)
        nx, ny, nz = self._face_normal_axes
        plane_gap = self._face_offsets - (nx * origin[0] + ny * origin[1] + nz * origin[2])
        return c, s, plane_gap, c * nx + s * ny, c * ny - s * nx

    def _cast_band(
        self, origin: np.ndarray, tables: tuple, band: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Cast the pixels ``band = (start, stop)`` (row-major) of one image.

        Returns:
            ``(points, colors, face, pix)`` of the band's pixels within the depth range: (n, 3)
            float32 world points, (n, 3) uint8 colours, (n,) int64 faces, (n,) int64 pixel indices.
        """
        c, s, plane_gap, along_x, along_y = tables
        start, stop = band
        dirs = self._yawed_directions(c, s, start, stop)
        origins = self._embree_origins(origin, stop - start)
        # Face index per pixel; -1 (no hit) selects the extra last entry of the per-face tables.
        face = self.embree_scene.run(origins, dirs).astype(np.intp)

        # Exact distance along each ray to the plane of the face Embree reported:
        # t = (c_f - n_f . o) / (n_f . d). With d = Rz(yaw) d_Y, n_f . d = (Rz^T n_f) . d_Y, so only
        # the F face normals are rotated and the per-pixel directions come from the fixed table.
        # Everything runs over all pixels with gathers from the small per-face tables only; a pixel
        # without a hit gets a NaN distance, which the range test drops.
        dy0, dy1, dy2 = self._dirs_yaw_frame_axes[:, start:stop]
        denom = along_x.take(face)
        denom *= dy0
        denom += along_y.take(face) * dy1
        denom += self._face_normal_axes[2].take(face) * dy2
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = plane_gap.take(face) / denom
        # Depth along the optical axis is dist * (optical-axis component of the ray): compare dist
        # with the per-pixel distance bounds instead of forming the depth.
        with np.errstate(invalid="ignore"):
            ok = (dist >= self._min_dist_m[start:stop]) & (dist <= self._max_dist_m[start:stop])
        pix = np.flatnonzero(ok)
        face, dist = face[ok], dist[ok]

        points = dirs.take(pix, axis=0)
        points *= dist.astype(np.float32)[:, None]
        points += origin.astype(np.float32)
        colors = self._face_rgb.take(face, axis=0)
        pix += start
        return points, colors, face.astype(np.int64, copy=False), pix.astype(np.int64, copy=False)


#: Upper bound of the default thread count: past a few threads the bands get too small to pay.
MAX_THREADS = 4


def default_threads() -> int:
    """The camera's default thread count: the CPUs this process may use, at most ``MAX_THREADS``."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(MAX_THREADS, cpus))
