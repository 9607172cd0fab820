"""The viser control panel: GUI events -> runner commands, and the live plots, metrics and timeline.

Callbacks only build commands and queue them (:meth:`server.runner.Runner.submit`/``request``); they
never touch the Session. Parameter inputs are generated from :class:`planner.params.Params`'
``model_fields`` (the one definition of every threshold): a number input per numeric field with its
bounds, a dropdown per ``Literal`` field, the description, unit and range as the hint. A value is
checked with :meth:`Params.with_updates` before it is queued; a refused one is reported to that
browser tab and the input goes back to the value in force.

On every publication the adapter brings the panel to the runner's state: the inputs to the
requested parameters (so a change made over HTTP or in another tab shows everywhere), the Run/Pause
buttons, the uPlot plots of explored free area, informative coverage and travelled distance against
simulated time, the metrics and the timeline (parameter changes included).
"""

from __future__ import annotations

import math
import threading
import typing
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import numpy as np
import viser
import viser.uplot

from planner.errors import ParamError, VantageError
from planner.mission.commands import SetParams
from planner.mission.snapshot import Snapshot
from planner.params import Params, param_bounds, param_unit
from server.runner import (
    SPEED_FACTOR_MAX,
    SPEED_FACTOR_MIN,
    STRATEGIES,
    CompareJob,
    CompareStatus,
    PauseMission,
    Published,
    ResetMission,
    RunMission,
    Runner,
    SetSpeed,
    StepOnce,
)
from server.scene_adapter import SCENE_LAYERS, SceneAdapter

#: The live plots keep at most this many samples (uniformly thinned, the newest always kept).
PLOT_MAX_SAMPLES = 400
TIMELINE_ROWS = 14


def param_hint(name: str) -> str:
    """The hover text of a parameter input: its description, unit and allowed range."""
    field = Params.model_fields[name]
    parts = [field.description or name]
    unit = param_unit(name)
    if unit:
        parts.append(f"Unit: {unit}.")
    lo, hi = param_bounds(name)
    if lo is not None or hi is not None:
        parts.append(
            f"Range: {lo if lo is not None else '-inf'} to {hi if hi is not None else 'inf'}."
        )
    parts.append(f"Default: {field.default}.")
    return " ".join(parts)


def thin(values: np.ndarray, max_samples: int = PLOT_MAX_SAMPLES) -> np.ndarray:
    """Indices of at most ``max_samples`` evenly spread samples of ``len(values)``, the last included."""
    n = len(values)
    if n <= max_samples:
        return np.arange(n)
    idx = np.linspace(0, n - 1, max_samples).round().astype(np.int64)
    return np.unique(idx)


def metrics_markdown(snap: Snapshot) -> str:
    m = snap.metrics
    rows = [
        ("status", f"{snap.status}" + (f" ({snap.status_reason})" if snap.status_reason else "")),
        ("simulated time", f"{m.t_s:.1f} s"),
        (
            "driving / turning / observing",
            f"{m.driving_time_s:.0f} / {m.turning_time_s:.0f} / {m.observing_time_s:.0f} s",
        ),
        ("travelled distance", f"{m.travelled_distance_m:.2f} m"),
        ("observation viewpoints visited", f"{m.observation_viewpoints_visited}"),
        ("explored free area", f"{m.explored_free_area_m2:.1f} m²"),
        ("informative coverage", f"{100.0 * m.informative_coverage:.1f} %"),
        ("cloud points", f"{m.cloud_points:,}"),
        ("replans", f"{m.replans}"),
        ("planner wall time", f"{m.wall_time_s:.2f} s"),
    ]
    lines = ["| metric | value |", "| --- | --- |"] + [f"| {k} | {v} |" for k, v in rows]
    return "\n".join(lines)


def timeline_markdown(snap: Snapshot, rows: int = TIMELINE_ROWS) -> str:
    events = snap.timeline[-rows:]
    if not events:
        return "_No events yet._"
    lines = []
    for ev in reversed(events):
        text = ev.text.replace("|", "\\|")
        kind = f"**{ev.kind}**" if ev.kind == "params" else ev.kind
        lines.append(f"- `{ev.t_s:7.1f} s` #{ev.step} {kind}: {text}")
    return "\n".join(lines)


def status_markdown(published: Published) -> str:
    snap = published.snapshot
    mode = "running" if published.running else ("done" if snap.done else "paused")
    pending = published.pending_params
    line = (
        f"**{snap.world_name}** · {snap.strategy} · seed {snap.seed}  \n"
        f"step {snap.step} ({snap.event}) · t = {snap.metrics.t_s:.1f} s · **{mode}** · ×{published.speed_factor:g}"
    )
    if pending:
        line += f"  \npending until the next step: {', '.join(pending)}"
    return line


