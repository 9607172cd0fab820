"""The paper's experiment (Sec. IV, Table I): both strategies on one world, over several seeds.

``compare_strategies`` runs Strategy 1 (integrated) and Strategy 2 (separate) headless for each seed and
tabulates what Table I reports (visited observation viewpoints, total time, travelled distance) as mean
and standard deviation over seeds, the ratio integrated / separate for time and distance, and, for the
paper's own environments ``env_a`` and ``env_b``, the paper's figures beside ours.

The paper's claim is about each run (the same viewpoints, less time, less travel), and the means can hide
how often it holds, so the table also pairs the strategies seed by seed: on how many seeds Strategy 1
was faster, travelled less, visited within one viewpoint of Strategy 2, and all three at once.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import dataclass, field

from planner.params import Params
from planner.sim.world import World

STRATEGIES = ("integrated", "separate")

#: Table I of the paper: (viewpoints, total time s, travelled distance m) per strategy.
PAPER_TABLE_I: dict[str, dict[str, tuple[int, float, float]]] = {
    "env_a": {"integrated": (6, 654.1, 44.54), "separate": (6, 885.91, 78.66)},
    "env_b": {"integrated": (4, 323.98, 32.97), "separate": (4, 510.39, 60.99)},
}

ROWS = (
    ("observation_viewpoints_visited", "Number of the visited observation viewpoints", ""),
    ("total_time_s", "Total time", " s"),
    ("travelled_distance_m", "Travelled distance", " m"),
)


@dataclass(frozen=True)
class Stat:
    mean: float
    std: float
    n: int

    @classmethod
    def of(cls, values: list[float]) -> Stat:
        return cls(
            statistics.fmean(values),
            statistics.pstdev(values) if len(values) > 1 else 0.0,
            len(values),
        )


@dataclass(frozen=True)
class ComparisonTable:
    """Table I for one world. ``runs[strategy]`` holds each seed's metrics dict (metrics.json content)."""

    world: str
    seeds: tuple[int, ...]
    runs: dict[str, list[dict]] = field(default_factory=dict)

    def stat(self, strategy: str, key: str) -> Stat:
        return Stat.of([float(r[key]) for r in self.runs[strategy]])

    def ratio(self, key: str) -> float | None:
        """Mean integrated / mean separate; None when the separate mean is 0 (no ratio exists).

        None rather than NaN so that table.json stays JSON (NaN is not a JSON value).
        """
        sep = self.stat("separate", key).mean
        return self.stat("integrated", key).mean / sep if sep > 0 else None

    def paired(self) -> dict[str, int]:
        """Seed by seed, Strategy 1 against Strategy 2 (the same seed, hence the same start and
        generator): how many seeds S1 took less total time (``faster``), travelled less
        (``shorter``), visited within one observation viewpoint of S2 (``viewpoints_within_one``),
        and all three at once (``all_three``), out of ``seeds``."""
        pairs = list(zip(self.runs["integrated"], self.runs["separate"], strict=True))
        faster = [a["total_time_s"] < b["total_time_s"] for a, b in pairs]
        shorter = [a["travelled_distance_m"] < b["travelled_distance_m"] for a, b in pairs]
        within = [
            abs(a["observation_viewpoints_visited"] - b["observation_viewpoints_visited"]) <= 1
            for a, b in pairs
        ]
        return {
            "seeds": len(self.seeds),
            "faster": sum(faster),
            "shorter": sum(shorter),
            "viewpoints_within_one": sum(within),
            "all_three": sum(
                f and s and w for f, s, w in zip(faster, shorter, within, strict=True)
            ),
        }

    def to_dict(self) -> dict:
        rows = {}
        for key, _, _ in ROWS:
            rows[key] = {
                s: {"mean": self.stat(s, key).mean, "std": self.stat(s, key).std}
                for s in STRATEGIES
            }
        out = {
            "world": self.world,
            "seeds": list(self.seeds),
            "rows": rows,
            "ratio_integrated_over_separate": {
                "total_time_s": self.ratio("total_time_s"),
                "travelled_distance_m": self.ratio("travelled_distance_m"),
            },
            "paired": self.paired(),
            "status": {s: [r["status"] for r in self.runs[s]] for s in STRATEGIES},
            "informative_coverage": {
                s: [r["informative_coverage"] for r in self.runs[s]] for s in STRATEGIES
            },
            "runs": self.runs,
        }
        paper = PAPER_TABLE_I.get(self.world)
        if paper:
            out["paper"] = {
                s: dict(zip([k for k, _, _ in ROWS], paper[s], strict=True)) for s in STRATEGIES
            }
            out["paper_ratio_integrated_over_separate"] = {
                "total_time_s": paper["integrated"][1] / paper["separate"][1],
                "travelled_distance_m": paper["integrated"][2] / paper["separate"][2],
            }
        return out

    def to_markdown(self) -> str:
        paper = PAPER_TABLE_I.get(self.world)
        head = "| | Strategy 1 (integrated) | Strategy 2 (separate) | ratio 1/2 |"
        sep = "| --- | --- | --- | --- |"
        if paper:
            head += " paper S1 | paper S2 | paper ratio |"
            sep += " --- | --- | --- |"
        lines = [
            f"Table I on `{self.world}`, seeds {', '.join(map(str, self.seeds))} (mean ± std)",
            "",
            head,
            sep,
        ]
        for i, (key, label, unit) in enumerate(ROWS):
            a, b = self.stat("integrated", key), self.stat("separate", key)
            digits = 1
            r = None if i == 0 else self.ratio(key)
            ratio = "" if i == 0 else ("n/a" if r is None else f"{r:.2f}")
            row = f"| {label} | {a.mean:.{digits}f} ± {a.std:.{digits}f}{unit} | {b.mean:.{digits}f} ± {b.std:.{digits}f}{unit} | {ratio} |"
            if paper:
                pa, pb = paper["integrated"][i], paper["separate"][i]
                pratio = "" if i == 0 else f"{pa / pb:.2f}"
                row += f" {pa}{unit} | {pb}{unit} | {pratio} |"
            lines.append(row)
        status = {s: sorted({r["status"] for r in self.runs[s]}) for s in STRATEGIES}
        cov = {s: min(r["informative_coverage"] for r in self.runs[s]) for s in STRATEGIES}
        lines += [
            "",
            f"Status: integrated {', '.join(status['integrated'])}; separate {', '.join(status['separate'])}. "
            f"Lowest informative coverage: integrated {cov['integrated']:.3f}, separate {cov['separate']:.3f}.",
        ]
        lines += ["", self._time_breakdown_line()]
        p = self.paired()
        lines += [
            "",
            f"Seed by seed, Strategy 1 was faster on {p['faster']} of {p['seeds']} seeds, shorter on "
            f"{p['shorter']}, within one viewpoint of Strategy 2 on {p['viewpoints_within_one']}, "
            f"and all three on {p['all_three']}.",
            "",
            "| seed | viewpoints S1 : S2 | total time S1 : S2 | travelled distance S1 : S2 |",
            "| --- | --- | --- | --- |",
        ]
        for seed, a, b in zip(
            self.seeds, self.runs["integrated"], self.runs["separate"], strict=True
        ):
            lines.append(
                f"| {seed} | {a['observation_viewpoints_visited']} : {b['observation_viewpoints_visited']} "
                f"| {a['total_time_s']:.1f} : {b['total_time_s']:.1f} s "
                f"| {a['travelled_distance_m']:.1f} : {b['travelled_distance_m']:.1f} m |"
            )
        return "\n".join(lines) + "\n"

    def _time_breakdown_line(self) -> str:
        """Mean driving / turning / observing time per strategy (runs without the breakdown, from
        older metrics.json files, are left out)."""
        parts = []
        for label, strategy in (("Strategy 1", "integrated"), ("Strategy 2", "separate")):
            rows = [r["time_breakdown_s"] for r in self.runs[strategy] if "time_breakdown_s" in r]
            if not rows:
                return "Time by activity: not recorded."
            mean = {k: statistics.fmean(float(r[k]) for r in rows) for k in rows[0]}
            parts.append(
                f"{label} drove {mean['driving']:.1f} s, turned in place {mean['turning']:.1f} s "
                f"and observed {mean['observing']:.1f} s"
            )
        return "Time by activity (mean): " + "; ".join(parts) + "."


