"""``vantage info WORLD``: a world's name, size, free area and start pose.

WORLD is a bundled name (``vantage worlds``) or a path to a YAML world, a ROS map YAML or a HouseExpo
JSON. The free area is that of the ground truth (cut at the LIDAR height, at the default grid
resolution of :class:`planner.params.Params`); the start pose is ``--start`` if given, else the world
file's, else the documented default (``planner.sim.loaders.default_start``), and is checked to be on
free space with room for the robot.
"""

from __future__ import annotations

import argparse
import json
import math

from planner.params import Params
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.loaders import load_world, parse_start, resolve_start

NAME = "info"
HELP = "Describe a world: size, free area of its ground truth, start pose."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "world",
        metavar="WORLD",
        help="bundled world name, or a .yaml world / ROS map .yaml / HouseExpo .json",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--start",
        metavar="X,Y[,THETA]",
        help="start pose: metres in the world frame, THETA in degrees (default: the world's, else near the centre)",
    )


def describe(world_name: str, start_text: str | None, params: Params) -> dict[str, object]:
    """The JSON-able description ``vantage info --json`` prints."""
    world = load_world(world_name)
    override = parse_start(start_text) if start_text is not None else None
    truth = ground_truth_grid(world, params.grid_resolution_m, params.lidar_height_m)
    start = resolve_start(world, truth, params.robot_radius_m, override)
    return {
        "name": world.name,
        "width_m": round(world.width_m, 6),
        "height_m": round(world.height_m, 6),
        "free_area_m2": round(truth.free_area_m2(), 6),
        "start": {"x_m": start.x_m, "y_m": start.y_m, "theta_rad": start.theta_rad},
    }


def run(args: argparse.Namespace) -> int:
    info = describe(args.world, args.start, Params())
    if args.json:
        print(json.dumps(info))
        return 0
    start = info["start"]
    assert isinstance(start, dict)
    print(f"world      {info['name']}")
    print(f"size       {info['width_m']:.2f} m x {info['height_m']:.2f} m")
    print(f"free area  {info['free_area_m2']:.2f} m2 (ground truth at the LIDAR height)")
    print(
        f"start      x {start['x_m']:.2f} m, y {start['y_m']:.2f} m, heading {math.degrees(start['theta_rad']):.1f} deg"
    )
    return 0
