"""The package map holds: the ground truth never enters the planner, and the core stays pure.

Imports are read with ``ast`` (every ``import`` statement, at any depth, including those under
``if TYPE_CHECKING:``), so a lazy import inside a function counts as much as one at the top. A fresh
interpreter then imports the planner's side and reports which simulator modules came along with it
(the transitive check the static one cannot do).

The planner's side is ``planner/core``, ``planner/mapping`` and the robot's half of a mission
(``planner/mission/mission_planner.py``, ``planner/mission/strategies.py``). From the simulator it
may only name the plain data types its sensors return.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import subprocess
import sys
import typing
from pathlib import Path

import numpy as np

import planner
from planner.sim.simulator import RobotBody

ROOT = Path(planner.__file__).resolve().parent
PLANNER_SIDE = sorted(
    [
        *(ROOT / "core").glob("*.py"),
        *(ROOT / "mapping").glob("*.py"),
        ROOT / "mission" / "mission_planner.py",
        ROOT / "mission" / "strategies.py",
    ]
)
#: What the planner's side may import from planner.sim: sensor data types, nothing that holds the world.
ALLOWED_SIM_NAMES = {
    ("planner.sim.lidar", "LidarScan"),
    ("planner.sim.camera", "DepthCapture"),
    ("planner.sim.world", "Pose2D"),
}
#: Libraries of the server side; planner/ never imports them (planner/commands/serve.py wires them).
SERVER_SIDE = ("viser", "fastapi", "starlette", "uvicorn", "server", "threading", "http")


@dataclasses.dataclass(frozen=True)
class Imported:
    file: str
    line: int
    module: str  # absolute module name
    name: str | None  # the name taken from it (``from m import name``), None for ``import m``


def imports_of(path: Path) -> list[Imported]:
    """Every import in ``path``, relative ones resolved against its package."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = ".".join(path.relative_to(ROOT.parent).with_suffix("").parts[:-1])
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [Imported(str(path), node.lineno, a.name, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, module] if module else base)
            found += [Imported(str(path), node.lineno, module, a.name) for a in node.names]
    return found


def _top(module: str) -> str:
    return module.split(".")[0]


def test_the_planner_side_files_exist():
    names = {p.relative_to(ROOT).as_posix() for p in PLANNER_SIDE}
    assert {"core/frontiers.py", "mapping/occupancy.py", "mission/mission_planner.py"} <= names
    assert len(names) >= 12


def test_the_planner_side_imports_only_sensor_data_types_from_the_simulator():
    sim_imports = [
        i
        for path in PLANNER_SIDE
        for i in imports_of(path)
        if i.module == "planner.sim" or i.module.startswith("planner.sim.")
    ]
    bad = [i for i in sim_imports if (i.module, i.name) not in ALLOWED_SIM_NAMES]
    assert not bad, "\n".join(f"{i.file}:{i.line}: {i.module} {i.name or ''}" for i in bad)
    # Today: LidarScan in mapping/occupancy.py (under TYPE_CHECKING) and mission/mission_planner.py.
    assert {i.name for i in sim_imports} >= {"LidarScan"}


def test_the_allowed_sensor_types_are_plain_data_without_the_world():
    from planner.sim.camera import DepthCapture
    from planner.sim.lidar import LidarScan
    from planner.sim.world import Pose2D

    for cls in (LidarScan, DepthCapture, Pose2D):
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
        hints = typing.get_type_hints(cls)
        for name, hint in hints.items():
            allowed = (np.ndarray, float, int, Pose2D)
            assert hint in allowed, f"{cls.__name__}.{name}: {hint} is not plain data"


