"""The Session contract (Gymnasium-like reset/step/run), commands, determinism and end states.

Most tests share one finished mission on ``tests/data/tiny_two_rooms.yaml`` (6 m x 4 m, two rooms, a
desk and a shelf) with a small camera, recorded snapshot by snapshot together with copies of every
array taken at the moment each snapshot was returned, so "immutable" is checked for what it means:
nothing a snapshot shows ever changes afterwards. The paper's environment B runs once per strategy
(slow) for the issue's end-state requirement and the trajectory's clearance.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pydantic
import pytest

from planner.errors import ParamError
from planner.mission.commands import Pause, Reset, Resume, SetParams
from planner.mission.session import Session
from planner.mission.snapshot import Layers, Snapshot
from planner.params import Params
from planner.sim.loaders import load_world
from planner.sim.robot import clearance_violations, wrap_angle

TINY = Path(__file__).resolve().parents[1] / "data" / "tiny_two_rooms.yaml"
#: Small camera and a coarser LIDAR keep a whole tiny mission at a few seconds.
FAST = {"camera_width_px": 80, "camera_height_px": 60, "lidar_angular_resolution_deg": 1.0}
EVENTS = {"reset", "replan", "explore", "target_reached", "observation", "end"}
ENDS = {"complete", "stuck", "timeout"}


@pytest.fixture(scope="module")
def tiny_world():
    return load_world(str(TINY))


@pytest.fixture(scope="module")
def fast_params():
    return Params().with_updates(FAST)


def snapshot_arrays(snap: Snapshot) -> dict[str, np.ndarray]:
    """Every array a snapshot exposes, by a readable name."""
    arrays = {"trail_xy_m": snap.trail_xy_m, "grid.cells": snap.grid.cells}
    for f in dataclasses.fields(Layers):
        value = getattr(snap.layers, f.name)
        if isinstance(value, np.ndarray):
            arrays[f"layers.{f.name}"] = value
        elif isinstance(value, tuple) and value and isinstance(value[0], np.ndarray):
            for i, a in enumerate(value):
                arrays[f"layers.{f.name}[{i}]"] = a
    for chunk in snap.cloud_chunks:
        arrays[f"chunk{chunk.index}.points"] = chunk.points_xyz_m
        arrays[f"chunk{chunk.index}.colors"] = chunk.colors_rgb
    return arrays


@dataclasses.dataclass
class Recorded:
    """A mission run to its end one step at a time."""

    session: Session
    snapshots: list[Snapshot]
    copies: list[dict[str, np.ndarray]]  # snapshot_arrays copied when each snapshot was returned
    compute_copies: list[dict[str, float]]


def record_mission(world, params, seed=0, strategy="integrated") -> Recorded:
    session = Session()
    snaps = [session.reset(world, params, seed, strategy)]
    copies = [{k: v.copy() for k, v in snapshot_arrays(snaps[0]).items()}]
    compute = [dict(snaps[0].compute_time_s)]
    while not snaps[-1].done:
        assert len(snaps) < 500, "a tiny mission should end in far fewer steps"
        snaps.append(session.step())
        copies.append({k: v.copy() for k, v in snapshot_arrays(snaps[-1]).items()})
        compute.append(dict(snaps[-1].compute_time_s))
    return Recorded(session, snaps, copies, compute)


@pytest.fixture(scope="module")
def tiny(tiny_world, fast_params) -> Recorded:
    return record_mission(tiny_world, fast_params)


# --- reset / step ---------------------------------------------------------------------------------
def test_reset_returns_a_step_zero_snapshot_at_the_start(tiny, tiny_world):
    first = tiny.snapshots[0]
    assert (first.step, first.event, first.status, first.status_reason) == (
        0,
        "reset",
        "running",
        "",
    )
    assert not first.done
    assert (first.world_name, first.strategy, first.seed) == ("tiny_two_rooms", "integrated", 0)
    assert (first.pose.x_m, first.pose.y_m) == (tiny_world.start.x_m, tiny_world.start.y_m)
    m = first.metrics
    assert (m.t_s, m.travelled_distance_m, m.observation_viewpoints_visited, m.cloud_points) == (
        0.0,
        0.0,
        0,
        0,
    )
    # The first scan is taken where the robot stands, before any step.
    assert m.explored_free_area_m2 > 1.0
    assert first.cloud_chunks == ()
    np.testing.assert_array_equal(first.trail_xy_m, [[tiny_world.start.x_m, tiny_world.start.y_m]])
    assert len(first.history) == 1 and first.timeline[0].kind == "start"


def test_each_step_advances_the_step_counter_by_one(tiny):
    assert [s.step for s in tiny.snapshots] == list(range(len(tiny.snapshots)))
    assert len(tiny.snapshots) >= 4  # explore, generate, observe, end at the least


def test_only_the_last_snapshot_is_done_and_it_says_why(tiny, fast_params):
    *running, last = tiny.snapshots
    assert all(s.status == "running" and s.status_reason == "" and not s.done for s in running)
    assert {s.event for s in tiny.snapshots} <= EVENTS
    assert last.done and last.status in ENDS and last.event == "end"
    assert last.status_reason.strip()
    # The tiny world is small and open enough that the mission must finish its job.
    assert last.status == "complete", last.status_reason
    assert last.metrics.informative_coverage >= fast_params.coverage_threshold
    assert last.metrics.observation_viewpoints_visited >= 1
    assert "observation" in {s.event for s in tiny.snapshots}


def test_a_finished_mission_stays_finished(tiny):
    session, last = tiny.session, tiny.snapshots[-1]
    rows = session.trajectory.copy()
    assert session.step() is last
    assert session.step() is last
    assert session.run() is last
    assert session.run_until(lambda s: False) is last
    assert session.snapshot is last
    np.testing.assert_array_equal(session.trajectory, rows)


# --- immutability -----------------------------------------------------------------------------------
def test_snapshot_arrays_are_read_only(tiny):
    for snap in tiny.snapshots:
        for name, array in snapshot_arrays(snap).items():
            assert not array.flags.writeable, f"step {snap.step}: {name} is writeable"
            with pytest.raises(ValueError, match="read-only"):
                array[...] = array
        assert isinstance(snap.history, tuple) and isinstance(snap.timeline, tuple)
        assert isinstance(snap.cloud_chunks, tuple)
        assert isinstance(snap.layers.frontier_clusters_xy_m, tuple)
        assert isinstance(snap.layers.route_kinds, tuple)


def test_snapshot_value_objects_are_frozen(tiny):
    snap = next(s for s in reversed(tiny.snapshots) if s.cloud_chunks)
    frozen_objects = [
        (snap, "step"),
        (snap.layers, "route_xy_m"),
        (snap.metrics, "t_s"),
        (snap.pose, "x_m"),
        (snap.grid, "cells"),
        (snap.cloud_chunks[0], "index"),
        (snap.history[0], "t_s"),
        (snap.timeline[0], "text"),
    ]
    for obj, attr in frozen_objects:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, attr, getattr(obj, attr))
    with pytest.raises(pydantic.ValidationError):
        snap.params.coverage_threshold = 0.5


def test_nothing_a_snapshot_showed_changes_later(tiny):
    """Copies taken when each snapshot was returned still equal it after the mission ended."""
    for snap, copies, compute in zip(tiny.snapshots, tiny.copies, tiny.compute_copies, strict=True):
        arrays = snapshot_arrays(snap)
        assert arrays.keys() == copies.keys()
        for name, array in arrays.items():
            np.testing.assert_array_equal(array, copies[name], err_msg=f"step {snap.step}: {name}")
        assert snap.compute_time_s == compute
    distinct = {id(s.compute_time_s) for s in tiny.snapshots}
    assert len(distinct) == len(tiny.snapshots)  # no snapshot shares the planner's own dict


# --- metrics, history, cloud ------------------------------------------------------------------------
def test_metrics_never_decrease(tiny):
    for prev, cur in zip(tiny.snapshots, tiny.snapshots[1:], strict=False):
        a, b = prev.metrics, cur.metrics
        for name in (
            "t_s",
            "travelled_distance_m",
            "observation_viewpoints_visited",
            "cloud_points",
            "replans",
        ):
            assert getattr(b, name) >= getattr(a, name), f"{name} fell at step {cur.step}"
        assert b.wall_time_s >= a.wall_time_s
        for stage, seconds in prev.compute_time_s.items():
            assert cur.compute_time_s[stage] >= seconds
    last = tiny.snapshots[-1].metrics
    assert last.t_s > 0 and last.travelled_distance_m > 0
    assert 0.0 <= last.informative_coverage <= 1.0


def test_cloud_chunks_are_append_only(tiny):
    for prev, cur in zip(tiny.snapshots, tiny.snapshots[1:], strict=False):
        n = len(prev.cloud_chunks)
        assert len(cur.cloud_chunks) >= n
        assert all(a is b for a, b in zip(prev.cloud_chunks, cur.cloud_chunks[:n], strict=True))
        grew = len(cur.cloud_chunks) > n
        # The camera is only used at observation viewpoints.
        assert grew == (cur.event == "observation"), f"step {cur.step} ({cur.event})"
    for snap in tiny.snapshots:
        assert [c.index for c in snap.cloud_chunks] == list(range(len(snap.cloud_chunks)))
        assert sum(len(c.points_xyz_m) for c in snap.cloud_chunks) == snap.metrics.cloud_points
        for c in snap.cloud_chunks:
            assert c.points_xyz_m.dtype == np.float32 and c.colors_rgb.dtype == np.uint8
            assert c.points_xyz_m.shape == c.colors_rgb.shape and c.points_xyz_m.shape[1] == 3
    points, colors = tiny.session.cloud_points
    last = tiny.snapshots[-1]
    np.testing.assert_array_equal(
        points, np.concatenate([c.points_xyz_m for c in last.cloud_chunks])
    )
    np.testing.assert_array_equal(colors, np.concatenate([c.colors_rgb for c in last.cloud_chunks]))
    # Voxel centres: one point per voxel, never two.
    voxel = tiny.session.params.cloud_voxel_size_m
    keys = np.floor(points.astype(np.float64) / voxel).astype(np.int64)
    assert len(np.unique(keys, axis=0)) == len(points)


def test_history_and_timeline_grow_as_prefixes(tiny):
    for prev, cur in zip(tiny.snapshots, tiny.snapshots[1:], strict=False):
        assert len(cur.history) == len(prev.history) + 1  # one sample per step
        assert cur.history[: len(prev.history)] == prev.history
        assert len(cur.timeline) >= len(prev.timeline)
        assert cur.timeline[: len(prev.timeline)] == prev.timeline
    last = tiny.snapshots[-1]
    assert last.history[-1].t_s == last.metrics.t_s
    assert last.history[-1].travelled_distance_m == last.metrics.travelled_distance_m
    times = [e.t_s for e in last.timeline]
    assert times == sorted(times)
    assert last.timeline[-1].kind == "end" and last.status_reason in last.timeline[-1].text


def test_trajectory_and_clock_follow_the_motion_model(tiny):
    """The clock counts driving, turning and images only; the distance is the trajectory's length."""
    session, last = tiny.session, tiny.snapshots[-1]
    p = session.params
    traj = session.trajectory
    assert traj.ndim == 2 and traj.shape[1] == 4 and traj.dtype == np.float64
    assert np.all(np.diff(traj[:, 0]) >= 0)
    assert traj[-1, 0] == last.metrics.t_s
    np.testing.assert_array_equal(last.trail_xy_m, traj[:, 1:3])
    step_m = np.hypot(*np.diff(traj[:, 1:3], axis=0).T)
    assert step_m.sum() == pytest.approx(last.metrics.travelled_distance_m, rel=1e-9)
    turned_rad = sum(abs(wrap_angle(float(d))) for d in np.diff(traj[:, 3]))
    n_obs = last.metrics.observation_viewpoints_visited
    expected_s = (
        step_m.sum() / p.robot_linear_speed_mps
        + turned_rad / math.radians(p.robot_turn_rate_deg_s)
        + n_obs * p.camera_pan_positions * p.camera_time_per_image_s
    )
    assert last.metrics.t_s == pytest.approx(expected_s, rel=1e-9)
    # The split of the clock, as every snapshot reports it: each part from the trajectory.
    m = last.metrics
    assert m.driving_time_s == pytest.approx(step_m.sum() / p.robot_linear_speed_mps, rel=1e-9)
    assert m.turning_time_s == pytest.approx(
        turned_rad / math.radians(p.robot_turn_rate_deg_s), rel=1e-9
    )
    assert m.observing_time_s == n_obs * p.camera_pan_positions * p.camera_time_per_image_s
    for snap in tiny.snapshots:
        parts = snap.metrics.driving_time_s + snap.metrics.turning_time_s
        assert parts + snap.metrics.observing_time_s == pytest.approx(snap.metrics.t_s, abs=1e-9)


