"""``vantage worlds``: the bundled worlds (``worlds/*.yaml``) with their sizes and descriptions."""

from __future__ import annotations

import argparse
import json

from planner.sim.loaders import bundled_worlds, load_world

NAME = "worlds"
HELP = "List the bundled worlds with their sizes."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print a JSON list")


def run(args: argparse.Namespace) -> int:
    rows = []
    for name in bundled_worlds():
        world = load_world(name)
        rows.append(
            {
                "name": name,
                "width_m": world.width_m,
                "height_m": world.height_m,
                "description": world.metadata.get("description", ""),
            }
        )
    if args.json:
        print(json.dumps(rows))
        return 0
    for row in rows:
        size = f"{row['width_m']:g} m x {row['height_m']:g} m"
        print(f"{row['name']:10s} {size:16s} {row['description']}")
    return 0
