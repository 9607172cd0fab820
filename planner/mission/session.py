"""The Session: the one object that owns a mission and the only thing that changes it.

Contract (after Gymnasium's ``reset``/``step``): ``reset(world, params, seed, strategy)`` starts a
mission and returns its first :class:`Snapshot`; ``step()`` applies the queued commands, then advances
to the next planner event (a replan, an exploration target reached, an observation taken, the end) and
returns a new snapshot; ``run()`` steps to the end or until paused. Commands (``submit``) come from any
thread; they are applied only between steps. Same world, params and seed: the same trajectory and
metrics, bit for bit (all randomness comes from one ``numpy.random.Generator`` seeded in ``reset``;
wall-clock timings are reported but never decide anything).

What the session keeps apart (dm_control's physics/task split): the simulator
(:class:`planner.sim.simulator.Simulator`, which holds the ground truth) and the robot's own knowledge
(:class:`planner.mission.mission_planner.MissionPlanner`: its log-odds map, cloud, observed cells and
plans). The planner side is only ever handed the scans and images the simulator's sensors returned.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable

import numpy as np

from planner.errors import ParamError
from planner.grid import OccupancyGrid
from planner.mission.commands import Command, Pause, Reset, Resume, SetParams
from planner.mission.mission_planner import MissionPlanner
from planner.mission.snapshot import Snapshot
from planner.mission.strategies import make_strategy
from planner.params import Params, reset_only
from planner.sim.scene import WorldScene
from planner.sim.simulator import Simulator
from planner.sim.world import Pose2D, World


class Session:
    """A mission: create empty, then :meth:`reset`. Not thread-safe except :meth:`submit`."""

    def __init__(self, *, background_cloud: bool = True) -> None:
        """``background_cloud=False`` adds each observation's images to the cloud in line, on the
        session's thread: the same missions and cloud, slower (a reference for the benchmark)."""
        self._background_cloud = background_cloud
        self._queue: queue.SimpleQueue[Command] = queue.SimpleQueue()
        self._sim: Simulator | None = None
        self._planner: MissionPlanner | None = None
        self._snapshot: Snapshot | None = None
        self._world: World | None = None
        self._params = Params()
        self._seed = 0
        self._strategy = "integrated"
        self._start: Pose2D | None = None
        self.paused = False

    # --- the contract ------------------------------------------------------------------------------
    def reset(
        self,
        world: World,
        params: Params,
        seed: int,
        strategy: str = "integrated",
        start: Pose2D | None = None,
    ) -> Snapshot:
        """Start a mission on ``world`` from ``start`` (or the world's start, or the default rule)."""
        make_strategy(strategy)  # validates the name before anything changes
        sim = Simulator(world, params, start=start, reuse=self._sim)
        self._world, self._params, self._seed, self._strategy, self._start = (
            world,
            params,
            int(seed),
            strategy,
            start,
        )
        self._sim = sim
        if self._planner is not None:
            # The previous mission's images still queued are added (its snapshots stay readable),
            # then its worker stops.
            self._planner.cloud_integrator.close()
        self._planner = MissionPlanner(
            spec=sim.ground_truth.spec,
            params=params,
            strategy=make_strategy(strategy),
            rng=np.random.default_rng(seed),
            background_cloud=self._background_cloud,
        )
        self._wall_start = time.perf_counter()
        self._wall_s = 0.0
        self._step = 0
        self._planner.begin(sim.body)
        self._snapshot = self._make_snapshot("reset")
        return self._snapshot

    def step(self) -> Snapshot:
        """Apply queued commands, then advance to the next planner event. Idempotent once done."""
        self._require()
        self._apply_pending()
        if self._snapshot is not None and self._snapshot.done:
            return self._snapshot
        assert self._planner is not None and self._sim is not None
        wall0 = time.perf_counter()
        event = self._planner.advance(self._sim.body)
        self._wall_s += time.perf_counter() - wall0
        self._step += 1
        self._snapshot = self._make_snapshot(event)
        return self._snapshot

    def run(
        self, max_steps: int | None = None, on_step: Callable[[Snapshot], None] | None = None
    ) -> Snapshot:
        """Step until the mission ends, ``max_steps`` steps were taken, or a Pause command arrives."""
        self._apply_pending()  # a Reset queued after the end starts the new mission here
        snap = self.snapshot
        taken = 0
        while not snap.done and (max_steps is None or taken < max_steps):
            self._apply_pending()
            if self.paused:
                break
            snap = self.step()
            taken += 1
            if on_step is not None:
                on_step(snap)
        return snap

    def run_until(
        self, predicate: Callable[[Snapshot], bool], max_steps: int | None = None
    ) -> Snapshot:
        """Step until ``predicate(snapshot)`` holds or the mission ends."""
        snap = self.snapshot
        taken = 0
        while not snap.done and not predicate(snap) and (max_steps is None or taken < max_steps):
            snap = self.step()
            taken += 1
        return snap

    def submit(self, command: Command) -> None:
        """Queue a command from any thread; SetParams is validated now (ParamError names the field).

        Planner thresholds take effect at the next replan; robot, sensor and map parameters
        (``planner.params.reset_only``) are refused here and must come with a Reset.
        """
        if isinstance(command, SetParams):
            self._params.with_updates(command.updates)
            fixed = sorted(name for name in command.updates if reset_only(name))
            if fixed:
                raise ParamError(
                    fixed[0],
                    command.updates[fixed[0]],
                    "describes the robot, its sensors or its maps, which are built at reset; "
                    "change it with a Reset (Reset(params=...)), not during a mission",
                )
        self._queue.put(command)

    # --- read-only views ---------------------------------------------------------------------------
    @property
    def snapshot(self) -> Snapshot:
        self._require()
        assert self._snapshot is not None
        return self._snapshot

    @property
    def world(self) -> World:
        self._require()
        assert self._world is not None
        return self._world

    @property
    def params(self) -> Params:
        return self._params

    @property
    def seed(self) -> int:
        return self._seed

    @property
    def strategy(self) -> str:
        return self._strategy

    @property
    def ground_truth(self) -> OccupancyGrid:
        """The simulated ground truth, for display and scoring only (the planner never sees it)."""
        self._require()
        assert self._sim is not None
        return self._sim.ground_truth

    @property
    def scene(self) -> WorldScene:
        self._require()
        assert self._sim is not None
        return self._sim.scene

    @property
    def time_breakdown_s(self) -> dict[str, float]:
        """Where the simulated time went, seconds: ``driving``, ``turning`` (in place, to each
        path segment's heading) and ``observing`` (taking images); they add up to the total time."""
        m = self.snapshot.metrics
        return {
            "driving": m.driving_time_s,
            "turning": m.turning_time_s,
            "observing": m.observing_time_s,
        }

    @property
    def trajectory(self) -> np.ndarray:
        """(T, 4) float64 rows ``t_s, x_m, y_m, theta_rad`` of the robot's true poses, in order."""
        self._require()
        assert self._sim is not None
        return self._sim.trajectory

    @property
    def reached_targets(self) -> tuple[dict, ...]:
        """One ``{"kind", "x_m", "y_m", "t_s"}`` per target reached, in order."""
        self._require()
        assert self._planner is not None
        return tuple(self._planner.reached)

    @property
    def cloud_points(self) -> tuple[np.ndarray, np.ndarray]:
        """((N, 3) float32 world-frame metres, (N, 3) uint8 colours) of the whole 3D cloud."""
        self._require()
        assert self._planner is not None
        cloud = self._planner.cloud_integrator.cloud  # waits for the images still being added
        return cloud.points(), cloud.colors()

    @property
    def wall_time_s(self) -> float:
        return self._wall_s

    # --- internals ---------------------------------------------------------------------------------
    def _require(self) -> None:
        if self._sim is None:
            raise RuntimeError("Session.reset(world, params, seed, strategy) must be called first")

    def _apply_pending(self) -> None:
        while True:
            try:
                command = self._queue.get_nowait()
            except queue.Empty:
                return
            self._apply(command)

    def _apply(self, command: Command) -> None:
        assert self._planner is not None
        if isinstance(command, Pause):
            self.paused = True
        elif isinstance(command, Resume):
            self.paused = False
        elif isinstance(command, SetParams):
            try:
                new = self._params.with_updates(command.updates)
            except ParamError as exc:
                self._planner.note("params", f"refused: {exc}")
                return
            changed = {k: v for k, v in new.model_dump().items() if getattr(self._params, k) != v}
            self._params = new
            self._planner.set_params(new)
            if changed:
                text = ", ".join(f"{k}={v}" for k, v in changed.items())
                self._planner.note("params", f"set {text} (in effect from the next replan)")
            if self._snapshot is not None:
                self._snapshot = self._make_snapshot(self._snapshot.event)
        elif isinstance(command, Reset):
            world = command.world or self.world
            params = command.params or self._params
            seed = self._seed if command.seed is None else command.seed
            strategy = command.strategy or self._strategy
            start = self._start if command.world is None else None
            self.paused = False
            self.reset(world, params, seed, strategy, start=start)

    def _make_snapshot(self, event: str) -> Snapshot:
        assert self._planner is not None and self._sim is not None and self._world is not None
        return self._planner.snapshot(
            body=self._sim.body,
            world_name=self._world.name,
            seed=self._seed,
            step=self._step,
            event=event,
            wall_time_s=self._wall_s,
        )