def test_reached_targets_are_on_the_trajectory(tiny):
    session, last = tiny.session, tiny.snapshots[-1]
    reached = session.reached_targets
    observations = [r for r in reached if r["kind"] == "observation"]
    assert len(observations) == last.metrics.observation_viewpoints_visited
    assert len(last.layers.visited_viewpoints_xy_m) == len(observations)
    np.testing.assert_array_equal(
        last.layers.visited_viewpoints_xy_m, [[r["x_m"], r["y_m"]] for r in observations]
    )
    traj = session.trajectory
    for r in reached:
        assert set(r) == {"kind", "x_m", "y_m", "t_s"} and r["kind"] in {
            "observation",
            "exploration",
        }
        hit = (traj[:, 0] == r["t_s"]) & (traj[:, 1] == r["x_m"]) & (traj[:, 2] == r["y_m"])
        assert hit.any(), f"{r} is not a pose of the trajectory"
    assert [r["t_s"] for r in reached] == sorted(r["t_s"] for r in reached)


def test_tiny_trajectory_keeps_clear_of_the_ground_truth(tiny):
    session = tiny.session
    truth = session.ground_truth
    violations = clearance_violations(
        truth,
        session.trajectory[:, 1:3],
        session.params.robot_radius_m,
        max_step_m=truth.spec.resolution_m / 2,
    )
    assert violations == 0


