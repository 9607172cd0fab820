"""Observation viewpoint generation end to end (paper Sec. II): region, candidates, GHEC.

One call of :func:`plan_observation_viewpoints` is what the paper does each time it "generates a new
set of observation viewpoints" (Sec. III-B):

1. the informative region of the robot's map, without the cells already observed (II-B, Fig. 4);
2. the coverage model of that region under the camera's limits (II-C-2, Fig. 6);
3. candidates V'_o-can: skeleton junctions, iterated on the uncovered free space until they cover
   th_c of the region or nothing more is found (II-C-1, Fig. 5);
4. GHEC: auxiliary candidates sampled from the coverage map, set cover, repeated until the solution
   stops moving (II-C-3, Figs. 7-9). The threshold is a share of *all* the region's cells (as far as
   the candidates can see them), the same measure the mission's informative coverage uses.

Everything here reads only the robot's own map; randomness comes from the ``rng`` passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.candidates import CandidateResult, observation_candidates
from planner.core.coverage import CoverageModel, SensorModel
from planner.core.ghec import GhecResult, solve_ghec
from planner.core.informative import InformativeRegion, informative_region
from planner.grid import OccupancyGrid
from planner.params import Params


@dataclass(frozen=True)
class ViewpointPlan:
    """The result of one viewpoint generation.

    Attributes:
        region: the informative region the plan covers (unobserved cells only).
        model: the coverage model it was planned with (reusable to score the viewpoints).
        candidates: the junction candidates and the skeleton (V'_o-can).
        ghec: the GHEC result; ``ghec.viewpoints_xy_m`` (K, 2) are the viewpoints V_o.
    """

    region: InformativeRegion
    model: CoverageModel
    candidates: CandidateResult
    ghec: GhecResult | None

    @property
    def viewpoints_xy_m(self) -> np.ndarray:
        """(K, 2) float64 viewpoints V_o, world frame, metres (empty when nothing is left to cover)."""
        if self.ghec is None:
            return np.zeros((0, 2))
        return self.ghec.viewpoints_xy_m

    @property
    def summary(self) -> str:
        if self.ghec is None:
            return f"no informative cell left to cover ({self.candidates.stop_reason})"
        return (
            f"{len(self.viewpoints_xy_m)} viewpoints over {self.region.cell_count} informative cells; "
            f"candidates: {self.candidates.stop_reason}; GHEC: {self.ghec.stop_reason}"
        )


def plan_observation_viewpoints(
    grid: OccupancyGrid,
    observed: np.ndarray,
    traversable: np.ndarray,
    params: Params,
    rng: np.random.Generator,
    *,
    tables_from: CoverageModel | None = None,
) -> ViewpointPlan:
    """Generate observation viewpoints V_o for the unobserved informative cells of ``grid``.

    Args:
        grid: the robot's classified map.
        observed: (rows, cols) bool, informative cells already observed by the camera.
        traversable: (rows, cols) bool, where the robot's centre may be and can get to from where it
            is (``reachable_mask``); viewpoints are chosen only there.
        params: thresholds (informative_distance_m, coverage_threshold, camera limits, GHEC settings).
        rng: the mission's generator (GHEC's auxiliary sampling).
        tables_from: a coverage model of an earlier map whose per-offset tables the new model may
            share (:class:`CoverageModel`); only speed depends on it.
    """
    region = informative_region(grid, params.informative_distance_m, observed)
    model = CoverageModel(grid, region, SensorModel.from_params(params), tables_from=tables_from)
    candidates = observation_candidates(
        grid,
        region.mask,
        model.covered_many,
        params.coverage_threshold,
        params.junction_max_rounds,
        traversable,
    )
    if region.cell_count == 0 or len(candidates.candidates_xy_m) == 0:
        return ViewpointPlan(region, model, candidates, None)
    sample_rc = np.argwhere(traversable)
    ghec = solve_ghec(
        candidates.candidates_xy_m,
        region.mask,
        model.covered_many,
        grid.spec.cell_to_world(sample_rc),
        params.coverage_threshold,
        rng,
        solver=params.set_cover_solver,
        hausdorff_tolerance_m=params.ghec_hausdorff_tolerance_m,
        max_iterations=params.ghec_max_iterations,
        spec=grid.spec,
        threshold_of="all",
    )
    return ViewpointPlan(region, model, candidates, ghec)
