"""The one parameter object: every threshold of the robot, its sensors and the planner.

Each field carries its unit in its name, the paper's value as its default where the paper gives one
(Sasongko and Miura, Sections II-III; the section is cited in the description), its bounds and a
description. The CLI's ``--set NAME=VALUE``, the REST body and the browser's controls are all generated
from this model, so a threshold exists in exactly one place.

``Params`` is frozen: change it with :func:`Params.with_updates`, which validates every new value and
raises :class:`planner.errors.ParamError` naming the parameter, the value and the allowed range.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from planner.errors import ParamError


class Params(BaseModel):
    """Every parameter of a mission. Angles are in degrees here (the edge); code converts to radians."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)

    # --- maps -----------------------------------------------------------------------------------
    grid_resolution_m: float = Field(
        0.05,
        ge=0.02,
        le=0.5,
        description="Cell size of the ground-truth and the robot's occupancy grids.",
    )
    map_occupied_probability: float = Field(
        0.65,
        gt=0.5,
        lt=1.0,
        description="A cell whose occupancy probability exceeds this is occupied (II-A).",
    )
    map_free_probability: float = Field(
        0.35,
        gt=0.0,
        lt=0.5,
        description="A cell whose occupancy probability is below this is free (II-A).",
    )
    lidar_logodds_hit: float = Field(
        0.85, gt=0.0, le=5.0, description="Log-odds added to the cell a LIDAR beam ends in."
    )
    lidar_logodds_miss: float = Field(
        0.7,
        gt=0.0,
        le=5.0,
        description="Log-odds subtracted from each cell a LIDAR beam passes through; the default makes one pass enough to call a cell free.",
    )
    map_logodds_clamp: float = Field(
        5.0,
        ge=1.0,
        le=20.0,
        description="Log-odds are clamped to +/- this so the map can still change.",
    )

    # --- LIDAR (two 2D scanners giving 360 degrees, Sec. I / Fig. 1) ------------------------------
    lidar_max_range_m: float = Field(10.0, ge=1.0, le=60.0, description="Maximum LIDAR range.")
    lidar_angular_resolution_deg: float = Field(
        0.5,
        ge=0.1,
        le=5.0,
        description="Angle between successive LIDAR beams over the full 360 degrees.",
    )
    lidar_height_m: float = Field(
        0.3,
        ge=0.05,
        le=2.0,
        description="Height of the LIDAR scan plane; the ground truth grid is cut here.",
    )
    lidar_scan_spacing_m: float = Field(
        0.25,
        ge=0.05,
        le=5.0,
        description="The robot takes a LIDAR scan every this far while driving.",
    )

    # --- RGB-D camera (the paper's Kinect, Sec. II-C-2) -----------------------------------------
    camera_width_px: int = Field(640, ge=8, le=1920, description="RGB-D image width.")
    camera_height_px: int = Field(480, ge=6, le=1080, description="RGB-D image height.")
    camera_hfov_deg: float = Field(
        57.0, gt=5.0, lt=180.0, description="Horizontal field of view (II-C-2)."
    )
    camera_vfov_deg: float = Field(43.0, gt=5.0, lt=180.0, description="Vertical field of view.")
    depth_min_range_m: float = Field(
        0.5, ge=0.0, le=10.0, description="Nearest valid depth (II-C-2)."
    )
    depth_max_range_m: float = Field(
        8.0, gt=0.1, le=30.0, description="Farthest valid depth (II-C-2)."
    )
    camera_mount_height_m: float = Field(
        1.1, ge=0.1, le=3.0, description="Height of the camera's optical centre above the floor."
    )
    camera_tilt_deg: float = Field(
        -15.0,
        ge=-90.0,
        le=90.0,
        description="Camera pitch; negative looks down onto desk and shelf tops.",
    )
    camera_pan_positions: int = Field(
        7,
        ge=1,
        le=36,
        description="Images per observation, at evenly spaced pan angles over 360 deg (II-C-2, III-C).",
    )
    camera_time_per_image_s: float = Field(
        2.0, ge=0.0, le=60.0, description="Time to pan to and take one RGB-D image."
    )
    cloud_voxel_size_m: float = Field(
        0.02, ge=0.005, le=0.5, description="Edge of the voxel grid that accumulates the 3D cloud."
    )

    # --- robot (Pioneer 3-DX, Fig. 1) ------------------------------------------------------------
    robot_radius_m: float = Field(
        0.25,
        ge=0.05,
        le=1.0,
        description="Robot radius; paths keep this clear of occupied and unknown cells (III-B).",
    )
    robot_linear_speed_mps: float = Field(0.3, gt=0.0, le=3.0, description="Driving speed.")
    robot_turn_rate_deg_s: float = Field(
        45.0, gt=0.0, le=720.0, description="Turning rate in place."
    )

    # --- informative region and viewpoints (Sec. II-B, II-C) -------------------------------------
    informative_distance_m: float = Field(
        1.0,
        gt=0.0,
        le=5.0,
        description="Free cells within this distance of the room boundary are informative (II-B).",
    )
    coverage_threshold: float = Field(
        0.95,
        gt=0.0,
        le=1.0,
        description="th_c: share of the informative region the viewpoints must cover (II-C-1).",
    )
    max_incidence_deg: float = Field(
        80.0,
        gt=0.0,
        le=90.0,
        description="Largest angle between a cell's surface normal and the viewing ray (II-C-2).",
    )
    junction_max_rounds: int = Field(
        5,
        ge=1,
        le=50,
        description="Rounds of skeletonisation on the uncovered free space before giving up (II-C-1).",
    )
    set_cover_solver: Literal["greedy", "ilp"] = Field(
        "greedy",
        description="Set cover solver inside GHEC: the paper's greedy, or the exact integer program (II-C-3).",
    )
    ghec_hausdorff_tolerance_m: float = Field(
        0.25,
        gt=0.0,
        le=10.0,
        description="GHEC stops when successive solutions are closer than this (Hausdorff, II-C-3).",
    )
    ghec_max_iterations: int = Field(
        10, ge=1, le=100, description="Cap on GHEC iterations (II-C-3)."
    )

    # --- exploration (Sec. III-A) ---------------------------------------------------------------
    frontier_cluster_distance_m: float = Field(
        0.25,
        gt=0.0,
        le=5.0,
        description="th_d: frontier cells closer than this join one cluster (III-A).",
    )
    frontier_min_cluster_size: int = Field(
        13,
        ge=1,
        le=10000,
        description="th_n: clusters with at most this many cells are ignored (III-A).",
    )
    frontier_snap_distance_m: float = Field(
        1.0,
        ge=0.0,
        le=10.0,
        description="A frontier's target is the nearest reachable traversable cell within this of its centroid (III-A; the paper does not say).",
    )

    exploration_recheck_distance_m: float = Field(
        1.0,
        gt=0.0,
        le=20.0,
        description="While driving to V_e the robot re-checks the frontiers every this many metres (III-A).",
    )

    # --- integration and re-planning (Sec. III-B) ------------------------------------------------
    replan_free_area_m2: float = Field(
        100.0,
        gt=0.0,
        le=10000.0,
        description="th_f: regenerate viewpoints when known free area grew this much (III-B).",
    )
    replan_target_shift_m: float = Field(
        5.0,
        gt=0.0,
        le=100.0,
        description="th_t: re-route when the exploration target moved farther than this (III-B).",
    )

    observation_min_new_cells: int = Field(
        20,
        ge=0,
        le=100000,
        description="A planned viewpoint that would now see fewer unobserved informative cells is dropped (III-B).",
    )

    observation_settle_distance_m: float = Field(
        0.0,
        ge=0.0,
        le=20.0,
        description="While exploring, informative cells closer than this to unknown space wait for a later generation (0: plan every known cell, as the paper).",
    )
    observation_closed_rooms_only: bool = Field(
        False,
        description="While exploring, plan only rooms (free space cut at doors) with no frontier left that join at most one other room (not corridors), each once, and count th_f over their free area; an extension beyond the paper's III-B (False: plan every known cell, as the paper).",
    )
    observation_room_coverage_threshold: float = Field(
        0.8,
        gt=0.0,
        le=1.0,
        description="With observation_closed_rooms_only, the share of a closed room's informative cells its generation covers; the map's generation covers th_c of all (extension beyond III-B).",
    )
    room_door_width_m: float = Field(
        1.2,
        gt=0.0,
        le=5.0,
        description="With observation_closed_rooms_only, the widest opening that separates two rooms (the bundled worlds' doors are 1.0-1.2 m, their corridors about 2 m).",
    )
    room_min_core_area_m2: float = Field(
        0.5,
        ge=0.0,
        le=100.0,
        description="With observation_closed_rooms_only, room cores smaller than this are nooks between furniture, not rooms.",
    )
    route_exploration_last: bool = Field(
        False,
        description="Order V = V_e ∪ V_o as an open path that must end at V_e (visit known viewpoints before leaving known space) instead of the paper's free end (III-B).",
    )

    # --- mission ending (Sec. IV) -----------------------------------------------------------------
    mission_time_limit_s: float = Field(
        7200.0, gt=0.0, le=1e6, description="Simulated-time cap; a mission past it ends 'timeout'."
    )
    stuck_time_s: float = Field(
        900.0,
        gt=0.0,
        le=1e6,
        description="A mission that makes no progress for this simulated time ends 'stuck'.",
    )

    def with_updates(self, updates: dict[str, Any]) -> Params:
        """A copy with ``updates`` applied and validated. Raises ParamError naming the bad parameter."""
        unknown = sorted(set(updates) - set(type(self).model_fields))
        if unknown:
            raise ParamError(
                unknown[0],
                updates[unknown[0]],
                f"unknown parameter; known: {', '.join(sorted(type(self).model_fields))}",
            )
        merged = {**self.model_dump(), **updates}
        return validate_params(merged)

    @property
    def camera_hfov_rad(self) -> float:
        return math.radians(self.camera_hfov_deg)

    @property
    def max_incidence_rad(self) -> float:
        return math.radians(self.max_incidence_deg)