# --- determinism ------------------------------------------------------------------------------------
def _comparable(snap: Snapshot) -> dict:
    m = dataclasses.asdict(snap.metrics)
    del m["wall_time_s"]  # wall clock: reported, never decides anything
    m["cloud"] = snap.metrics.cloud_points  # the view itself is a handle; its size is the figure
    return m


@pytest.fixture(scope="module")
def again(tiny_world, fast_params) -> Session:
    """A second, independent run of the tiny mission (same world, params and seed)."""
    session = Session()
    session.reset(tiny_world, fast_params, 0, "integrated")
    session.run()
    return session


def _assert_same_mission(session: Session, reference: Recorded) -> None:
    end, ref = session.snapshot, reference.snapshots[-1]
    np.testing.assert_array_equal(session.trajectory, reference.session.trajectory)
    assert _comparable(end) == _comparable(ref)
    assert (end.step, end.status, end.status_reason) == (ref.step, ref.status, ref.status_reason)
    assert session.reached_targets == reference.session.reached_targets
    np.testing.assert_array_equal(session.cloud_points[0], reference.session.cloud_points[0])
    np.testing.assert_array_equal(session.cloud_points[1], reference.session.cloud_points[1])
    np.testing.assert_array_equal(end.grid.cells, ref.grid.cells)
    assert [(e.kind, e.text) for e in end.timeline] == [(e.kind, e.text) for e in ref.timeline]


