"""Missions on real floor plans nobody here drew (``../shared/maps``, see its SOURCES.md).

Every HouseExpo plan and three ROS maps (the toy turtlebot3 arena, an open bookstore, a depot hall)
run the integrated strategy with a small camera and a 1-degree LIDAR. The two big ROS maps get a
simulated-time cap, so they end honestly as ``complete`` or ``timeout`` with the cap named. For each:

- the mission ends (within a step budget, and never by spinning on steps in which no simulated time
  passes: such a loop would run forever, since the stuck and timeout rules count simulated time);
- the status is one of complete / stuck / timeout with a reason in words;
- the trajectory never comes closer to an occupied ground-truth cell than the robot's radius;
- the robot's map never calls an occupied ground-truth cell free;
- the robot mapped a meaningful share of the free space it could reach: the ground truth's free cells
  farther than the robot's radius from every occupied cell (the robot's centre fits there),
  8-connected to the start (``scipy.ndimage.label``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from planner.mission.session import Session
from planner.params import Params
from planner.sim.loaders import load_world
from planner.sim.robot import clearance_violations

MAPS = Path(__file__).resolve().parents[2] / ".." / "shared" / "maps"
FAST = {"camera_width_px": 80, "camera_height_px": 60, "lidar_angular_resolution_deg": 1.0}
#: Simulated-time caps, seconds: generous for the small plans (none comes near it), tight for the
#: big ROS maps (the bookstore and the depot would need far longer to finish; the cap keeps the file
#: near a minute on two shared cores).
HOUSEEXPO_CAP_S = 1800.0
BIG_CAP_S = 600.0
PLANS = [
    *(
        (p.relative_to(MAPS).as_posix(), HOUSEEXPO_CAP_S)
        for p in sorted(MAPS.glob("houseexpo/*.json"))
    ),
    ("ros/turtlebot3_world.yaml", HOUSEEXPO_CAP_S),
    ("ros/aws_bookstore.yaml", BIG_CAP_S),
    ("ros/nav2_depot.yaml", BIG_CAP_S),
]
#: Steps in a row without simulated time passing: a few are planning (a replan, a re-route, a top-up);
#: the planner may end a spin itself as "stuck" after a bound of its own; far more than that means
#: the loop spins in place and the mission would never end.
MAX_IDLE_STEPS = 200
MAX_STEPS = 2000


def test_the_plans_are_all_there():
    assert len([p for p, _ in PLANS if p.startswith("houseexpo/")]) == 7  # SOURCES.md lists seven
    for relative, _ in PLANS:
        assert (MAPS / relative).is_file(), relative


def reachable_free(truth, start_xy_m: tuple[float, float], radius_m: float) -> np.ndarray:
    """(rows, cols) bool: free cells the robot's centre fits on, 8-connected to the start's cell."""
    clearance = ndimage.distance_transform_edt(~truth.occupied, sampling=truth.spec.resolution_m)
    fits = truth.free & (clearance > radius_m)
    labels, _ = ndimage.label(fits, structure=np.ones((3, 3), dtype=bool))
    r, c = truth.spec.world_to_cell(np.asarray(start_xy_m))
    assert labels[r, c] > 0, "the start cell is not one the robot fits on"
    return labels == labels[r, c]


@pytest.mark.slow
@pytest.mark.parametrize(("relative", "cap_s"), PLANS, ids=[Path(p).stem[:12] for p, _ in PLANS])
def test_a_mission_on_a_real_floor_plan_ends_honestly(relative, cap_s):
    world = load_world(str(MAPS / relative))
    params = Params().with_updates({**FAST, "mission_time_limit_s": cap_s})
    session = Session()
    snap = session.reset(world, params, 0, "integrated")
    start = (snap.pose.x_m, snap.pose.y_m)
    idle = 0
    while not snap.done and snap.step < MAX_STEPS and idle <= MAX_IDLE_STEPS:
        before_s = snap.metrics.t_s
        snap = session.step()
        idle = idle + 1 if snap.metrics.t_s == before_s else 0
    assert snap.done, (
        f"mission still running after {snap.step} steps at t={snap.metrics.t_s:.1f} s, "
        f"{idle} steps in a row without simulated time passing (last event {snap.event!r} at "
        f"({snap.pose.x_m:.3f}, {snap.pose.y_m:.3f}))"
    )
    assert snap.status in {"complete", "stuck", "timeout"}
    assert snap.status_reason.strip()
    if snap.status == "timeout":
        assert f"{cap_s:.0f} s" in snap.status_reason

    truth = session.ground_truth
    violations = clearance_violations(
        truth,
        session.trajectory[:, 1:3],
        params.robot_radius_m,
        max_step_m=truth.spec.resolution_m / 2,
    )
    assert violations == 0

    robot = snap.grid
    assert robot.spec == truth.spec
    assert not (robot.free & truth.occupied).any(), "the robot mapped a wall as free"

    reachable = reachable_free(truth, start, params.robot_radius_m)
    share = np.count_nonzero(robot.free & reachable) / np.count_nonzero(reachable)
    if snap.status == "complete":
        # No reachable frontier is left, so (almost) everything the robot could reach is mapped.
        assert share >= 0.9, f"complete, yet only {share:.2f} of the reachable free space is mapped"
        assert (
            snap.metrics.informative_coverage >= params.coverage_threshold
            or "no reachable viewpoint" in snap.status_reason
        ), snap.status_reason
    else:
        assert share >= 0.25, f"{snap.status} with only {share:.2f} of the reachable space mapped"
    assert snap.metrics.observation_viewpoints_visited >= 1