#: Prefixes of the fields that describe the robot, its sensors and its maps: the simulator and the
#: robot's map are built from them at reset, so they change only with a Reset, not mid-mission.
RESET_ONLY_PREFIXES = ("grid_", "map_", "lidar_", "camera_", "depth_", "robot_", "cloud_")


def reset_only(name: str) -> bool:
    """Whether parameter ``name`` takes effect only at a Reset (see RESET_ONLY_PREFIXES)."""
    return name.startswith(RESET_ONLY_PREFIXES)


def validate_params(values: dict[str, Any]) -> Params:
    """Build Params from a dict, turning pydantic's error into one ParamError naming the field."""
    try:
        params = Params.model_validate(values)
    except ValidationError as exc:
        err = exc.errors()[0]
        name = ".".join(str(p) for p in err.get("loc", ())) or "params"
        raise ParamError(name, err.get("input"), _allowed(name, err["msg"])) from None
    if params.depth_min_range_m >= params.depth_max_range_m:
        raise ParamError(
            "depth_min_range_m",
            params.depth_min_range_m,
            f"must be below depth_max_range_m ({params.depth_max_range_m})",
        )
    return params


def param_bounds(name: str) -> tuple[float | None, float | None]:
    """(lower, upper) bounds of a numeric parameter from its Field metadata, None where open."""
    field = Params.model_fields[name]
    lo = hi = None
    for meta in field.metadata:
        for attr in ("ge", "gt"):
            if getattr(meta, attr, None) is not None:
                lo = getattr(meta, attr)
        for attr in ("le", "lt"):
            if getattr(meta, attr, None) is not None:
                hi = getattr(meta, attr)
    return lo, hi


def param_unit(name: str) -> str:
    """The unit a parameter's name ends in ('m', 'm2', 's', 'deg', 'px', ...) or '' when unitless."""
    for suffix, unit in (
        ("_m2", "m²"),
        ("_mps", "m/s"),
        ("_deg_s", "deg/s"),
        ("_deg", "deg"),
        ("_px", "px"),
        ("_m", "m"),
        ("_s", "s"),
    ):
        if name.endswith(suffix):
            return unit
    return ""


def parse_param_assignment(text: str) -> tuple[str, Any]:
    """Parse ``NAME=VALUE`` from the CLI into (name, raw value); pydantic converts the value's type."""
    if "=" not in text:
        raise ParamError(text, None, "expected NAME=VALUE")
    name, _, raw = text.partition("=")
    name = name.strip()
    if name not in Params.model_fields:
        raise ParamError(
            name, raw, f"unknown parameter; known: {', '.join(sorted(Params.model_fields))}"
        )
    return name, raw.strip()


def _allowed(name: str, msg: str) -> str:
    if name in Params.model_fields:
        lo, hi = param_bounds(name)
        if lo is not None or hi is not None:
            return f"{msg} (allowed range {lo} to {hi})"
    return msg