def test_same_world_params_and_seed_give_the_same_mission(tiny, again):
    _assert_same_mission(again, tiny)


def test_the_cloud_added_in_line_gives_the_same_mission_and_cloud(tiny, tiny_world, fast_params):
    inline = Session(background_cloud=False)
    inline.reset(tiny_world, fast_params, 0, "integrated")
    inline.run()
    _assert_same_mission(inline, tiny)  # trajectory, metrics, timeline and the cloud itself


def test_a_reset_command_with_the_same_seed_replays_the_mission(tiny, again):
    """Reset reuses the simulator's scene and camera; the replay is still the same mission."""
    again.submit(Reset(seed=0))
    first = again.step()
    assert first.step == 1 and first.history[0].t_s == 0.0
    again.run()
    _assert_same_mission(again, tiny)


def test_run_applies_a_reset_queued_after_the_end(tiny_world, fast_params):
    """Commands are applied between steps, also when the mission has ended: run() must not skip them."""
    session = Session()
    session.reset(tiny_world, fast_params.with_updates({"mission_time_limit_s": 5.0}), 0)
    end = session.run()
    assert end.done
    session.submit(Reset(params=fast_params))
    snap = session.run(max_steps=1)
    assert snap is not end, "run() returned the old final snapshot and left the Reset in the queue"
    assert snap.step == 1 and not snap.done


