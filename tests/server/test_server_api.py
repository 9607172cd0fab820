"""The HTTP API against the real Session on env_b: FastAPI's TestClient, a live uvicorn port, the CLI.

Everything here drives the real mission (small camera images keep it fast); nothing is mocked except
where a test needs a comparison job it can hold still (the 409 case).
"""

from __future__ import annotations

import itertools
import json
import os
import re
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
import viser
from starlette.exceptions import StarletteDeprecationWarning

with warnings.catch_warnings():
    # starlette 1.x prefers the httpx2 package for its TestClient and warns when it finds httpx
    warnings.simplefilter("ignore", StarletteDeprecationWarning)
    from fastapi.testclient import TestClient
import websockets.sync.client
from server_harness import live_server

from planner.commands.serve import (
    bind_socket,
    display_url,
    is_local,
    public_host_warning,
)
from planner.errors import VantageError
from planner.mission.commands import SetParams
from planner.mission.session import Session
from planner.params import Params
from planner.render.layers import FREE_RGBA, OCCUPIED_RGBA, UNKNOWN_RGBA
from planner.sim.loaders import load_world
from server.app import ServeConfig, create_app
from server.runner import (
    CompareJob,
    MissionSpec,
    PauseMission,
    RunMission,
    Runner,
    SetSpeed,
    StepOnce,
)

REPO = Path(__file__).resolve().parents[2]
#: Small RGB-D images: the planner is the same, the camera 16x cheaper.
FAST = {"camera_width_px": 160, "camera_height_px": 120}
FAST_PARAMS = Params().with_updates(FAST)


def fast_config(**kw) -> ServeConfig:
    return ServeConfig(world="env_b", params=FAST_PARAMS, **kw)


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app(fast_config())) as c:
        yield c


def state(c) -> dict:
    r = c.get("/api/state")
    assert r.status_code == 200, r.text
    return r.json()


# --- state, steps -----------------------------------------------------------------------------------


def test_state_after_start_is_the_reset_of_env_b(client):
    s = state(client)
    assert s["world"] == "env_b" and s["strategy"] == "integrated" and s["seed"] == 0
    assert s["status"] == "running" and not s["running"]
    world = load_world("env_b")
    x0, y0, x1, y1 = world.bounds_xy_m
    assert x0 <= s["pose"]["x_m"] <= x1 and y0 <= s["pose"]["y_m"] <= y1
    assert s["metrics"]["explored_free_area_m2"] > 0  # the first LIDAR scan is in the map


def test_step_advances_one_event_and_time_never_goes_back(client):
    before = state(client)
    r = client.post("/api/step")
    assert r.status_code == 200, r.text
    after = r.json()
    assert after["step"] == before["step"] + 1
    assert after["metrics"]["t_s"] >= before["metrics"]["t_s"]
    assert after["event"] and after["event"] != "reset"
    assert not after["running"]
    assert state(client)["step"] == after["step"]


def test_metrics_is_metrics_json(client):
    r = client.get("/api/metrics")
    assert r.status_code == 200, r.text
    m = r.json()
    for key in (
        "world",
        "strategy",
        "seed",
        "status",
        "total_time_s",
        "travelled_distance_m",
        "params",
    ):
        assert key in m
    assert m["world"] == "env_b" and m["params"]["camera_width_px"] == 160


# --- parameters -------------------------------------------------------------------------------------


def test_params_lists_every_field_with_unit_and_bounds(client):
    body = client.get("/api/params").json()
    assert set(body["params"]) == set(Params.model_fields)
    assert body["params"]["camera_width_px"] == 160
    info = body["info"]["replan_free_area_m2"]
    assert info["unit"] == "m²" and info["min"] == 0.0 and info["max"] == 10000.0
    assert "th_f" in info["description"]


def test_unknown_parameter_is_refused_with_its_name(client):
    r = client.put("/api/params", json={"no_such_threshold_m": 3})
    assert r.status_code == 422
    assert "no_such_threshold_m" in r.json()["detail"]


def test_out_of_range_parameter_is_refused_with_name_and_range(client):
    r = client.put("/api/params", json={"coverage_threshold": 1.5})
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "coverage_threshold" in detail and "1.5" in detail
    assert client.get("/api/params").json()["params"]["coverage_threshold"] == 0.95


def test_parameter_change_is_pending_until_the_next_step_then_applied(client):
    r = client.put("/api/params", json={"replan_target_shift_m": 4.0})
    assert r.status_code == 200, r.text
    assert r.json()["params"]["replan_target_shift_m"] == 4.0
    assert "replan_target_shift_m" in r.json()["pending"]
    client.post("/api/step")
    body = client.get("/api/params").json()
    assert body["pending"] == [] and body["params"]["replan_target_shift_m"] == 4.0
    assert client.get("/api/metrics").json()["params"]["replan_target_shift_m"] == 4.0
    kinds = [(e["kind"], e["text"]) for e in state(client)["timeline"]]
    assert any(k == "params" and "replan_target_shift_m" in t for k, t in kinds)


