"""The one thread that owns and steps the mission's Session.

Everything that wants to change the mission (viser callbacks on viser's thread pool, FastAPI handlers
on uvicorn's) builds a command and hands it to :meth:`Runner.submit` or :meth:`Runner.call`; only the
runner thread touches the :class:`planner.mission.session.Session`. Between steps the thread drains
its queue, then, when running, advances the session by one planner event and publishes the new
:class:`Published` state to every subscriber (the viser scene and GUI adapters), in its own thread.

Pacing: a speed factor of ``f`` means ``f`` simulated seconds per wall second. A step that advanced the
simulated clock by ``dt_s`` is followed by a wait of ``dt_s / f`` before the next one (less the time
the step itself took), so the live view runs at a steady multiple of real time when the planner is
fast enough, and as fast as it can otherwise.

The Table I comparison runs in a :class:`CompareJob` thread with Sessions of its own, so the live
mission keeps going while it runs.
"""

from __future__ import annotations

import logging
import queue
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from planner.errors import VantageError
from planner.mission.commands import SetParams
from planner.mission.snapshot import Snapshot
from planner.params import Params
from planner.sim.world import World

log = logging.getLogger(__name__)

Strategy = Literal["integrated", "separate"]
STRATEGIES: tuple[Strategy, ...] = ("integrated", "separate")

#: Bounds of the speed factor (simulated seconds per wall second).
SPEED_FACTOR_MIN = 0.1
SPEED_FACTOR_MAX = 10000.0


# --- commands the runner understands (the Session's own SetParams is forwarded) ----------------------


@dataclass(frozen=True)
class StepOnce:
    """Advance to the next planner event, then stay paused."""


@dataclass(frozen=True)
class RunMission:
    """Keep stepping, paced by the speed factor, until paused or the mission ends."""


@dataclass(frozen=True)
class PauseMission:
    """Stop stepping after the current step."""


@dataclass(frozen=True)
class SetSpeed:
    """Set the speed factor: simulated seconds per wall second."""

    factor: float


@dataclass(frozen=True)
class ResetMission:
    """Start a new mission; fields left None keep the current world, strategy, seed or params.

    ``world`` is a bundled world's name or a path to a world file (YAML world, ROS map YAML,
    HouseExpo JSON); it is loaded on the runner thread.
    """

    world: str | None = None
    strategy: Strategy | None = None
    seed: int | None = None
    params: Params | None = None


@dataclass(frozen=True)
class ExportArtifacts:
    """Write the current mission's artifacts (metrics.json, trajectory.csv, ...); replies with the folder."""


@dataclass(frozen=True)
class ReadMetrics:
    """Compute metrics.json's content for the current snapshot (it reads the session); replies a dict."""


RunnerCommand = (
    StepOnce
    | RunMission
    | PauseMission
    | SetSpeed
    | ResetMission
    | SetParams
    | ExportArtifacts
    | ReadMetrics
)


@dataclass(frozen=True)
class Published:
    """What subscribers receive after every change: the latest snapshot and how the runner is set.

    Attributes:
        snapshot: the session's latest snapshot.
        generation: 0 for the first mission, +1 per reset; a new generation means a new world, an
            empty cloud and a new trail.
        world_mesh: the world's trimesh (face colours) for the translucent scene mesh; the same
            object for every publication of a generation.
        world_ref: the name or path the world was loaded from.
        running: whether the runner is stepping on its own.
        speed_factor: simulated seconds per wall second.
        requested_params: the parameters the next replan will use (the snapshot's params plus
            changes submitted since).
    """

    snapshot: Snapshot
    generation: int
    world_mesh: Any
    world_ref: str
    running: bool
    speed_factor: float
    requested_params: Params

    @property
    def pending_params(self) -> tuple[str, ...]:
        """Names whose requested value the session has not applied yet."""
        applied = self.snapshot.params
        return tuple(
            name
            for name in type(applied).model_fields
            if getattr(applied, name) != getattr(self.requested_params, name)
        )


@dataclass(frozen=True)
class MissionSpec:
    """The mission to start with."""

    world: str = "env_a"
    strategy: Strategy = "integrated"
    seed: int = 0
    params: Params = field(default_factory=Params)


Subscriber = Callable[[Published], None]


@dataclass
class _Envelope:
    command: RunnerCommand
    reply: Future | None