# --- commands ---------------------------------------------------------------------------------------
@pytest.fixture
def fresh(tiny_world, fast_params) -> Session:
    session = Session()
    session.reset(tiny_world, fast_params, 0, "integrated")
    return session


def test_an_out_of_range_parameter_is_refused_on_submit(fresh):
    with pytest.raises(ParamError) as err:
        fresh.submit(SetParams({"coverage_threshold": 2}))
    assert err.value.name == "coverage_threshold"
    assert "coverage_threshold" in str(err.value) and "0.0 to 1.0" in str(err.value)
    with pytest.raises(ParamError) as err:
        fresh.submit(SetParams({"no_such_threshold_m": 1.0}))
    assert err.value.name == "no_such_threshold_m"
    # Nothing was queued: the next step changes no parameter.
    snap = fresh.step()
    assert snap.params == fresh.params == Params().with_updates(FAST)
    assert not [e for e in snap.timeline if e.kind == "params"]


def test_a_valid_parameter_change_is_applied_between_steps(fresh):
    fresh.step()
    fresh.submit(SetParams({"observation_min_new_cells": 25}))
    assert fresh.snapshot.params.observation_min_new_cells == 20  # not before the next step
    snap = fresh.step()
    assert snap.params.observation_min_new_cells == 25
    assert fresh.params.observation_min_new_cells == 25
    notes = [e for e in snap.timeline if e.kind == "params"]
    assert notes and "observation_min_new_cells=25" in notes[0].text
    assert notes[0].step <= snap.step


def test_a_robot_parameter_change_reaches_the_robot(fresh):
    """snapshot.params (and metrics.json) must describe the mission that ran: a new speed is used."""
    fresh.step()
    try:
        fresh.submit(SetParams({"robot_linear_speed_mps": 0.6}))
    except ParamError as err:
        # Also honest: a parameter the running mission cannot take is refused on submit, by name.
        assert err.name == "robot_linear_speed_mps"
        return
    snap = fresh.step()
    assert snap.params.robot_linear_speed_mps == 0.6
    before = len(fresh.trajectory)
    # Parameters are in effect from the next replan at the latest; an observation comes after it.
    after = fresh.run_until(lambda s: s.event == "observation").step
    fresh.run_until(lambda s: s.event == "observation" and s.step > after)
    rows = fresh.trajectory[before - 1 :]
    moved_m = np.hypot(*np.diff(rows[:, 1:3], axis=0).T)
    dt_s = np.diff(rows[:, 0])
    driving = moved_m > 1e-9
    assert driving.any()
    speeds = moved_m[driving] / dt_s[driving]
    # After the change is in effect (at the latest from the next replan), the robot drives at 0.6 m/s.
    assert speeds[-1] == pytest.approx(0.6), (
        f"robot still drives at {np.unique(speeds.round(3))} m/s"
    )


