"""``vantage run`` and ``vantage compare`` through the real CLI entry point, and Table I's layout.

Missions run on ``tests/data/tiny_two_rooms.yaml`` with a small camera; every user error must come
back as exit code 2 and one line on stderr naming what is wrong, before any mission starts.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import pytest

from planner.cli import main
from planner.mission.artifacts import ARTIFACTS
from planner.mission.compare import PAPER_TABLE_I, ComparisonTable

TINY = str(Path(__file__).resolve().parents[1] / "data" / "tiny_two_rooms.yaml")
FAST = [
    "--set",
    "camera_width_px=80",
    "--set",
    "camera_height_px=60",
    "--set",
    "lidar_angular_resolution_deg=1.0",
]
SUMMARY_KEYS = {
    "status",
    "observation_viewpoints_visited",
    "total_time_s",
    "travelled_distance_m",
    "informative_coverage",
    "informative_surface_coverage_3d",
    "wall_time_s",
}


def _strict_json(text: str):
    def refuse(name):
        raise AssertionError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    # capsys is function-scoped; one run is shared by the module, so capture by hand.
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(
            [
                *("run", "--world", TINY, "--strategy", "separate", "--seed", "2"),
                *("--out", str(out), *FAST),
            ]
        )
    return code, stdout.getvalue(), stderr.getvalue(), out


def test_run_writes_the_artifacts_and_prints_a_json_summary(finished_run):
    code, stdout, stderr, out = finished_run
    assert code == 0, stderr
    lines = stdout.splitlines()
    assert len(lines) == 1  # stdout is the summary only; progress goes to stderr
    summary = _strict_json(lines[0])
    assert set(summary) == SUMMARY_KEYS
    assert sorted(p.name for p in out.iterdir()) == sorted(ARTIFACTS)
    metrics = _strict_json((out / "metrics.json").read_text())
    for key in SUMMARY_KEYS:
        assert summary[key] == metrics[key], key
    assert (metrics["world"], metrics["strategy"], metrics["seed"]) == (
        "tiny_two_rooms",
        "separate",
        2,
    )
    assert metrics["status"] == "complete"
    assert metrics["params"]["camera_width_px"] == 80  # --set reached the mission
    assert metrics["params"]["lidar_angular_resolution_deg"] == 1.0


def test_run_shows_progress_and_the_end_on_stderr(finished_run):
    _, _, stderr, out = finished_run
    progress = [ln for ln in stderr.splitlines() if ln.startswith("[")]
    assert len(progress) >= 3
    assert "t=" in progress[0] and "cov=" in progress[0]
    last = stderr.splitlines()[-1]
    assert last.startswith("complete: ") and str(out) in last


def _error_line(capsys, argv: list[str]) -> str:
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"vantage {argv[0]}: error: ")
    return lines[0]


def test_an_unknown_parameter_is_one_line_naming_it(capsys, tmp_path):
    line = _error_line(
        capsys, ["run", "--world", TINY, "--out", str(tmp_path / "o"), "--set", "no_such=1"]
    )
    assert "no_such" in line and "unknown parameter" in line
    assert not (tmp_path / "o").exists()  # refused before anything ran


def test_an_out_of_range_parameter_names_the_range(capsys, tmp_path):
    line = _error_line(
        capsys,
        ["run", "--world", TINY, "--out", str(tmp_path / "o"), "--set", "coverage_threshold=7"],
    )
    assert "coverage_threshold" in line and "0.0 to 1.0" in line
    line = _error_line(
        capsys,
        ["run", "--world", TINY, "--out", str(tmp_path / "o"), "--set", "camera_width_px=wide"],
    )
    assert "camera_width_px" in line
    line = _error_line(
        capsys,
        ["run", "--world", TINY, "--out", str(tmp_path / "o"), "--set", "coverage_threshold"],
    )
    assert "NAME=VALUE" in line


def test_a_missing_world_file_is_named(capsys, tmp_path):
    line = _error_line(
        capsys, ["run", "--world", "/nonexistent.yaml", "--out", str(tmp_path / "o")]
    )
    assert "/nonexistent.yaml" in line and "no such" in line


def test_a_start_outside_the_map_is_refused(capsys, tmp_path):
    line = _error_line(
        capsys, ["run", "--world", TINY, "--out", str(tmp_path / "o"), "--start", "999,999", *FAST]
    )
    assert "999" in line and "outside" in line
    line = _error_line(
        capsys, ["run", "--world", TINY, "--out", str(tmp_path / "o"), "--start", "3.0,0.5", *FAST]
    )
    assert "occupied" in line  # the partition wall at x = 3
    line = _error_line(
        capsys, ["run", "--world", TINY, "--out", str(tmp_path / "o"), "--start", "1,two"]
    )
    assert "1,two" in line


def test_an_out_path_that_is_a_file_is_refused(capsys, tmp_path):
    target = tmp_path / "taken"
    target.write_text("not a folder")
    line = _error_line(capsys, ["run", "--world", TINY, "--out", str(target), *FAST])
    assert str(target) in line
    assert target.read_text() == "not a folder"


def test_an_unknown_strategy_is_a_usage_error(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["run", "--world", TINY, "--out", str(tmp_path), "--strategy", "greedy"])
    assert exc.value.code == 2
    assert "greedy" in capsys.readouterr().err


# --- compare -------------------------------------------------------------------------------------
def test_compare_writes_table_i_for_both_strategies(capsys, tmp_path):
    out = tmp_path / "cmp"
    assert main(["compare", "--world", TINY, "--seeds", "1", "--out", str(out), *FAST]) == 0
    captured = capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ["table.json", "table.md"]
    table = _strict_json((out / "table.json").read_text())
    assert table["world"] == "tiny_two_rooms" and table["seeds"] == [0]
    for key in ("observation_viewpoints_visited", "total_time_s", "travelled_distance_m"):
        assert set(table["rows"][key]) == {"integrated", "separate"}
        for strategy in ("integrated", "separate"):
            run = table["runs"][strategy][0]
            assert table["rows"][key][strategy] == {"mean": run[key], "std": 0.0}
    ratio = table["ratio_integrated_over_separate"]
    assert set(ratio) == {"total_time_s", "travelled_distance_m"}
    runs = table["runs"]
    assert ratio["travelled_distance_m"] == pytest.approx(
        runs["integrated"][0]["travelled_distance_m"] / runs["separate"][0]["travelled_distance_m"]
    )
    assert set(table["status"]) == {"integrated", "separate"}
    assert "paper" not in table  # the paper has figures for env_a and env_b only
    markdown = (out / "table.md").read_text()
    assert captured.out.strip() == markdown.strip()
    assert "Strategy 1 (integrated)" in markdown and "Strategy 2 (separate)" in markdown
    assert "paper" not in markdown
    assert "tiny_two_rooms" in markdown


def test_compare_gives_the_same_table_in_worker_processes(capsys, tmp_path):
    """--jobs runs missions in spawned workers; missions are deterministic, so only timings differ."""
    tables = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"cmp{jobs}"
        assert (
            main(
                [
                    "compare",
                    "--world",
                    TINY,
                    "--seeds",
                    "1",
                    "--jobs",
                    jobs,
                    "--out",
                    str(out),
                    *FAST,
                ]
            )
            == 0
        )
        tables[jobs] = _strict_json((out / "table.json").read_text())
    capsys.readouterr()
    timing = {"wall_time_s", "compute_time_s"}
    for strategy in ("integrated", "separate"):
        one, two = (
            {k: v for k, v in tables[j]["runs"][strategy][0].items() if k not in timing}
            for j in ("1", "2")
        )
        assert one == two
    assert tables["1"]["rows"] == tables["2"]["rows"]


def test_compare_refuses_zero_jobs(capsys, tmp_path):
    line = _error_line(
        capsys, ["compare", "--world", TINY, "--jobs", "0", "--out", str(tmp_path / "c")]
    )
    assert "--jobs" in line and "0" in line
    assert not (tmp_path / "c").exists()


def test_compare_needs_at_least_one_seed(capsys, tmp_path):
    line = _error_line(
        capsys, ["compare", "--world", TINY, "--seeds", "0", "--out", str(tmp_path / "c")]
    )
    assert "--seeds" in line
    assert not (tmp_path / "c").exists()


# --- Table I layout (fake runs: a unit test of the table) ------------------------------------------
def _run(strategy: str, seed: int, views: int, time_s: float, dist_m: float) -> dict:
    return {
        "strategy": strategy,
        "seed": seed,
        "status": "complete",
        "informative_coverage": 0.96,
        "observation_viewpoints_visited": views,
        "total_time_s": time_s,
        "travelled_distance_m": dist_m,
    }


def _table(world: str, separate_dist=(60.0, 64.0)) -> ComparisonTable:
    return ComparisonTable(
        world=world,
        seeds=(0, 1),
        runs={
            "integrated": [
                _run("integrated", 0, 4, 300.0, 30.0),
                _run("integrated", 1, 5, 340.0, 34.0),
            ],
            "separate": [
                _run("separate", 0, 4, 500.0, separate_dist[0]),
                _run("separate", 1, 4, 520.0, separate_dist[1]),
            ],
        },
    )


def test_table_i_statistics_and_ratios():
    table = _table("tiny").to_dict()
    assert table["rows"]["total_time_s"]["integrated"] == {"mean": 320.0, "std": 20.0}
    assert table["rows"]["observation_viewpoints_visited"]["separate"] == {"mean": 4.0, "std": 0.0}
    assert table["ratio_integrated_over_separate"]["total_time_s"] == pytest.approx(320 / 510)
    assert table["ratio_integrated_over_separate"]["travelled_distance_m"] == pytest.approx(32 / 62)
    assert "paper" not in table and "paper_ratio_integrated_over_separate" not in table


def test_table_i_on_env_b_shows_the_papers_figures_beside_ours():
    table = _table("env_b")
    data = table.to_dict()
    assert data["paper"] == {
        "integrated": {
            "observation_viewpoints_visited": 4,
            "total_time_s": 323.98,
            "travelled_distance_m": 32.97,
        },
        "separate": {
            "observation_viewpoints_visited": 4,
            "total_time_s": 510.39,
            "travelled_distance_m": 60.99,
        },
    }
    paper_ratio = data["paper_ratio_integrated_over_separate"]
    assert paper_ratio["total_time_s"] == pytest.approx(0.63, abs=0.005)  # the figures
    assert paper_ratio["travelled_distance_m"] == pytest.approx(0.54, abs=0.005)
    markdown = table.to_markdown()
    header = next(ln for ln in markdown.splitlines() if ln.startswith("| |"))
    assert header.count("|") - 1 == 7  # label, S1, S2, ratio, paper S1, paper S2, paper ratio
    rows = {
        ln.split("|")[1].strip(): ln
        for ln in markdown.splitlines()
        if ln.startswith("| ") and "---" not in ln
    }
    time_row = [c.strip() for c in rows["Total time"].split("|")[1:-1]]
    assert time_row == [
        "Total time",
        "320.0 ± 20.0 s",
        "510.0 ± 10.0 s",
        "0.63",
        "323.98 s",
        "510.39 s",
        "0.63",
    ]
    dist_row = [c.strip() for c in rows["Travelled distance"].split("|")[1:-1]]
    assert dist_row[3] == f"{32 / 62:.2f}" and dist_row[-1] == "0.54"
    assert PAPER_TABLE_I["env_a"]["integrated"] == (6, 654.1, 44.54)


def test_table_i_pairs_the_strategies_seed_by_seed():
    # Seed 0: S1 faster and shorter, same viewpoints. Seed 1: faster but longer (64 < 70), one more
    # viewpoint. Seed 2: slower, shorter, two more viewpoints.
    runs = {
        "integrated": [
            _run("integrated", 0, 4, 300.0, 30.0),
            _run("integrated", 1, 5, 340.0, 70.0),
            _run("integrated", 2, 6, 600.0, 40.0),
        ],
        "separate": [
            _run("separate", 0, 4, 500.0, 60.0),
            _run("separate", 1, 4, 520.0, 64.0),
            _run("separate", 2, 4, 520.0, 64.0),
        ],
    }
    table = ComparisonTable(world="tiny", seeds=(0, 1, 2), runs=runs)
    expected = {"seeds": 3, "faster": 2, "shorter": 2, "viewpoints_within_one": 2, "all_three": 1}
    assert table.paired() == expected
    assert table.to_dict()["paired"] == expected
    markdown = table.to_markdown()
    assert (
        "faster on 2 of 3 seeds, shorter on 2, within one viewpoint of Strategy 2 on 2, "
        "and all three on 1." in " ".join(markdown.split())
    )
    assert "Time by activity: not recorded." in markdown  # these fake runs have no breakdown
    per_seed = [ln for ln in markdown.splitlines() if ln.startswith("| 1 |")]
    assert per_seed == ["| 1 | 5 : 4 | 340.0 : 520.0 s | 70.0 : 64.0 m |"]


def test_table_i_shows_the_mean_time_by_activity():
    table = _table("tiny")
    for strategy, turning in (("integrated", (10.0, 30.0)), ("separate", (40.0, 60.0))):
        for run, turn_s in zip(table.runs[strategy], turning, strict=True):
            run["time_breakdown_s"] = {"driving": 100.0, "turning": turn_s, "observing": 28.0}
    line = next(ln for ln in table.to_markdown().splitlines() if ln.startswith("Time by"))
    assert line == (
        "Time by activity (mean): Strategy 1 drove 100.0 s, turned in place 20.0 s and observed "
        "28.0 s; Strategy 2 drove 100.0 s, turned in place 50.0 s and observed 28.0 s."
    )


def test_table_i_json_stays_json_when_a_ratio_is_undefined():
    """A separate run that never moved makes the distance ratio undefined: null, not NaN."""
    table = _table("tiny", separate_dist=(0.0, 0.0))
    text = json.dumps(table.to_dict())
    data = _strict_json(text)
    assert data["ratio_integrated_over_separate"]["travelled_distance_m"] is None
    assert math.isfinite(data["ratio_integrated_over_separate"]["total_time_s"])
    assert "nan" not in table.to_markdown().lower()