# --- layers and artifacts ---------------------------------------------------------------------------


def decode_png(data: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img is not None
    return cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)


def test_occupancy_png_agrees_with_the_ros_map_artifact(client):
    """Two independent exporters of the robot's map: same cells, same (north-up) orientation."""
    client.post("/api/step")
    png = client.get("/api/layers/occupancy.png", params={"px_per_cell": 1})
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    rgba = decode_png(png.content)
    pgm = client.get("/api/artifacts/map.pgm")
    assert pgm.status_code == 200
    ros = cv2.imdecode(np.frombuffer(pgm.content, np.uint8), cv2.IMREAD_UNCHANGED)
    assert ros.shape == rgba.shape[:2]
    yaml_text = client.get("/api/artifacts/map.yaml").text
    assert "resolution" in yaml_text
    # ROS map_server trinary: 254 free, 0 occupied, 205 unknown; both images have the top row = max y
    free, occupied, unknown = ros == 254, ros == 0, ros == 205
    assert free.any() and occupied.any() and unknown.any()
    assert (rgba[free] == FREE_RGBA).all()
    assert (rgba[occupied] == OCCUPIED_RGBA).all()
    assert (rgba[unknown] == UNKNOWN_RGBA).all()


def test_every_layer_is_served_and_unknown_ones_are_404(client):
    names = client.get("/api/layers").json()
    assert {
        "occupancy",
        "informative",
        "skeleton",
        "coverage",
        "route",
        "robot",
        "composite",
    } <= set(names)
    for name in names:
        r = client.get(f"/api/layers/{name}.png", params={"px_per_cell": 1})
        assert r.status_code == 200, name
        assert decode_png(r.content).shape[2] == 4
    assert client.get("/api/layers/nope.png").status_code == 404


def test_artifacts_download(client):
    names = client.get("/api/artifacts").json()
    assert {
        "metrics.json",
        "trajectory.csv",
        "viewpoints.json",
        "map.pgm",
        "map.yaml",
        "cloud.ply",
    } <= set(names)
    metrics = json.loads(client.get("/api/artifacts/metrics.json").content)
    assert metrics["world"] == "env_b"
    csv = client.get("/api/artifacts/trajectory.csv").text.splitlines()
    assert csv[0] == "t_s,x_m,y_m,theta_rad" and len(csv) >= 2
    assert isinstance(json.loads(client.get("/api/artifacts/viewpoints.json").content), list)
    assert client.get("/api/artifacts/cloud.ply").content.startswith(b"ply")
    assert client.get("/api/artifacts/passwd").status_code == 404
    assert client.get("/api/artifacts/..%2Fmetrics.json").status_code == 404


# --- run, pause, reset ------------------------------------------------------------------------------


def test_run_then_pause(client):
    start = state(client)["step"]
    r = client.post("/api/run", json={"speed_factor": 10000})
    assert r.status_code == 200 and r.json()["running"]
    deadline = time.monotonic() + 60
    while state(client)["step"] < start + 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    paused = client.post("/api/pause").json()
    assert not paused["running"] and paused["step"] >= start + 2
    time.sleep(0.3)
    assert state(client)["step"] == paused["step"]


def test_speed_out_of_range_is_refused(client):
    assert client.put("/api/speed", json={"speed_factor": 0}).status_code == 422
    assert client.put("/api/speed", json={"speed_factor": 40}).json()["speed_factor"] == 40


def test_reset_changes_strategy_and_seed_and_refuses_bad_input(client):
    gen = state(client)["generation"]
    r = client.post("/api/reset", json={"strategy": "separate", "seed": 3})
    assert r.status_code == 200, r.text
    s = r.json()
    assert s["generation"] == gen + 1 and s["step"] == 0
    assert s["strategy"] == "separate" and s["seed"] == 3 and s["world"] == "env_b"
    bad = client.post("/api/reset", json={"world": "/no/such/world.yaml"})
    assert bad.status_code == 422 and "/no/such/world.yaml" in bad.json()["detail"]
    assert client.post("/api/reset", json={"strategy": "greedy"}).status_code == 422
    assert client.post("/api/reset", json={"params": {"robot_radius_m": 9}}).status_code == 422
    assert state(client)["generation"] == gen + 1  # refused resets changed nothing


def test_openapi_page_lists_the_api(client):
    assert client.get("/docs").status_code == 200
    paths = client.get("/openapi.json").json()["paths"]
    for path in (
        "/api/state",
        "/api/params",
        "/api/step",
        "/api/layers/{name}.png",
        "/api/compare",
    ):
        assert path in paths


