"""``vantage bench``: every benchmark, measured in one run, printed as one JSON object.

Benchmarks live in ``planner.bench``; each module there exposes ``run(quick: bool) -> dict`` whose keys
are merged into the one object. Ratios are against references measured in the same process, because
this machine is shared and absolute timings drift.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import sys

import planner.bench

NAME = "bench"
HELP = "Run the benchmarks and print their figures (one JSON object with --json)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="smaller inputs, for a fast look")
    parser.add_argument(
        "--only", action="append", default=[], metavar="MODULE", help="run only these bench modules"
    )


def run(args: argparse.Namespace) -> int:
    figures: dict[str, object] = {}
    names = sorted(m.name for m in pkgutil.iter_modules(planner.bench.__path__))
    for name in names:
        if args.only and name not in args.only:
            continue
        module = importlib.import_module(f"planner.bench.{name}")
        if not args.json:
            print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        figures.update(module.run(quick=args.quick))
    if args.json:
        print(json.dumps(figures, sort_keys=True))
    else:
        for key, value in sorted(figures.items()):
            print(f"{key:40s} {value}")
    return 0
