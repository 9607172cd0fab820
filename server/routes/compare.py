"""The Table I comparison over HTTP: start it in the background, poll its status and result."""

from __future__ import annotations

import math
from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from planner.errors import VantageError
from server.routes.deps import ServicesDep
from server.runner import CompareStatus

router = APIRouter(prefix="/api", tags=["compare"])


class CompareIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    seeds: list[int] | None = Field(
        None, description="Seeds to run; default: `count` seeds from the mission's."
    )
    count: int = Field(1, ge=1, le=50, description="How many seeds when `seeds` is not given.")
    world: str | None = Field(
        None, description="World name or path; default: the current mission's."
    )


class CompareOut(BaseModel):
    state: str = Field(description="idle, running, done or failed.")
    world: str
    seeds: list[int]
    started_wall_s: float
    finished_wall_s: float
    markdown: str = Field(description="Table I as markdown, when done.")
    table: dict[str, Any] | None = Field(
        description="ComparisonTable.to_dict(), when done (NaN as null)."
    )
    error: str


def _finite(value: Any) -> Any:
    """JSON has no NaN or infinity: turn them into null, recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def compare_out(status: CompareStatus) -> CompareOut:
    return CompareOut(
        state=status.state,
        world=status.world,
        seeds=list(status.seeds),
        started_wall_s=status.started_wall_s,
        finished_wall_s=status.finished_wall_s,
        markdown=status.markdown,
        table=_finite(status.table) if status.table is not None else None,
        error=status.error,
    )


@router.post(
    "/compare",
    response_model=CompareOut,
    status_code=202,
    summary="Run both strategies in the background (Table I); 409 if one is running",
)
def post_compare(
    services: ServicesDep, body: Annotated[CompareIn | None, Body()] = None
) -> CompareOut:
    body = body or CompareIn()
    published = services.runner.published
    seeds = body.seeds if body.seeds else [published.snapshot.seed + i for i in range(body.count)]
    if services.compare.status.state == "running":
        raise HTTPException(409, "a comparison is already running; poll GET /api/compare")
    try:
        status = services.compare.start(
            body.world or published.world_ref, published.requested_params, seeds
        )
    except VantageError as exc:
        raise HTTPException(409 if "already running" in str(exc) else 422, str(exc)) from None
    return compare_out(status)


@router.get(
    "/compare", response_model=CompareOut, summary="The comparison's status and, when done, Table I"
)
def get_compare(services: ServicesDep) -> CompareOut:
    return compare_out(services.compare.status)