def test_importing_the_planner_side_loads_no_simulator_module_that_holds_the_world():
    modules = [
        ".".join(p.relative_to(ROOT.parent).with_suffix("").parts)
        for p in PLANNER_SIDE
        if p.name != "__init__.py"
    ]
    code = (
        "import importlib, json, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    loaded = json.loads(
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout
    )
    sim = {m for m in loaded if m.startswith("planner.sim")}
    assert sim <= {"planner.sim", "planner.sim.lidar", "planner.sim.camera", "planner.sim.world"}, (
        sim
    )
    assert not {m for m in loaded if _top(m) in {"viser", "fastapi", "uvicorn", "server"}}


def test_the_mission_planner_never_names_the_ground_truth():
    for path in (ROOT / "mission" / "mission_planner.py", ROOT / "mission" / "strategies.py"):
        text = path.read_text()
        assert "ground_truth" not in text, path
        assert "face_index" not in text, path  # which mesh face a pixel hit is the sim's knowledge


def test_the_planner_side_reads_no_private_attribute_of_what_it_is_handed():
    """No ``body._sim`` and the like: the mission planner uses the RobotBody's public surface only.

    Checked where the body is handed in (the mission files); the core's modules may call their own
    module-private helpers on their own value objects.
    """
    for path in (ROOT / "mission" / "mission_planner.py", ROOT / "mission" / "strategies.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name) and node.value.id in {"self", "cls"})
            ):
                raise AssertionError(f"{path}:{node.lineno}: reads private attribute .{node.attr}")


def test_the_robot_body_exposes_sensors_and_motion_only():
    public = {n for n in dir(RobotBody) if not n.startswith("_")}
    assert public == {
        "pose",
        "t_s",
        "travelled_distance_m",
        "trajectory",
        "time_breakdown_s",  # its own clock: how long it drove, turned and took images
        "scan",
        "capture",
        "drive",
    }


def test_the_mission_planner_is_never_handed_the_simulator():
    """Its methods take the RobotBody, never the Simulator (which holds the ground truth)."""
    tree = ast.parse((ROOT / "mission" / "mission_planner.py").read_text())
    planner_class = next(
        n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "MissionPlanner"
    )
    offending = [
        f"MissionPlanner.{fn.name}({arg.arg}) at line {fn.lineno}"
        for fn in planner_class.body
        if isinstance(fn, ast.FunctionDef)
        for arg in fn.args.args + fn.args.kwonlyargs
        if arg.arg in {"sim", "simulator", "world", "scene", "ground_truth"}
    ]
    assert not offending, offending


def test_the_core_stays_pure():
    """planner/core: no simulator, server, threads, file I/O or global random generator."""
    for path in sorted((ROOT / "core").glob("*.py")):
        for i in imports_of(path):
            assert not i.module.startswith("planner.sim"), f"{path}:{i.line}: {i.module}"
            assert not i.module.startswith(("planner.mission", "planner.io")), f"{path}:{i.line}"
            assert _top(i.module) not in {*SERVER_SIDE, "random", "socket", "multiprocessing"}, (
                f"{path}:{i.line}: {i.module}"
            )
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                func = node.func
                if isinstance(func, ast.Name):
                    assert func.id not in {"open", "print", "input"}, f"{path}:{node.lineno}"
                if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Attribute):
                    # np.random.<anything> but the Generator constructors uses the global generator.
                    if func.value.attr == "random" and func.attr not in {
                        "default_rng",
                        "Generator",
                        "PCG64",
                        "SeedSequence",
                    }:
                        raise AssertionError(f"{path}:{node.lineno}: np.random.{func.attr}")
            if isinstance(node, ast.Global):
                raise AssertionError(f"{path}:{node.lineno}: global statement")


def test_no_planner_module_imports_the_server_side():
    offenders = []
    for path in sorted(ROOT.rglob("*.py")):
        if path == ROOT / "commands" / "serve.py":
            continue  # the command that wires the server: its one entry point
        offenders += [
            f"{path}:{i.line}: {i.module}"
            for i in imports_of(path)
            if _top(i.module) in SERVER_SIDE
        ]
    assert not offenders, offenders