def test_pause_stops_run_and_resume_continues(fresh):
    seen = []

    def on_step(snap):
        seen.append(snap.step)
        if snap.step == 2:
            fresh.submit(Pause())

    snap = fresh.run(on_step=on_step)
    assert seen == [1, 2] and snap.step == 2 and not snap.done and fresh.paused
    assert fresh.run() is snap  # still paused: no step taken
    assert fresh.snapshot is snap
    fresh.submit(Resume())
    snap = fresh.run(max_steps=2)
    assert snap.step == 4 and not fresh.paused


def test_reset_command_restarts_the_mission(fresh, tiny_world):
    for _ in range(3):
        fresh.step()
    assert fresh.snapshot.metrics.t_s > 0
    fresh.submit(Pause())
    fresh.submit(Reset(seed=7, strategy="separate"))
    snap = fresh.step()  # the reset (step 0) is applied, then one step of the new mission
    assert snap.step == 1 and snap.seed == 7 and snap.strategy == "separate"
    assert fresh.seed == 7 and fresh.strategy == "separate" and not fresh.paused
    assert len(snap.history) == 2
    assert snap.timeline[0].kind == "start" and all(e.step <= 1 for e in snap.timeline)
    start = tiny_world.start
    np.testing.assert_array_equal(fresh.trajectory[0], [0.0, start.x_m, start.y_m, start.theta_rad])
    # A direct reset is step 0 again.
    first = fresh.reset(tiny_world, fresh.params, 3)
    assert (first.step, first.event, first.seed) == (0, "reset", 3)


def test_reset_refuses_an_unknown_strategy_and_keeps_the_mission(fresh, tiny_world):
    before = fresh.snapshot
    with pytest.raises(ValueError, match="integrated, separate"):
        fresh.reset(tiny_world, fresh.params, 0, "greedy")
    assert fresh.snapshot is before


def test_a_session_needs_a_reset_first():
    with pytest.raises(RuntimeError, match="reset"):
        Session().step()


# --- end states -------------------------------------------------------------------------------------
def test_a_tiny_time_cap_ends_in_timeout_naming_the_cap(tiny_world, fast_params):
    session = Session()
    session.reset(tiny_world, fast_params.with_updates({"mission_time_limit_s": 5.0}), 0)
    end = session.run()
    assert end.status == "timeout" and end.event == "end"
    assert "5 s" in end.status_reason and "cap" in end.status_reason
    assert end.metrics.t_s >= 5.0
    assert end.timeline[-1].kind == "end"


def test_a_time_cap_stops_a_drive_at_the_next_scan(tiny_world, fast_params):
    """The cap is checked on the way, not only between legs: past the cap the robot drives at most one
    scan spacing more (an observation under way still finishes)."""
    # Long legs: without the check a drive ran to its end, metres past the cap.
    p = fast_params.with_updates({"exploration_recheck_distance_m": 20.0})
    for cap_s in (7.0, 23.0, 41.0, 57.0):
        session = Session()
        session.reset(tiny_world, p.with_updates({"mission_time_limit_s": cap_s}), 0)
        end = session.run()
        assert end.status == "timeout", end.status_reason
        traj = session.trajectory  # (N, 4) t_s, x_m, y_m, theta_rad
        after = traj[traj[:, 0] >= cap_s - 1e-9]
        past_m = (
            float(np.sum(np.hypot(*np.diff(after[:, 1:3], axis=0).T))) if len(after) > 1 else 0.0
        )
        assert past_m <= p.lidar_scan_spacing_m + 1e-6, (cap_s, past_m)