def run_mission_metrics(world: World, params: Params, seed: int, strategy: str) -> dict:
    """One headless mission to its end; its ``metrics.json`` content (a worker's job)."""
    from planner.mission.artifacts import metrics_dict
    from planner.mission.session import Session

    session = Session()
    session.reset(world, params, seed, strategy)
    session.run()
    return metrics_dict(session)


def compare_strategies(
    world: World,
    params: Params,
    seeds: list[int],
    progress: Callable[[str, int, dict], None] | None = None,
    jobs: int = 1,
) -> ComparisonTable:
    """Run both strategies for every seed (headless) and tabulate Table I.

    Args:
        jobs: missions run at once. 1 runs them one after another in this process; more runs them in
            that many worker processes (started with ``spawn``, so a caller's threads are not
            copied). Missions are independent and deterministic, so the table does not depend on
            ``jobs``; ``progress`` is then called in completion order.
    """
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, got {jobs}")
    order = [(seed, strategy) for seed in seeds for strategy in STRATEGIES]
    results: dict[tuple[int, str], dict] = {}
    if jobs == 1 or len(order) == 1:
        for seed, strategy in order:
            results[seed, strategy] = run_mission_metrics(world, params, seed, strategy)
            if progress is not None:
                progress(strategy, seed, results[seed, strategy])
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(min(jobs, len(order)), mp_context=context) as pool:
            futures = {
                pool.submit(run_mission_metrics, world, params, seed, strategy): (seed, strategy)
                for seed, strategy in order
            }
            for future in as_completed(futures):
                seed, strategy = futures[future]
                results[seed, strategy] = future.result()
                if progress is not None:
                    progress(strategy, seed, results[seed, strategy])
    runs = {s: [results[seed, s] for seed in seeds] for s in STRATEGIES}
    return ComparisonTable(world=world.name, seeds=tuple(seeds), runs=runs)
