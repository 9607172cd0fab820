"""Building the 3D map in the background while the robot drives on.

An observation (Sec. III-C) takes ``camera_pan_positions`` RGB-D images. The planner needs nothing
from them: it marks what an observation covered with its 2D coverage model, from the pose alone
(III-A). So, as a real robot's mapping pipeline does, the images are added to the
:class:`~planner.mapping.cloud.VoxelCloud` on a worker thread while the planner maps, plans and drives
on. The camera casts on its own threads (Embree releases the GIL); with two CPUs this keeps both busy
through the drives that follow an observation instead of leaving one idle.

The cloud stays deterministic: one worker adds the observations in the order they were taken, so the
cloud is the same voxels and colours, chunk for chunk, as adding them in line. A
:class:`CloudView` names "the cloud after the first k observations"; asking it for its chunks or its
size waits until those k are in. A :class:`~planner.mission.snapshot.Snapshot` holds such a view, so
two runs with the same seed give the same snapshots however the threads were scheduled.

Errors in the worker (a point out of the cloud's range) are raised again by whoever waits for that
observation: by :meth:`CloudView.chunks` and at the latest by :meth:`CloudIntegrator.flush`.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING

from planner.mapping.cloud import VoxelCloud
from planner.mission.snapshot import CloudChunk

if TYPE_CHECKING:
    from planner.sim.camera import DepthCapture


class CloudIntegrator:
    """Adds observations' images to a :class:`VoxelCloud`, in order, on one worker thread.

    Args:
        cloud: the cloud to grow (the integrator alone writes it from now on).
        background: False adds each observation on the caller's thread inside :meth:`submit`
            (the same cloud, only slower; for a caller that wants no threads).
    """

    def __init__(self, cloud: VoxelCloud, background: bool = True) -> None:
        self._cloud = cloud
        self._pool = (
            ThreadPoolExecutor(1, thread_name_prefix="cloud-integrator") if background else None
        )
        self._batches: list[Future] = []
        # After observation i: (chunks, points) of the cloud; filled by the worker.
        self._after: list[tuple[int, int]] = []
        self._busy_s = 0.0

    @property
    def cloud(self) -> VoxelCloud:
        """The whole cloud, every submitted observation in (waits for them)."""
        self.flush()
        return self._cloud

    @property
    def busy_s(self) -> float:
        """Wall seconds the integrator spent so far: waiting for images and adding them."""
        return self._busy_s

    @property
    def points_integrated(self) -> int:
        """Voxels in the cloud right now, without waiting (for progress displays only: it depends
        on how far the worker got)."""
        return len(self._cloud)

    def submit(self, images: Iterable[DepthCapture]) -> CloudView:
        """Queue one observation's images (an iterator may still be casting them); returns the view
        of the cloud with this observation in. Called from one thread (the mission's)."""
        if self._pool is None:
            future: Future = Future()
            try:
                self._add(images)
                future.set_result(None)
            except Exception as exc:  # kept for the waiter, like the worker's
                future.set_exception(exc)
        else:
            future = self._pool.submit(self._add, images)
        self._batches.append(future)
        return CloudView(self, len(self._batches))

    def view(self) -> CloudView:
        """The cloud with every observation submitted so far."""
        return CloudView(self, len(self._batches))

    def flush(self) -> None:
        """Wait until every submitted observation is in; raises the first worker error."""
        self.wait(len(self._batches))

    def wait(self, batches: int) -> tuple[int, int]:
        """Wait for the first ``batches`` observations; returns ``(chunks, points)`` after them."""
        if batches == 0:
            return 0, 0
        for future in self._batches[:batches]:
            future.result()
        return self._after[batches - 1]

    def ready(self, batches: int) -> bool:
        """Whether the first ``batches`` observations are in (never waits)."""
        return batches == 0 or self._batches[batches - 1].done()

    def chunks(self, count: int) -> tuple[CloudChunk, ...]:
        """The first ``count`` chunks (they are immutable and never change once made)."""
        return self._cloud.chunks[:count]

    def close(self) -> None:
        """Finish the queued observations and stop the worker (a later submit is an error)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    def _add(self, images: Iterable[DepthCapture]) -> None:
        t0 = time.perf_counter()
        try:
            for image in images:
                self._cloud.add(
                    image.points_xyz_m, image.colors_rgb, row_stride=image.image_width_px
                )
        finally:
            # One worker adds the observations in order: this is entry len(self._after).
            self._after.append((len(self._cloud.chunks), len(self._cloud)))
            self._busy_s += time.perf_counter() - t0


class CloudView:
    """The 3D cloud after the first ``batches`` observations of a mission, as a snapshot sees it.

    Cheap to make and to keep; reading it waits (only) until those observations are in.
    """

    __slots__ = ("_integrator", "batches")

    def __init__(self, integrator: CloudIntegrator | None, batches: int) -> None:
        self._integrator = integrator
        self.batches = int(batches)

    @classmethod
    def empty(cls) -> CloudView:
        """The cloud before any observation."""
        return cls(None, 0)

    @property
    def ready(self) -> bool:
        """Whether reading the view would return at once."""
        return self._integrator is None or self._integrator.ready(self.batches)

    def chunks(self) -> tuple[CloudChunk, ...]:
        """Every chunk of the cloud after those observations, oldest first (waits for them)."""
        if self._integrator is None:
            return ()
        count, _ = self._integrator.wait(self.batches)
        return self._integrator.chunks(count)

    def points(self) -> int:
        """Number of voxels (points) in the cloud after those observations (waits for them)."""
        if self._integrator is None:
            return 0
        return self._integrator.wait(self.batches)[1]

    def __copy__(self) -> CloudView:
        return self  # a handle that never changes: copies are the same view

    def __deepcopy__(self, memo: dict) -> CloudView:
        return self

    def __repr__(self) -> str:
        return f"CloudView(observations={self.batches}, ready={self.ready})"


__all__ = ["CloudIntegrator", "CloudView"]