class Runner:
    """Owns one Session on one thread; everything else talks to it through commands.

    Args:
        session_factory: builds the Session (the real one; tests may pass another with its API).
        world_loader: name or path -> World (``planner.sim.loaders.load_world``).
        spec: the first mission.
        speed_factor: initial simulated seconds per wall second.
    """

    def __init__(
        self,
        session_factory: Callable[[], Any],
        world_loader: Callable[[str], World],
        spec: MissionSpec,
        speed_factor: float = 25.0,
    ) -> None:
        self._session_factory = session_factory
        self._world_loader = world_loader
        self._spec = spec
        self._speed = _check_speed(speed_factor)
        self._queue: queue.Queue[_Envelope | None] = queue.Queue()
        self._subscribers: list[Subscriber] = []
        self._subscribers_lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._published: Published | None = None
        self._artifact_root = Path(tempfile.mkdtemp(prefix="vantage-artifacts-"))
        # Owned by the runner thread only:
        self._session: Any = None
        self._running = False
        self._generation = -1
        self._world_ref = spec.world
        self._world: World | None = None
        self._requested: Params = spec.params
        self._next_step_wall_s = 0.0
        # keyed by the snapshot object itself: a new snapshot (a step, applied params) invalidates
        self._exported: tuple[Snapshot, Path] | None = None
        self._metrics_cache: tuple[Snapshot, dict] | None = None

    # --- life cycle -------------------------------------------------------------------------------

    def start(self, timeout_s: float = 120.0) -> Published:
        """Start the thread and wait for the first mission's reset; its errors are raised here."""
        if self._thread is not None:
            raise RuntimeError("runner already started")
        self._thread = threading.Thread(target=self._loop, name="vantage-runner", daemon=True)
        self._thread.start()
        first = ResetMission(
            world=self._spec.world,
            strategy=self._spec.strategy,
            seed=self._spec.seed,
            params=self._spec.params,
        )
        try:
            self.call(first, timeout_s=timeout_s)
        except BaseException:
            self.stop()
            raise
        assert self._published is not None
        return self._published

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the thread (after its current step) and remove the artifact folder."""
        self._stop.set()
        self._queue.put(None)
        if self._thread is not None:
            self._thread.join(timeout_s)
        shutil.rmtree(self._artifact_root, ignore_errors=True)

    # --- the thread-safe surface -----------------------------------------------------------------

    def submit(self, command: RunnerCommand) -> None:
        """Queue a command; it is applied between steps. Never blocks."""
        self._queue.put(_Envelope(command, None))

    def request(self, command: RunnerCommand) -> Future:
        """Queue a command and return a Future of its result; never blocks (for GUI callbacks)."""
        reply: Future = Future()
        self._queue.put(_Envelope(command, reply))
        return reply

    def call(self, command: RunnerCommand, timeout_s: float = 60.0) -> Any:
        """Queue a command and wait for its result (a Published, or a Path for ExportArtifacts).

        Raises the command's error (e.g. a VantageError for a world that does not load) in the
        caller's thread, and TimeoutError when the runner did not answer in time.
        """
        return self.request(command).result(timeout=timeout_s)

    def subscribe(self, subscriber: Subscriber) -> Callable[[], None]:
        """Call ``subscriber(published)`` on the runner thread after every change; returns an unsubscribe.

        The subscriber is called once at once with the latest state, so a late subscriber (a new
        adapter) starts from the current mission.
        """
        with self._subscribers_lock:
            self._subscribers.append(subscriber)
        latest = self._published
        if latest is not None:
            self.submit(_Republish(subscriber))

        def unsubscribe() -> None:
            with self._subscribers_lock:
                if subscriber in self._subscribers:
                    self._subscribers.remove(subscriber)

        return unsubscribe

    @property
    def published(self) -> Published:
        """The latest published state (immutable; safe to read from any thread)."""
        if self._published is None:
            raise RuntimeError("runner not started")
        return self._published

    @property
    def snapshot(self) -> Snapshot:
        return self.published.snapshot

    def validate_params(self, updates: dict[str, Any]) -> Params:
        """The requested params with ``updates`` applied; raises ParamError naming a bad name or value.

        Pure (works on immutable Params): used by handlers to refuse bad input before queueing.
        """
        return self.published.requested_params.with_updates(updates)

    # --- the runner thread -----------------------------------------------------------------------

    def _loop(self) -> None:
        while not self._stop.is_set():
            envelope = self._next_envelope()
            if envelope is None:
                if self._stop.is_set():
                    break
                if self._due():
                    self._advance()
                continue
            self._handle(envelope)

    def _next_envelope(self) -> _Envelope | None:
        """The next queued command, waiting at most until the next paced step is due."""
        if self._running and self._session is not None:
            wait_s = max(0.0, self._next_step_wall_s - time.monotonic())
            try:
                return self._queue.get(timeout=wait_s) if wait_s > 0 else self._queue.get_nowait()
            except queue.Empty:
                return None
        return self._queue.get()

    def _due(self) -> bool:
        return (
            self._running
            and self._session is not None
            and time.monotonic() >= self._next_step_wall_s
        )

    def _handle(self, envelope: _Envelope) -> None:
        command, reply = envelope.command, envelope.reply
        try:
            result = self._apply(command)
        except Exception as exc:  # the error belongs to the caller; the runner goes on
            if reply is not None:
                reply.set_exception(exc)
            elif isinstance(exc, VantageError):
                log.warning("command %s refused: %s", type(command).__name__, exc)
            else:
                log.exception("command %s failed", type(command).__name__)
            return
        if reply is not None:
            reply.set_result(result)

    def _apply(self, command: Any) -> Any:
        if isinstance(command, _Republish):
            if self._published is not None:
                self._call_subscriber(command.subscriber, self._published)
            return None
        if isinstance(command, ResetMission):
            return self._reset(command)
        if self._session is None:
            raise RuntimeError("no mission: the first reset failed")
        if isinstance(command, StepOnce):
            self._running = False
            self._step()
            return self._published
        if isinstance(command, RunMission):
            self._running = not self._session.snapshot.done
            self._next_step_wall_s = time.monotonic()
            return self._publish()
        if isinstance(command, PauseMission):
            self._running = False
            return self._publish()
        if isinstance(command, SetSpeed):
            self._speed = _check_speed(command.factor)
            # the pending wait was computed with the old factor: step soon and re-pace from there
            self._next_step_wall_s = min(self._next_step_wall_s, time.monotonic() + 0.05)
            return self._publish()
        if isinstance(command, SetParams):
            self._requested = self._requested.with_updates(command.updates)
            self._session.submit(command)
            return self._publish()
        if isinstance(command, ExportArtifacts):
            return self._export()
        if isinstance(command, ReadMetrics):
            return self._metrics()
        raise TypeError(f"unknown runner command {command!r}")

    def _reset(self, command: ResetMission) -> Published:
        world_ref = command.world if command.world is not None else self._world_ref
        world = (
            self._world
            if (command.world is None and self._world is not None)
            else self._world_loader(world_ref)
        )
        last = self._session.snapshot if self._session is not None else None
        strategy = command.strategy or (last.strategy if last is not None else self._spec.strategy)
        if strategy not in STRATEGIES:
            raise VantageError(
                f"unknown strategy {strategy!r}; choose one of {', '.join(STRATEGIES)}"
            )
        seed = (
            command.seed
            if command.seed is not None
            else (last.seed if last is not None else self._spec.seed)
        )
        params = command.params or self._requested
        session = self._session if self._session is not None else self._session_factory()
        session.reset(world, params, int(seed), strategy)
        self._session = session
        self._world, self._world_ref = world, world_ref
        self._requested = params
        self._generation += 1
        self._running = False
        return self._publish()

    def _step(self) -> None:
        before = self._session.snapshot
        if before.done:
            self._running = False
            self._publish()
            return
        started = time.monotonic()
        after = self._session.step()
        if after.done:
            self._running = False
        dt_s = max(0.0, after.metrics.t_s - before.metrics.t_s)
        self._next_step_wall_s = started + dt_s / self._speed
        self._publish()

    def _advance(self) -> None:
        try:
            self._step()
        except Exception:
            # A planner failure must not kill the thread that serves every client: stop and report.
            self._running = False
            log.exception("session step failed; mission paused")
            self._publish()

    def _publish(self) -> Published:
        session = self._session
        published = Published(
            snapshot=session.snapshot,
            generation=self._generation,
            world_mesh=session.scene.mesh,
            world_ref=self._world_ref,
            running=self._running,
            speed_factor=self._speed,
            requested_params=self._requested,
        )
        self._published = published
        with self._subscribers_lock:
            subscribers = list(self._subscribers)
        for subscriber in subscribers:
            self._call_subscriber(subscriber, published)
        return published

    @staticmethod
    def _call_subscriber(subscriber: Subscriber, published: Published) -> None:
        try:
            subscriber(published)
        except Exception:
            log.exception("subscriber %r failed", subscriber)

    def _metrics(self) -> dict:
        from planner.mission.artifacts import metrics_dict

        snap = self._session.snapshot
        if self._metrics_cache is None or self._metrics_cache[0] is not snap:
            self._metrics_cache = (snap, metrics_dict(self._session))
        return dict(self._metrics_cache[1])

    def _export(self) -> Path:
        from planner.mission.artifacts import write_artifacts

        snap = self._session.snapshot
        if self._exported is not None and self._exported[0] is snap:
            return self._exported[1]
        if self._exported is not None:
            shutil.rmtree(self._exported[1], ignore_errors=True)
        out = (
            self._artifact_root
            / f"mission{self._generation:03d}_step{snap.step:05d}_{time.monotonic_ns()}"
        )
        write_artifacts(self._session, out)
        self._exported = (snap, out)
        return out


@dataclass(frozen=True)
class _Republish:
    """Internal: hand the latest state to one new subscriber, on the runner thread."""

    subscriber: Subscriber


def _check_speed(factor: float) -> float:
    factor = float(factor)
    if not (SPEED_FACTOR_MIN <= factor <= SPEED_FACTOR_MAX):
        raise VantageError(
            f"speed factor {factor} is outside {SPEED_FACTOR_MIN} to {SPEED_FACTOR_MAX} (simulated s per wall s)"
        )
    return factor


# --- the background comparison (Table I) -------------------------------------------------------------

CompareState = Literal["idle", "running", "done", "failed"]


@dataclass(frozen=True)
class CompareStatus:
    """Where the comparison job is. ``table`` is ComparisonTable.to_dict(), ``markdown`` its Table I."""

    state: CompareState
    world: str = ""
    seeds: tuple[int, ...] = ()
    started_wall_s: float = 0.0
    finished_wall_s: float = 0.0
    markdown: str = ""
    table: dict[str, Any] | None = None
    error: str = ""


class CompareJob:
    """Runs ``compare_strategies`` on its own thread with its own Sessions, one job at a time.

    Args:
        compare: (world, params, seeds) -> ComparisonTable (``planner.mission.compare``).
        world_loader: name or path -> World.
        on_change: called (from the job's thread) with the new status when it starts and ends.
    """

    def __init__(
        self,
        compare: Callable[[World, Params, list[int]], Any],
        world_loader: Callable[[str], World],
        on_change: Callable[[CompareStatus], None] | None = None,
    ) -> None:
        self._compare = compare
        self._world_loader = world_loader
        self._listeners: list[Callable[[CompareStatus], None]] = [on_change] if on_change else []
        self._lock = threading.Lock()
        self._status = CompareStatus("idle")
        self._thread: threading.Thread | None = None

    @property
    def status(self) -> CompareStatus:
        return self._status

    def add_listener(self, listener: Callable[[CompareStatus], None]) -> None:
        self._listeners.append(listener)

    def start(self, world_ref: str, params: Params, seeds: Sequence[int]) -> CompareStatus:
        """Start a comparison; raises VantageError if one is already running or ``seeds`` is empty."""
        seeds = tuple(int(s) for s in seeds)
        if not seeds:
            raise VantageError("compare needs at least one seed")
        with self._lock:
            if self._status.state == "running":
                raise VantageError("a comparison is already running; wait for it to finish")
            self._status = CompareStatus(
                "running", world=world_ref, seeds=seeds, started_wall_s=time.time()
            )
            status = self._status
            self._thread = threading.Thread(
                target=self._work,
                args=(world_ref, params, seeds),
                name="vantage-compare",
                daemon=True,
            )
            self._thread.start()
        self._notify(status)
        return status

    def join(self, timeout_s: float | None = None) -> None:
        if self._thread is not None:
            self._thread.join(timeout_s)

    def _work(self, world_ref: str, params: Params, seeds: tuple[int, ...]) -> None:
        started = self._status.started_wall_s
        try:
            world = self._world_loader(world_ref)
            table = self._compare(world, params, list(seeds))
            status = CompareStatus(
                "done",
                world=world_ref,
                seeds=seeds,
                started_wall_s=started,
                finished_wall_s=time.time(),
                markdown=table.to_markdown(),
                table=table.to_dict(),
            )
        except Exception as exc:
            log.exception("comparison failed")
            status = CompareStatus(
                "failed",
                world=world_ref,
                seeds=seeds,
                started_wall_s=started,
                finished_wall_s=time.time(),
                error=str(exc),
            )
        with self._lock:
            self._status = status
        self._notify(status)

    def _notify(self, status: CompareStatus) -> None:
        for listener in list(self._listeners):
            try:
                listener(status)
            except Exception:
                log.exception("compare listener failed")