def test_index_page_embeds_the_viewer(client):
    page = client.get("/")
    assert page.status_code == 200 and 'id="viewer"' in page.text and "/docs" in page.text
    assert client.get("/assets/vantage.js").status_code == 200
    viewer = client.get("/viewer/")
    assert viewer.status_code == 200 and "<title>Viser</title>" in viewer.text


# --- the runner: one thread owns the session -------------------------------------------------------


class ThreadRecordingSession(Session):
    """The real Session, recording which thread calls into it."""

    def __init__(self) -> None:
        super().__init__()
        self.threads: set[int] = set()

    def reset(self, *a, **kw):
        self.threads.add(threading.get_ident())
        return super().reset(*a, **kw)

    def step(self):
        self.threads.add(threading.get_ident())
        return super().step()

    def submit(self, command):
        self.threads.add(threading.get_ident())
        return super().submit(command)


def test_concurrent_clients_only_queue_commands_for_the_runner_thread():
    sessions: list[ThreadRecordingSession] = []

    def factory() -> ThreadRecordingSession:
        sessions.append(ThreadRecordingSession())
        return sessions[-1]

    runner = Runner(factory, load_world, MissionSpec(world="env_b", params=FAST_PARAMS))
    runner.start()
    try:
        errors: list[BaseException] = []

        def client_thread(i: int) -> None:
            try:
                for j in range(3):
                    runner.call(SetParams({"frontier_min_cluster_size": 10 + i}))
                    if j == 1:
                        runner.call(StepOnce(), timeout_s=120)
            except BaseException as exc:
                errors.append(exc)

        threads = [threading.Thread(target=client_thread, args=(i,)) for i in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(180)
        assert not errors
        snap = runner.snapshot
        assert snap.step == 6  # every step request was served exactly once
        runner.call(StepOnce(), timeout_s=120)
        assert runner.snapshot.params.frontier_min_cluster_size in range(10, 16)
        (session,) = sessions
        assert session.threads == {runner._thread.ident}
    finally:
        runner.stop()


class ClockSession(Session):
    """The real Session, noting the wall time each step started."""

    def __init__(self) -> None:
        super().__init__()
        self.starts: list[tuple[float, float]] = []

    def step(self):
        self.starts.append((time.monotonic(), self.snapshot.metrics.t_s))
        return super().step()


def test_run_is_paced_by_the_speed_factor():
    sessions: list[ClockSession] = []
    runner = Runner(
        lambda: sessions.append(ClockSession()) or sessions[-1],
        load_world,
        MissionSpec(world="env_b", params=FAST_PARAMS),
        speed_factor=400.0,
    )
    runner.start()
    try:
        runner.call(RunMission())
        deadline = time.monotonic() + 60
        while len(sessions[0].starts) < 5 and time.monotonic() < deadline:
            time.sleep(0.02)
        runner.call(PauseMission())
        starts = sessions[0].starts
        assert len(starts) >= 5
        for (w0, t0), (w1, t1) in itertools.pairwise(starts):
            # the next step never starts before the simulated time it follows has passed at 400x
            assert w1 - w0 >= (t1 - t0) / 400.0 - 1e-3
        with pytest.raises(VantageError, match="speed factor"):
            runner.call(SetSpeed(0.0))
    finally:
        runner.stop()


def test_compare_job_runs_one_at_a_time():
    release = threading.Event()

    class Table:
        def to_markdown(self):
            return "| Table I |"

        def to_dict(self):
            return {"rows": {}}

    def slow_compare(world, params, seeds):
        release.wait(30)
        return Table()

    seen = []
    job = CompareJob(slow_compare, load_world, on_change=seen.append)
    job.start("env_b", FAST_PARAMS, [0])
    with pytest.raises(VantageError, match="already running"):
        job.start("env_b", FAST_PARAMS, [1])
    release.set()
    job.join(30)
    assert job.status.state == "done" and job.status.markdown == "| Table I |"
    assert [s.state for s in seen] == ["running", "done"]
    with pytest.raises(VantageError, match="at least one seed"):
        job.start("env_b", FAST_PARAMS, [])


# --- a live port: the same API, the viewer relay, the CLI -------------------------------------------


def test_live_port_serves_the_api_and_relays_the_viewer_websocket():
    with live_server(fast_config()) as (base, services):
        with httpx.Client(base_url=base, timeout=120) as http:
            assert http.get("/api/state").json()["world"] == "env_b"
            assert http.post("/api/step").json()["step"] == 1
        url = base.replace("http://", "ws://") + "/viewer/ws"
        protocol = f"viser-v{viser.__version__}"
        with websockets.sync.client.connect(url, subprotocols=[protocol], max_size=None) as ws:
            assert ws.subprotocol == protocol
            first = ws.recv(timeout=30)
            assert isinstance(first, bytes) and len(first) > 0  # viser's msgpack state replay
        assert services.traffic.bytes_to_browsers >= len(first)
        # a client of another viser build is refused by viser itself; the relay passes that on
        with websockets.sync.client.connect(url, subprotocols=["viser-v0.0.0"]) as ws:
            with pytest.raises(websockets.exceptions.ConnectionClosed) as closed:
                ws.recv(timeout=30)
        assert closed.value.rcvd is not None and closed.value.rcvd.code == 1002


def test_host_helpers():
    assert is_local("127.0.0.1") and is_local("localhost") and is_local("::1")
    assert not is_local("0.0.0.0") and not is_local("192.168.1.4")
    assert display_url("0.0.0.0", 8000) == "http://localhost:8000/"
    assert display_url("::1", 80) == "http://[::1]:80/"
    taken = bind_socket("127.0.0.1", 0)
    try:
        with pytest.raises(VantageError, match="cannot listen"):
            bind_socket("127.0.0.1", taken.getsockname()[1])
    finally:
        taken.close()


def _serve(*args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    sets = [f"--set={k}={v}" for k, v in FAST.items()]
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "planner.cli",
            "serve",
            "--world",
            "env_b",
            "--port",
            "0",
            *sets,
            *args,
        ],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_url(proc: subprocess.Popen, timeout_s: float = 180) -> tuple[str, str]:
    lines = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        match = re.search(r"http://\S+/", line)
        if match:
            return match.group(0), "".join(lines)
    raise AssertionError(
        f"no URL printed; stdout: {''.join(lines)!r}; stderr: {proc.stderr.read()!r}"
    )


@pytest.mark.slow
def test_vantage_serve_prints_one_url_and_runs_the_mission():
    proc = _serve("--run", "--speed", "10000")
    try:
        url, printed = _wait_for_url(proc)
        assert url.startswith("http://127.0.0.1:")
        assert printed.count("http") == 1
        with httpx.Client(base_url=url, timeout=60) as http:
            deadline = time.monotonic() + 60
            while http.get("/api/state").json()["step"] < 2 and time.monotonic() < deadline:
                time.sleep(0.1)
            s = http.get("/api/state").json()
            assert s["step"] >= 2 and s["world"] == "env_b"
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=60)
    assert out.count("http") == 0 and "Traceback" not in err