class GuiAdapter:
    """Builds the shared control panel on ``server.gui`` and keeps it in step with the runner.

    Args:
        server: the viser server.
        runner: where commands go.
        scene: the scene adapter whose layers the checkboxes show and hide.
        worlds: bundled world names for the dropdown.
        compare: the background comparison job, or None to leave the button out.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        runner: Runner,
        scene: SceneAdapter,
        worlds: list[str],
        compare: CompareJob | None = None,
    ) -> None:
        self._server = server
        self._runner = runner
        self._scene = scene
        self._compare = compare
        self._lock = threading.RLock()
        self._history_len = -1
        self._generation = -1
        gui = server.gui
        published = runner.published
        snap = published.snapshot

        self.status = gui.add_markdown(status_markdown(published))
        with gui.add_folder("Mission"):
            options = list(worlds) or [snap.world_name]
            current = published.world_ref if published.world_ref in options else options[0]
            self.world = gui.add_dropdown(
                "World", options, initial_value=current, hint="A bundled world."
            )
            self.world_path = gui.add_text(
                "World file",
                published.world_ref if published.world_ref not in options else "",
                hint="Path to a world YAML, a ROS map YAML or a HouseExpo JSON; overrides the dropdown when set.",
            )
            self.strategy = gui.add_dropdown(
                "Strategy",
                list(STRATEGIES),
                initial_value=snap.strategy,
                hint="integrated: the paper's Strategy 1 (III-B); separate: explore first, then observe.",
            )
            self.seed = gui.add_number(
                "Seed", int(snap.seed), min=0, step=1, hint="Random seed of the mission."
            )
            self.reset_button = gui.add_button(
                "Reset", hint="Start a new mission with the world, strategy and seed above."
            )
            self.step_button = gui.add_button(
                "Step", hint="Advance to the next planner event, then pause."
            )
            self.run_button = gui.add_button("Run", hint="Keep stepping at the speed factor.")
            self.pause_button = gui.add_button("Pause", hint="Stop after the current step.")
            self.speed = gui.add_number(
                "Speed factor",
                float(published.speed_factor),
                min=SPEED_FACTOR_MIN,
                max=SPEED_FACTOR_MAX,
                step=0.1,
                hint="Simulated seconds per wall-clock second while running.",
            )
        with gui.add_folder("Live"):
            x_scale = {"x": viser.uplot.Scale(time=False, auto=True)}
            self.plots = {
                name: gui.add_uplot(
                    data=(np.zeros(1), np.zeros(1)),
                    series=(
                        viser.uplot.Series(label="t (s)"),
                        viser.uplot.Series(label=label, stroke=colour, width=2),
                    ),
                    scales=x_scale,
                    title=title,
                    aspect=2.0,
                )
                for name, title, label, colour in (
                    ("explored_free_area_m2", "Explored free area (m²)", "m²", "#2b8a3e"),
                    ("informative_coverage", "Informative coverage (%)", "%", "#1971c2"),
                    ("travelled_distance_m", "Travelled distance (m)", "m", "#e8590c"),
                )
            }
            self.metrics = gui.add_markdown(metrics_markdown(snap))
        with gui.add_folder("Timeline"):
            self.timeline = gui.add_markdown(timeline_markdown(snap))
        with gui.add_folder("Layers", expand_by_default=False):
            self.layer_boxes = {}
            for layer in SCENE_LAYERS:
                box = gui.add_checkbox(
                    layer.label, scene.visible[layer.key], hint=f"Scene node {layer.path}"
                )
                box.on_update(self._layer_callback(layer.key, box))
                self.layer_boxes[layer.key] = box
        with gui.add_folder("Parameters", expand_by_default=False):
            self.param_inputs: dict[str, Any] = {}
            for name in Params.model_fields:
                handle = self._param_input(gui, name, getattr(published.requested_params, name))
                handle.on_update(self._param_callback(name, handle))
                self.param_inputs[name] = handle
        if compare is not None:
            with gui.add_folder("Compare strategies", expand_by_default=False):
                self.compare_seeds = gui.add_number(
                    "Seeds", 1, min=1, max=20, step=1, hint="Missions per strategy."
                )
                self.compare_button = gui.add_button(
                    "Compare strategies",
                    hint="Run both strategies on this world in the background (Table I).",
                )
                self.compare_result = gui.add_markdown(_compare_markdown(compare.status))
                self.compare_button.on_click(self._on_compare)
            compare.add_listener(self._on_compare_status)

        self.reset_button.on_click(self._on_reset)
        self.step_button.on_click(lambda _e: runner.submit(StepOnce()))
        self.run_button.on_click(lambda _e: runner.submit(RunMission()))
        self.pause_button.on_click(lambda _e: runner.submit(PauseMission()))
        self.speed.on_update(self._on_speed)

    # --- inputs generated from Params -------------------------------------------------------------

    @staticmethod
    def _param_input(gui: Any, name: str, value: Any) -> Any:
        annotation = Params.model_fields[name].annotation
        hint = param_hint(name)
        if typing.get_origin(annotation) is typing.Literal:
            return gui.add_dropdown(
                name,
                [str(o) for o in typing.get_args(annotation)],
                initial_value=str(value),
                hint=hint,
            )
        if annotation is bool:
            return gui.add_checkbox(name, bool(value), hint=hint)
        lo, hi = param_bounds(name)
        if annotation is int:
            return gui.add_number(
                name,
                int(value),
                min=None if lo is None else math.ceil(lo),
                max=None if hi is None else math.floor(hi),
                step=1,
                hint=hint,
            )
        return gui.add_number(name, float(value), min=lo, max=hi, step=0.001, hint=hint)

    def _param_callback(self, name: str, handle: Any) -> Callable[[viser.GuiEvent], None]:
        def on_update(event: viser.GuiEvent) -> None:
            value = handle.value
            current = getattr(self._runner.published.requested_params, name)
            if value == current or str(value) == str(current):
                return
            try:
                self._runner.validate_params({name: value})
            except ParamError as exc:
                _notify(event, f"{name} refused", str(exc))
                handle.value = current
                return
            self._runner.request(SetParams({name: value})).add_done_callback(
                lambda fut: _notify_failure(event, f"{name} refused", fut)
            )

        return on_update

    def _layer_callback(self, key: str, box: Any) -> Callable[[viser.GuiEvent], None]:
        def on_update(_event: viser.GuiEvent) -> None:
            self._scene.set_visible(key, bool(box.value))

        return on_update

    # --- mission controls ---------------------------------------------------------------------------

    def _on_reset(self, event: viser.GuiEvent) -> None:
        path = self.world_path.value.strip()
        command = ResetMission(
            world=path or self.world.value,
            strategy=self.strategy.value,
            seed=int(self.seed.value),
        )
        self._runner.request(command).add_done_callback(
            lambda fut: _notify_failure(event, "Reset refused", fut)
        )

    def _on_speed(self, event: viser.GuiEvent) -> None:
        value = float(self.speed.value)
        if value == self._runner.published.speed_factor:
            return
        self._runner.request(SetSpeed(value)).add_done_callback(
            lambda fut: _notify_failure(event, "Speed refused", fut)
        )

    def _on_compare(self, event: viser.GuiEvent) -> None:
        assert self._compare is not None
        published = self._runner.published
        seeds = [published.snapshot.seed + i for i in range(int(self.compare_seeds.value))]
        try:
            self._compare.start(published.world_ref, published.requested_params, seeds)
        except VantageError as exc:
            _notify(event, "Compare refused", str(exc))

    def _on_compare_status(self, status: CompareStatus) -> None:
        self.compare_result.content = _compare_markdown(status)
        self.compare_button.disabled = status.state == "running"

    # --- runner subscriber --------------------------------------------------------------------------

    def __call__(self, published: Published) -> None:
        self.update(published)

    def update(self, published: Published) -> None:
        """Bring the panel to ``published`` (runs on the runner thread)."""
        snap = published.snapshot
        with self._lock:
            self.status.content = status_markdown(published)
            self.run_button.disabled = published.running or snap.done
            self.pause_button.disabled = not published.running
            self.step_button.disabled = snap.done
            if published.speed_factor != self.speed.value:
                self.speed.value = published.speed_factor
            if published.generation != self._generation:
                self._generation = published.generation
                self._history_len = -1
                self.strategy.value = snap.strategy
                self.seed.value = int(snap.seed)
                if published.world_ref in self.world.options:
                    self.world.value = published.world_ref
            for name, handle in self.param_inputs.items():
                wanted = getattr(published.requested_params, name)
                shown = handle.value
                if shown != wanted and str(shown) != str(wanted):
                    handle.value = str(wanted) if isinstance(shown, str) else wanted
            if len(snap.history) != self._history_len:
                self._history_len = len(snap.history)
                self._update_plots(snap)
            self.metrics.content = metrics_markdown(snap)
            self.timeline.content = timeline_markdown(snap)

    def _update_plots(self, snap: Snapshot) -> None:
        history = snap.history
        if not history:
            return
        t = np.array([h.t_s for h in history], dtype=np.float64)
        idx = thin(t)
        series = {
            "explored_free_area_m2": np.array([h.explored_free_area_m2 for h in history]),
            "informative_coverage": 100.0 * np.array([h.informative_coverage for h in history]),
            "travelled_distance_m": np.array([h.travelled_distance_m for h in history]),
        }
        for name, values in series.items():
            self.plots[name].data = (t[idx], values[idx].astype(np.float64))


def _compare_markdown(status: CompareStatus) -> str:
    if status.state == "idle":
        return "_Runs both strategies on the current world and shows Table I._"
    if status.state == "running":
        return f"Running both strategies on **{status.world}** (seeds {', '.join(map(str, status.seeds))}) ..."
    if status.state == "failed":
        return f"Comparison failed: {status.error}"
    took = status.finished_wall_s - status.started_wall_s
    return f"{status.markdown}\n\n_{status.world}, seeds {', '.join(map(str, status.seeds))}, {took:.0f} s wall._"


def _notify(event: viser.GuiEvent, title: str, body: str) -> None:
    if event.client is not None:
        event.client.add_notification(title, body, color="red", auto_close_seconds=8.0)


def _notify_failure(event: viser.GuiEvent, title: str, future: Future) -> None:
    exc = future.exception()
    if exc is not None:
        _notify(event, title, str(exc))