#: A 4 m x 3 m room with a closet behind a 0.3 m slit: the LIDAR sees part of the closet through the
#: slit, the robot (0.5 m across) cannot pass, so a frontier stays in view that no drive resolves.
CLOSET_YAML = """
name: closet
size: [5.2, 3]
walls:
  - {from: [0.1, 0.1], to: [5.1, 0.1], thickness_m: 0.2}
  - {from: [5.1, 0.1], to: [5.1, 2.9], thickness_m: 0.2}
  - {from: [5.1, 2.9], to: [0.1, 2.9], thickness_m: 0.2}
  - {from: [0.1, 2.9], to: [0.1, 0.1], thickness_m: 0.2}
  - {from: [4, 0.2], to: [4, 2.8]}
doorways:
  - {center: [4, 1.5], width_m: 0.3}
start: {x_m: 1.5, y_m: 1.5, theta_deg: 0}
"""


def test_a_frontier_the_robot_cannot_resolve_does_not_stall_the_mission(tmp_path, fast_params):
    """Every mission ends: steps in which no simulated time passes cannot repeat forever.

    The stuck and timeout rules count simulated time, so a step that neither drives, turns, observes
    nor changes the map, repeated, would never end the mission.
    """
    path = tmp_path / "closet.yaml"
    path.write_text(CLOSET_YAML)
    session = Session()
    snap = session.reset(load_world(str(path)), fast_params, 0)
    idle = 0
    while not snap.done and snap.step < 600 and idle <= 200:
        before_s = snap.metrics.t_s
        snap = session.step()
        idle = idle + 1 if snap.metrics.t_s == before_s else 0
    assert snap.done, (
        f"{idle} steps in a row without simulated time passing at t={snap.metrics.t_s:.2f} s: "
        f"event {snap.event!r}, robot at ({snap.pose.x_m:.3f}, {snap.pose.y_m:.3f}), "
        f"exploration target {snap.layers.exploration_target_xy_m}"
    )
    assert snap.status in ENDS and snap.status_reason.strip()


@pytest.fixture(scope="module", params=["integrated", "separate"])
def env_b_mission(request):
    session = Session()
    params = Params().with_updates({"camera_width_px": 80, "camera_height_px": 60})
    session.reset(load_world("env_b"), params, 0, request.param)
    session.run()
    return session


@pytest.mark.slow
def test_env_b_ends_complete_with_the_coverage_threshold(env_b_mission):
    """The issue's requirement: on env_b both strategies end complete with coverage >= th_c."""
    snap = env_b_mission.snapshot
    assert snap.status == "complete", snap.status_reason
    assert snap.status_reason.strip()
    assert snap.metrics.informative_coverage >= env_b_mission.params.coverage_threshold
    assert snap.metrics.observation_viewpoints_visited >= 4  # seven furnished rooms


@pytest.mark.slow
def test_env_b_trajectory_keeps_clear_of_the_ground_truth(env_b_mission):
    truth = env_b_mission.ground_truth
    violations = clearance_violations(
        truth,
        env_b_mission.trajectory[:, 1:3],
        env_b_mission.params.robot_radius_m,
        max_step_m=truth.spec.resolution_m / 2,
    )
    assert violations == 0


@pytest.mark.slow
def test_env_b_what_every_visited_viewpoint_sees_on_the_final_map_is_observed(env_b_mission):
    """Observations are credited on the map as it is now, not only on the map they were taken on.

    An integrated mission observes rooms before they are fully mapped; the surfaces mapped later that
    were in a visited viewpoint's view count as observed (the camera recorded them), so no later
    generation plans a viewpoint for them again.
    """
    from planner.core.coverage import CoverageModel, SensorModel
    from planner.core.informative import informative_region

    snap = env_b_mission.snapshot
    params = env_b_mission.params
    visited = snap.layers.visited_viewpoints_xy_m
    assert len(visited) == snap.metrics.observation_viewpoints_visited > 0
    model = CoverageModel(
        snap.grid,
        informative_region(snap.grid, params.informative_distance_m),
        SensorModel.from_params(params),
    )
    observed = snap.layers.observed.ravel()
    for xy in visited:
        seen = model.covered(np.asarray(xy))
        assert seen.size > 0
        missing = np.count_nonzero(~observed[seen])
        assert missing == 0, (
            f"viewpoint {tuple(xy)}: {missing} of {seen.size} cells it sees not observed"
        )