def test_vantage_serve_refuses_a_bad_world_or_parameter_before_starting():
    bad = _serve("--world", "/no/such.yaml")
    _out, err = bad.communicate(timeout=60)
    assert bad.returncode == 2 and "/no/such.yaml" in err and "Traceback" not in err
    bad = _serve("--set", "robot_radius_m=99")
    _out, err = bad.communicate(timeout=60)
    assert bad.returncode == 2 and "robot_radius_m" in err and "Traceback" not in err


def test_a_public_host_gets_a_warning():
    assert public_host_warning("127.0.0.1") is None and public_host_warning("localhost") is None
    warning = public_host_warning("0.0.0.0")
    assert warning is not None and "0.0.0.0" in warning and "other machines" in warning


# --- adapter helpers ----------------------------------------------------------------------------------


def test_world_mesh_is_split_by_colour_without_the_floor():
    import trimesh

    from server.scene_adapter import world_mesh_parts

    floor = trimesh.creation.box((4.0, 4.0, 0.1))
    floor.apply_translation((0, 0, -0.05))
    floor.visual.face_colors = (90, 90, 90, 255)
    wall = trimesh.creation.box((4.0, 0.1, 2.5))
    wall.apply_translation((0, 2, 1.25))
    wall.visual.face_colors = (200, 200, 200, 255)
    desk = trimesh.creation.box((1.0, 0.6, 0.75))
    desk.apply_translation((1, 0, 0.375))
    desk.visual.face_colors = (150, 100, 50, 255)
    mesh = trimesh.util.concatenate([floor, wall, desk])
    parts = world_mesh_parts(mesh)
    assert sorted(colour for _, _, colour in parts) == [(150, 100, 50), (200, 200, 200)]
    for vertices, faces, _ in parts:
        assert vertices.dtype == np.float32 and faces.dtype == np.uint32
        # a box re-indexed, less its two bottom triangles: nothing at floor level is drawn
        assert faces.max() < len(vertices) and len(faces) == 10
        assert (vertices[faces][:, :, 2].max(axis=1) > 1e-3).all()


def test_param_hints_and_plot_thinning():
    from server.gui_adapter import param_hint, thin

    hint = param_hint("replan_free_area_m2")
    assert "th_f" in hint and "m²" in hint and "0.0 to 10000.0" in hint and "100.0" in hint
    assert list(thin(np.arange(5), 10)) == [0, 1, 2, 3, 4]
    idx = thin(np.arange(1000), 50)
    assert len(idx) <= 50 and idx[0] == 0 and idx[-1] == 999 and (np.diff(idx) > 0).all()
