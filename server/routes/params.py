"""Parameters over HTTP: read them with their units and bounds, change them by name.

``PUT /api/params`` takes ``{name: value, ...}``; every name and value is checked against
:class:`planner.params.Params` first, and an unknown name or an out-of-range value is refused with
HTTP 422 and a message naming the parameter. Accepted changes are queued for the session and take
effect at its next replan; until its next step they are listed as ``pending``.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body
from pydantic import BaseModel, Field

from planner.mission.commands import SetParams
from planner.params import Params, param_bounds, param_unit
from server.routes.deps import RunnerDep
from server.runner import Published

router = APIRouter(prefix="/api", tags=["parameters"])


class ParamInfo(BaseModel):
    unit: str
    min: float | None
    max: float | None
    default: Any
    description: str


class ParamsOut(BaseModel):
    params: dict[str, Any] = Field(
        description="Every parameter by name: the values the next replan uses."
    )
    pending: list[str] = Field(
        description="Names changed but not yet applied (applied at the next step)."
    )
    info: dict[str, ParamInfo] = Field(
        description="Unit, bounds, default and description of each parameter."
    )


def _info() -> dict[str, ParamInfo]:
    out = {}
    for name, field in Params.model_fields.items():
        lo, hi = param_bounds(name)
        out[name] = ParamInfo(
            unit=param_unit(name),
            min=lo,
            max=hi,
            default=field.default,
            description=field.description or "",
        )
    return out


def params_out(published: Published) -> ParamsOut:
    return ParamsOut(
        params=published.requested_params.model_dump(),
        pending=list(published.pending_params),
        info=_info(),
    )


@router.get(
    "/params",
    response_model=ParamsOut,
    summary="Every parameter, with unit, bounds and description",
)
def get_params(runner: RunnerDep) -> ParamsOut:
    return params_out(runner.published)


@router.put("/params", response_model=ParamsOut, summary="Change parameters by name (validated)")
def put_params(
    updates: Annotated[dict[str, Any], Body(examples=[{"replan_free_area_m2": 50.0}])],
    runner: RunnerDep,
) -> ParamsOut:
    runner.validate_params(
        updates
    )  # ParamError -> 422 naming the parameter, before anything is queued
    return params_out(runner.call(SetParams(dict(updates))))
