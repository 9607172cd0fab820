"""``vantage info`` and ``vantage worlds`` through the real CLI entry point."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from planner.cli import main
from planner.params import Params
from planner.sim.ground_truth import ground_truth_grid
from planner.sim.loaders import load_world

MAPS = Path(__file__).resolve().parents[2] / ".." / "shared" / "maps"


def _info_json(capsys, *argv: str) -> dict:
    assert main(["info", *argv, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    return json.loads(out)


def test_info_json_on_a_bundled_world(capsys):
    info = _info_json(capsys, "env_a")
    assert set(info) == {"name", "width_m", "height_m", "free_area_m2", "start"}
    assert (info["name"], info["width_m"], info["height_m"]) == ("env_a", 20.0, 20.0)
    params = Params()
    truth = ground_truth_grid(load_world("env_a"), params.grid_resolution_m, params.lidar_height_m)
    assert info["free_area_m2"] == pytest.approx(truth.free_area_m2())
    assert 250 < info["free_area_m2"] < 400  # most of the 400 m2 floor, less walls and furniture
    assert info["start"] == {"x_m": 1.5, "y_m": 10.0, "theta_rad": 0.0}


def test_info_start_override_in_degrees(capsys):
    info = _info_json(capsys, "env_b", "--start", "5,10,90")
    assert info["start"]["x_m"] == 5.0 and info["start"]["y_m"] == 10.0
    assert info["start"]["theta_rad"] == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    ("relative", "name", "size"),
    [
        ("ros/turtlebot3_world.yaml", "turtlebot3_world", (19.2, 19.2)),
        (
            "houseexpo/011bef0381ddca9381a7aeb1d0b0777d.json",
            "011bef0381ddca9381a7aeb1d0b0777d",
            (7.3, 4.85),
        ),
    ],
)
def test_info_json_on_imported_plans(capsys, relative, name, size):
    info = _info_json(capsys, str(MAPS / relative))
    assert info["name"] == name
    assert (info["width_m"], info["height_m"]) == pytest.approx(size)
    assert info["free_area_m2"] > 10
    assert info["start"]["theta_rad"] == 0.0  # the default start


def test_info_plain_text(capsys):
    assert main(["info", "env_b"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["world", "env_b"]
    assert out[1].split()[1:] == ["10.00", "m", "x", "20.00", "m"]
    assert out[3].startswith("start") and "heading 90.0 deg" in out[3]


def test_info_on_a_bad_file_prints_one_line_and_exits_2(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(
        "size: [4, 4]\nfurniture:\n  - {kind: desk, center: [1, 1], size: [-1, 2], height_m: 0.75}\n"
    )
    assert main(["info", str(path), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (
        f"vantage info: error: {path}: furniture[0].size: must be two positive numbers [length, depth] in metres, got [-1, 2]\n"
    )


def test_info_on_a_truncated_pgm_names_the_image(tmp_path, capsys):
    (tmp_path / "m.pgm").write_bytes(b"P5\n4 4\n255\n" + bytes(10))
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    assert main(["info", str(tmp_path / "m.yaml")]) == 2
    err = capsys.readouterr().err
    assert (
        err
        == f"vantage info: error: {tmp_path / 'm.pgm'}: pixels: truncated: 4x4 image needs 16 bytes, file has 10\n"
    )


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["info", "env_a", "--start", "0.05,0.05"], "start (0.050, 0.050) is on an occupied cell"),
        (["info", "env_a", "--start", "1,2,3,4"], "expected X,Y or X,Y,THETA"),
        (
            ["info", "no_such_world"],
            "no_such_world: no such world or file; bundled worlds: env_a, env_b",
        ),
    ],
)
def test_info_user_errors_exit_2(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("vantage info: error: ") and words in err and err.count("\n") == 1


def test_worlds_lists_the_bundled_worlds(capsys):
    assert main(["worlds"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == ["env_a", "env_b"]
    assert "20 m x 20 m" in lines[0] and "10 m x 20 m" in lines[1]
    assert main(["worlds", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["name"], r["width_m"], r["height_m"]) for r in rows] == [
        ("env_a", 20.0, 20.0),
        ("env_b", 10.0, 20.0),
    ]
    assert all(r["description"] for r in rows)
