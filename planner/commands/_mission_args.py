"""Arguments shared by the mission commands (run, compare, serve): world, start, ``--set``."""

from __future__ import annotations

import argparse

from planner.params import Params, parse_param_assignment
from planner.sim.loaders import load_world, parse_start
from planner.sim.world import Pose2D, World


def add_world_arguments(parser: argparse.ArgumentParser, default_world: str | None = None) -> None:
    parser.add_argument(
        "--world",
        required=default_world is None,
        default=default_world,
        metavar="NAME|PATH",
        help="a bundled world (see `vantage worlds`), a world YAML, a ROS map YAML or a HouseExpo JSON",
    )
    parser.add_argument(
        "--start", metavar="X,Y[,THETA]", help="start pose: x and y in metres, heading in degrees"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter (any field of Params; see `vantage params`), repeatable",
    )


def params_from_args(args: argparse.Namespace) -> Params:
    """Params with every ``--set NAME=VALUE`` applied and validated (ParamError names the field)."""
    updates = dict(parse_param_assignment(text) for text in args.set)
    return Params().with_updates(updates) if updates else Params()


def world_from_args(args: argparse.Namespace) -> tuple[World, Pose2D | None]:
    world = load_world(args.world)
    start = parse_start(args.start) if args.start else None
    return world, start
