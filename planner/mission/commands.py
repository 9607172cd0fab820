"""Commands a user sends to a running mission: queued, then applied between steps by the Session.

The browser's callbacks and the HTTP handlers only ever build these and hand them to
``Session.submit``; the session applies them at the start of its next step, in order, so a mission is
never changed half-way through a step (STYLE.md, trap 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from planner.params import Params
from planner.sim.world import World


@dataclass(frozen=True)
class SetParams:
    """Change parameters by name; validated on submit, in effect from the next replan (III-B)."""

    updates: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Pause:
    """Stop ``Session.run`` after the current step."""


@dataclass(frozen=True)
class Resume:
    """Allow ``Session.run`` to go on."""


@dataclass(frozen=True)
class Reset:
    """Start over; fields left None keep the current world, parameters, seed or strategy."""

    world: World | None = None
    params: Params | None = None
    seed: int | None = None
    strategy: str | None = None


Command = SetParams | Pause | Resume | Reset
