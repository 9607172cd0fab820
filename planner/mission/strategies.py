"""The two strategies of the paper's experiment (Sec. IV), as small policies over the mission state.

Both strategies share everything (exploration by frontiers, viewpoint generation, routing, observing);
they differ only in *when* observation viewpoints are generated and whether they enter the route while
the robot is still exploring:

- **Integrated** (Strategy 1, Sec. III-B): regenerate viewpoints over the not-yet-observed informative
  cells whenever the known free area has grown by ``replan_free_area_m2`` (th_f) since the last
  generation, and once more when exploration has finished ("the entire environment has been already
  known"); the route
  is V = V_e ∪ V_o.
- **Separate** (Strategy 2, after Okada and Miura [12]): explore until no reachable frontier is left,
  with V = V_e only; then generate viewpoints on the complete map and observe.

When exploration is over and the route is empty, both top up: if informative coverage is still below
``coverage_threshold`` and the last generation added coverage, they generate once more over what is
left unobserved (a viewpoint can be dropped because the map it was planned on has changed).
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.params import Params


@dataclass(frozen=True)
class GenerationState:
    """What a strategy looks at to decide whether to generate viewpoints now.

    Attributes:
        known_free_m2: free area of the robot's map now.
        free_at_last_generation_m2: free area when viewpoints were last generated (0 before the first).
        generations: how many generations so far.
        exploration_done: no reachable frontier is left.
        generated_on_complete_map: viewpoints were already generated after exploration finished.
        observation_targets_left: planned observation viewpoints not yet visited.
    """

    known_free_m2: float
    free_at_last_generation_m2: float
    generations: int
    exploration_done: bool
    generated_on_complete_map: bool
    observation_targets_left: int


class IntegratedStrategy:
    """Strategy 1: viewpoints are planned while exploring and merged into one route (III-B)."""

    name = "integrated"
    observes_while_exploring = True

    def should_generate(self, state: GenerationState, params: Params) -> bool:
        grown = state.known_free_m2 - state.free_at_last_generation_m2 >= params.replan_free_area_m2
        if not state.exploration_done:
            return grown
        return not state.generated_on_complete_map


class SeparateStrategy:
    """Strategy 2: explore the whole environment first, then plan and observe (Okada and Miura)."""

    name = "separate"
    observes_while_exploring = False

    def should_generate(self, state: GenerationState, params: Params) -> bool:
        return state.exploration_done and not state.generated_on_complete_map


STRATEGIES: dict[str, type[IntegratedStrategy] | type[SeparateStrategy]] = {
    "integrated": IntegratedStrategy,
    "separate": SeparateStrategy,
}


def make_strategy(name: str) -> IntegratedStrategy | SeparateStrategy:
    """The strategy called ``name``; ValueError naming the allowed ones otherwise."""
    try:
        return STRATEGIES[name]()
    except KeyError:
        raise ValueError(f"strategy {name!r} is not one of {', '.join(STRATEGIES)}") from None
