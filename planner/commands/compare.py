"""``vantage compare``: the paper's Table I on any world: both strategies over several seeds."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from planner.commands._mission_args import add_world_arguments, params_from_args, world_from_args
from planner.io.atomic import atomic_write_bytes
from planner.mission.compare import compare_strategies

NAME = "compare"
HELP = "Run both strategies over seeds and write table.md and table.json in the layout of Table I."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_world_arguments(parser)
    parser.add_argument(
        "--seeds", type=int, default=3, metavar="K", help="seeds 0..K-1 (default 3)"
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="missions run at once in worker processes (default: the CPUs this process may use)",
    )
    parser.add_argument("--out", required=True, metavar="DIR")


def run(args: argparse.Namespace) -> int:
    if args.seeds < 1:
        print(
            f"vantage compare: error: --seeds must be at least 1, got {args.seeds}", file=sys.stderr
        )
        return 2
    if args.jobs is not None and args.jobs < 1:
        print(
            f"vantage compare: error: --jobs must be at least 1, got {args.jobs}", file=sys.stderr
        )
        return 2
    jobs = args.jobs if args.jobs is not None else len(os.sched_getaffinity(0))
    params = params_from_args(args)
    world, start = world_from_args(args)
    if start is not None:
        world = world.__class__(**{**world.__dict__, "start": start})

    def progress(strategy: str, seed: int, m: dict) -> None:
        print(
            f"{strategy:10s} seed {seed}: {m['status']}, {m['observation_viewpoints_visited']} viewpoints, "
            f"{m['total_time_s']:.1f} s, {m['travelled_distance_m']:.1f} m, coverage {m['informative_coverage']:.3f}",
            file=sys.stderr,
            flush=True,
        )

    table = compare_strategies(world, params, list(range(args.seeds)), progress=progress, jobs=jobs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "table.json", (json.dumps(table.to_dict(), indent=2) + "\n").encode())
    markdown = table.to_markdown()
    atomic_write_bytes(out / "table.md", markdown.encode())
    print(markdown)
    return 0
