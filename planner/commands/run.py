"""``vantage run``: one mission, headless, with its artifacts (the paper's Sec. IV run for one strategy)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planner.commands._mission_args import add_world_arguments, params_from_args, world_from_args
from planner.mission.artifacts import metrics_dict, write_artifacts
from planner.mission.session import Session
from planner.mission.snapshot import Snapshot

NAME = "run"
HELP = (
    "Run one mission (integrated or separate strategy) and write its metrics, maps, cloud and mesh."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_world_arguments(parser)
    parser.add_argument("--strategy", choices=["integrated", "separate"], default="integrated")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the mission's random generator"
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the artifacts")
    parser.add_argument(
        "--figures", action="store_true", help="also write figures like the paper's Figs. 3-11"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def _progress(snap: Snapshot) -> None:
    m = snap.metrics
    # Reading m.cloud_points would wait for the background integrator; the line does not.
    cloud = m.cloud_points if snap.cloud.ready else "(adding)"
    print(
        f"[{snap.step:4d}] t={m.t_s:7.1f}s  {snap.event:14s} dist={m.travelled_distance_m:6.1f}m "
        f"free={m.explored_free_area_m2:6.1f}m2 cov={m.informative_coverage:5.3f} "
        f"views={m.observation_viewpoints_visited:2d} cloud={cloud}",
        file=sys.stderr,
        flush=True,
    )


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    world, start = world_from_args(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"vantage run: error: --out {out}: exists and is not a folder", file=sys.stderr)
        return 2
    session = Session()
    session.reset(world, params, args.seed, args.strategy, start=start)
    snap = session.run(on_step=None if args.quiet else _progress)
    metrics = metrics_dict(session)  # once: the 3D score in it is a KD-tree over the whole cloud
    write_artifacts(session, out, metrics)
    if args.figures:
        from planner.render.layers import write_figures

        write_figures(snap, out / "figures")
    summary = {
        k: metrics[k]
        for k in (
            "status",
            "observation_viewpoints_visited",
            "total_time_s",
            "travelled_distance_m",
            "informative_coverage",
            "informative_surface_coverage_3d",
            "wall_time_s",
        )
    }
    print(json.dumps(summary))
    print(f"{snap.status}: {snap.status_reason}; artifacts in {out}", file=sys.stderr)
    return 0
