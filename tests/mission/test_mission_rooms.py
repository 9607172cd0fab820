"""observation_closed_rooms_only on env_b: while exploring, generations plan only finished rooms."""

from __future__ import annotations

import numpy as np
import pytest

from planner.mission.session import Session
from planner.params import Params
from planner.sim.loaders import load_world


@pytest.mark.slow
def test_generations_while_exploring_plan_each_closed_room_once_and_the_mission_completes():
    params = Params().with_updates(
        {
            "camera_width_px": 80,
            "camera_height_px": 60,
            "observation_closed_rooms_only": True,
            "replan_free_area_m2": 10.0,
        }
    )
    session = Session()
    session.reset(load_world("env_b"), params, 0, "integrated")
    planner = session._planner
    planned_before = np.zeros(planner.spec.shape, dtype=bool)
    rooms_only_generations = 0
    generations = 0
    snap = session.snapshot
    while not snap.done:
        snap = session.step()
        if planner.generations == generations:
            continue
        generations = planner.generations
        if planner.exploration_done or planner.plan is None:
            continue
        # The generation ended the step (a "replan" event), so the map is the one it planned on.
        grid, _, _ = planner._maps()
        region = planner.plan.region.mask
        assert not (region & ~planner._closed_room_cells(grid)).any()
        assert not (region & planned_before).any(), "a room is planned once while exploring"
        planned_before |= region
        rooms_only_generations += 1
    assert rooms_only_generations >= 3  # seven rooms, planned as they close
    assert snap.status == "complete", snap.status_reason
    assert snap.metrics.informative_coverage >= params.coverage_threshold
    # The corridor joins every room: it waits for the complete map.
    corridor = grid.spec.world_to_cell(np.array([[5.0, y] for y in np.arange(1.0, 19.0, 0.5)]))
    assert not planned_before[corridor[:, 0], corridor[:, 1]].any()