def test_a_planned_viewpoint_the_rest_of_the_route_makes_redundant_is_not_visited(tiny):
    """_worth_visiting: the route's V_o is a set cover of the map it was planned on; a member whose
    cells the other planned viewpoints already see to th_c adds nothing the plan needs."""
    from planner.mission.mission_planner import Target

    planner = tiny.session._planner
    grid, _, _ = planner._maps()
    saved_route, saved_observed = planner.route, planner.observed.copy()
    try:
        planner.observed[:] = False
        visited = [
            tuple(map(float, xy)) for xy in tiny.snapshots[-1].layers.visited_viewpoints_xy_m
        ]
        assert len(visited) >= 2
        a, b = (Target("observation", xy) for xy in visited[:2])
        planner.route = [a]
        assert planner._worth_visiting(a, grid), "alone, a viewpoint that sees cells is worth it"
        # Pretend everything but what ``a`` sees is observed, minus a little: then ``a`` is needed...
        model = planner._unobserved_coverage_model(grid)
        sees_a = model.covered(np.array(a.xy_m))
        planner.observed[:] = planner.informative_mask(grid)
        planner.observed.flat[sees_a] = False
        planner.route = [a, Target("observation", (-100.0, -100.0))]
        assert planner._worth_visiting(a, grid)
        # ...unless another planned viewpoint (here one at the same spot) sees the same cells.
        planner.route = [a, b, Target("observation", a.xy_m)]
        assert not planner._worth_visiting(a, grid)
    finally:
        planner.route, planner.observed = saved_route, saved_observed
        planner._model_key = None  # the cached coverage model was built for the edited marks


def test_with_routes_ending_at_ve_the_exploration_target_is_chosen_from_the_last_observation(
    tiny_world, fast_params
):
    """route_exploration_last: V_e is the frontier closest to where the observations end, so it does
    not jump as the robot moves; when nothing can be explored from there, it is chosen from the robot.

    After the first scan of the tiny world the robot (room 1) has two frontiers: one in room 1 and one
    in room 2, seen through the doorway.
    """
    from planner.mission.mission_planner import Target

    session = Session()
    session.reset(tiny_world, fast_params.with_updates({"route_exploration_last": True}), 0)
    planner, body = session._planner, session._sim.body
    grid, traversable, graph = planner._maps()

    def chosen_ve(route):
        planner.route = list(route)
        planner.memory = type(planner.memory)()
        planner._choose_exploration(grid, graph, body)
        ve = [t for t in planner.route if t.kind == "exploration"]
        assert len(ve) == 1 and not planner.exploration_done
        return np.asarray(ve[0].xy_m)

    from_robot = chosen_ve([])
    assert from_robot[0] < 3.0, "from the robot in room 1 the closest frontier is in room 1"
    room2 = next(
        tuple(map(float, grid.spec.cell_to_world(rc)))
        for rc in np.argwhere(traversable)
        if grid.spec.cell_to_world(rc)[0] > 3.6
    )
    from_last = chosen_ve([Target("observation", (1.0, 1.0)), Target("observation", room2)])
    assert from_last[0] > 3.0, "from the last observation viewpoint, in room 2, it is room 2's"
    # A last viewpoint nowhere near traversable space: fall back to the robot.
    assert np.array_equal(chosen_ve([Target("observation", (-50.0, -50.0))]), from_robot)
