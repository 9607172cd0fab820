"""The mission over HTTP: read the state and metrics; step, run, pause, reset.

Every handler only builds a runner command and waits for the runner thread's answer; the Session is
never touched here. Errors a user can cause (a world file that does not load, an unknown strategy, an
out-of-range speed) come back as HTTP 422 naming what is wrong.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body
from pydantic import BaseModel, ConfigDict, Field

from server.routes.deps import RunnerDep, Services, ServicesDep
from server.runner import (
    SPEED_FACTOR_MAX,
    SPEED_FACTOR_MIN,
    PauseMission,
    Published,
    ReadMetrics,
    ResetMission,
    RunMission,
    SetSpeed,
    StepOnce,
)

router = APIRouter(prefix="/api", tags=["mission"])

#: How long a handler waits for the runner (a step on a large world can take a while).
STEP_TIMEOUT_S = 600.0


class PoseOut(BaseModel):
    x_m: float
    y_m: float
    theta_rad: float


class MetricsOut(BaseModel):
    t_s: float = Field(description="Simulated time, s.")
    travelled_distance_m: float
    observation_viewpoints_visited: int
    explored_free_area_m2: float
    informative_coverage: float = Field(
        description="Share (0-1) of the informative region observed."
    )
    cloud_points: int
    replans: int
    wall_time_s: float = Field(description="Planner wall-clock time so far, s.")
    driving_time_s: float = Field(description="Simulated time spent driving, s.")
    turning_time_s: float = Field(description="Simulated time spent turning in place, s.")
    observing_time_s: float = Field(description="Simulated time spent taking images, s.")


class EventOut(BaseModel):
    t_s: float
    step: int
    kind: str
    text: str


class LayerCountsOut(BaseModel):
    informative_cells: int
    observed_cells: int
    skeleton_cells: int
    junctions: int
    aux_candidates: int
    viewpoints: int
    visited_viewpoints: int
    frontier_clusters: int
    route_targets: int
    has_exploration_target: bool


class ViewerOut(BaseModel):
    connections: int = Field(description="Browser tabs connected through the viewer proxy now.")
    bytes_to_browsers: int = Field(
        description="Websocket payload bytes forwarded to browsers since start."
    )
    frames_to_browsers: int


class StateOut(BaseModel):
    world: str
    world_ref: str = Field(description="The bundled name or path the world was loaded from.")
    strategy: str
    seed: int
    generation: int = Field(description="0 for the first mission, +1 per reset.")
    step: int
    event: str
    status: str
    status_reason: str
    done: bool
    running: bool
    speed_factor: float = Field(description="Simulated seconds per wall second while running.")
    pose: PoseOut
    metrics: MetricsOut
    layers: LayerCountsOut
    cloud_chunks: int
    timeline: list[EventOut] = Field(description="The latest events, oldest first.")
    pending_params: list[str] = Field(
        description="Parameters changed but not yet applied by the session."
    )
    viewer: ViewerOut


def state_out(
    published: Published, services: Services | None = None, timeline_rows: int = 20
) -> StateOut:
    snap = published.snapshot
    layers = snap.layers
    traffic = services.traffic if services is not None else None
    return StateOut(
        world=snap.world_name,
        world_ref=published.world_ref,
        strategy=snap.strategy,
        seed=snap.seed,
        generation=published.generation,
        step=snap.step,
        event=snap.event,
        status=snap.status,
        status_reason=snap.status_reason,
        done=snap.done,
        running=published.running,
        speed_factor=published.speed_factor,
        pose=PoseOut(x_m=snap.pose.x_m, y_m=snap.pose.y_m, theta_rad=snap.pose.theta_rad),
        metrics=MetricsOut(**{k: getattr(snap.metrics, k) for k in MetricsOut.model_fields}),
        layers=LayerCountsOut(
            informative_cells=int(layers.informative.sum()),
            observed_cells=int(layers.observed.sum()),
            skeleton_cells=int(layers.skeleton.sum()),
            junctions=len(layers.junctions_xy_m),
            aux_candidates=len(layers.aux_candidates_xy_m),
            viewpoints=len(layers.viewpoints_xy_m),
            visited_viewpoints=len(layers.visited_viewpoints_xy_m),
            frontier_clusters=len(layers.frontier_clusters_xy_m),
            route_targets=len(layers.route_xy_m),
            has_exploration_target=layers.exploration_target_xy_m is not None,
        ),
        cloud_chunks=len(snap.cloud_chunks),
        timeline=[
            EventOut(t_s=e.t_s, step=e.step, kind=e.kind, text=e.text)
            for e in snap.timeline[-timeline_rows:]
        ],
        pending_params=list(published.pending_params),
        viewer=ViewerOut(
            connections=traffic.connections if traffic else 0,
            bytes_to_browsers=traffic.bytes_to_browsers if traffic else 0,
            frames_to_browsers=traffic.frames_to_browsers if traffic else 0,
        ),
    )


class RunIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    speed_factor: float | None = Field(
        None,
        ge=SPEED_FACTOR_MIN,
        le=SPEED_FACTOR_MAX,
        description="Simulated seconds per wall second.",
    )


class SpeedIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    speed_factor: float = Field(
        ge=SPEED_FACTOR_MIN, le=SPEED_FACTOR_MAX, description="Simulated seconds per wall second."
    )


class ResetIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    world: str | None = Field(
        None,
        description="A bundled world's name, or a path to a world YAML, ROS map YAML or HouseExpo JSON.",
    )
    strategy: Literal["integrated", "separate"] | None = None
    seed: int | None = Field(None, ge=0)
    params: dict[str, Any] | None = Field(
        None,
        description="Parameter changes on top of the current ones, validated like PUT /api/params.",
    )


@router.get("/state", response_model=StateOut, summary="The mission's current state")
def get_state(services: ServicesDep) -> StateOut:
    return state_out(services.runner.published, services)


@router.get("/metrics", summary="metrics.json of the current mission (Table I figures and more)")
def get_metrics(runner: RunnerDep) -> dict[str, Any]:
    return runner.call(ReadMetrics(), timeout_s=STEP_TIMEOUT_S)


@router.post(
    "/step", response_model=StateOut, summary="Advance to the next planner event, then pause"
)
def post_step(services: ServicesDep) -> StateOut:
    return state_out(services.runner.call(StepOnce(), timeout_s=STEP_TIMEOUT_S), services)


@router.post("/run", response_model=StateOut, summary="Keep stepping, paced by the speed factor")
def post_run(services: ServicesDep, body: Annotated[RunIn | None, Body()] = None) -> StateOut:
    runner = services.runner
    if body is not None and body.speed_factor is not None:
        runner.call(SetSpeed(body.speed_factor))
    return state_out(runner.call(RunMission()), services)


@router.post("/pause", response_model=StateOut, summary="Stop stepping after the current step")
def post_pause(services: ServicesDep) -> StateOut:
    return state_out(services.runner.call(PauseMission(), timeout_s=STEP_TIMEOUT_S), services)


@router.put("/speed", response_model=StateOut, summary="Set the speed factor")
def put_speed(body: SpeedIn, services: ServicesDep) -> StateOut:
    return state_out(services.runner.call(SetSpeed(body.speed_factor)), services)


@router.post(
    "/reset", response_model=StateOut, summary="Start a new mission (world, strategy, seed)"
)
def post_reset(services: ServicesDep, body: Annotated[ResetIn | None, Body()] = None) -> StateOut:
    runner = services.runner
    body = body or ResetIn()
    params = runner.validate_params(body.params) if body.params else None
    command = ResetMission(world=body.world, strategy=body.strategy, seed=body.seed, params=params)
    return state_out(runner.call(command, timeout_s=STEP_TIMEOUT_S), services)
