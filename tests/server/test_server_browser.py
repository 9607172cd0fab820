"""The page in a real browser: headless Debian Chromium driven by Playwright, the real Session on env_b.

The page at ``/`` embeds the viser client (an iframe served by the same port, its websocket relayed to
viser). Checks, in order: the page connects and shows the mission's scene nodes; Step adds the nodes
of that step; changing a threshold in the panel reaches the session; a layer checkbox hides its node;
a new tab sees the current state. A benchmark prints, per step, the time from clicking Step to the
scene showing that step and the websocket bytes the step cost against the points it added.

Never runs ``playwright install``: it drives /usr/bin/chromium (``make test`` installs it). If that
browser is missing the tests fail, they do not skip.
"""

from __future__ import annotations

import itertools
import json
import statistics
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Browser, Frame, Page, sync_playwright
from server_harness import live_server

from planner.params import Params
from server.app import ServeConfig
from server.runner import StepOnce

pytestmark = [pytest.mark.browser, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = Path("/usr/bin/chromium")
#: The flags VISER.md found working for software-GL headless Chromium (Playwright makes a fresh,
#: empty profile directory itself; it refuses --user-data-dir in launch arguments).
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ARTIFACTS = REPO / "out" / "browser-tests"
# Small images and a coarser voxel grid keep the cloud light for software-GL Chromium.
FAST_PARAMS = Params().with_updates(
    {"camera_width_px": 160, "camera_height_px": 120, "cloud_voxel_size_m": 0.05}
)
BENCH_STEPS = 6
VIEWPORT = {"width": 1280, "height": 800}
#: Wire size of one cloud point: float32 xyz + uint8 rgb.
BYTES_PER_POINT = 15


@pytest.fixture(scope="module")
def served() -> Iterator[tuple[str, object]]:
    with live_server(ServeConfig(world="env_b", params=FAST_PARAMS)) as (base, services):
        # Exploring steps add no cloud: before any tab opens, step (as the runner's client) to the
        # first viewpoint plan, so the clicked steps below take observations while the cloud grows.
        runner = services.runner
        for _ in range(80):
            if len(runner.snapshot.layers.viewpoints_xy_m) > 0 or runner.snapshot.done:
                break
            runner.call(StepOnce(), timeout_s=120)
        yield base, services


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    if not CHROMIUM.exists():
        pytest.fail(
            f"{CHROMIUM} not found: the browser tests need Debian's chromium "
            "(`make test` installs it with scripts/install-chromium.sh; never `playwright install`)"
        )
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_FLAGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(browser: Browser, served) -> Iterator[Page]:
    base, _ = served
    pg = browser.new_page(viewport=VIEWPORT)
    pg.frames_received = []  # type: ignore[attr-defined]
    pg.on(
        "websocket",
        lambda ws: ws.on(
            "framereceived",
            lambda payload: pg.frames_received.append(  # type: ignore[attr-defined]
                (time.monotonic(), len(payload.encode() if isinstance(payload, str) else payload))
            ),
        ),
    )
    pg.goto(base + "/")
    yield pg
    pg.close()


def viewer_frame(pg: Page, timeout_s: float = 60) -> Frame:
    """The iframe's frame once the viser client has connected and built its scene."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for frame in pg.frames:
            if "/viewer/" in frame.url:
                frame.wait_for_function(
                    "() => window.__viserMutable && window.__viserSceneTree"
                    " && window.__viserSceneTree.getState()['/robot/body'] !== undefined",
                    timeout=timeout_s * 1000,
                )
                frame.get_by_text("Connecting...").wait_for(
                    state="hidden", timeout=timeout_s * 1000
                )
                return frame
        pg.wait_for_timeout(100)
    raise AssertionError("the viewer iframe never loaded")


def scene_nodes(frame: Frame) -> set[str]:
    return set(frame.evaluate("() => Object.keys(window.__viserSceneTree.getState())"))


def api(served, method: str, path: str, **kw) -> dict:
    base, _ = served
    r = httpx.request(method, base + path, timeout=120, **kw)
    assert r.status_code < 300, r.text
    return r.json()


def save_screenshot(pg: Page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / name
    pg.screenshot(path=str(path))
    print(f"\n[browser] screenshot: {path}")
    return path


# In-page probe: on every animation frame, note when what the scene shows changed (the robot's
# position, the cloud chunks, the trail parts), and note the time of every click, on one clock.
PROBE_JS = """
() => {
  if (window.__probe) return;
  const probe = {trace: [], clicks: []};
  window.__probe = probe;
  document.addEventListener("click", () => probe.clicks.push(performance.now()), true);
  let last = "";
  function tick() {
    const nodes = window.__viserMutable.nodeRefFromName;
    const tree = window.__viserSceneTree.getState();
    const body = nodes["/robot/body"];
    const names = Object.keys(tree);
    const state = {
      x: body ? body.position.x : null,
      y: body ? body.position.y : null,
      chunks: names.filter((n) => n.startsWith("/cloud/chunk_")).length,
      trail: names.filter((n) => n.startsWith("/robot/trail/part_")).length,
    };
    const key = JSON.stringify(state);
    if (key !== last) { probe.trace.push([performance.now(), state]); last = key; }
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
}
"""


def test_page_connects_and_shows_the_mission(page, served):
    frame = viewer_frame(page)
    nodes = scene_nodes(frame)
    expected = {
        "/world/mesh",
        "/map/occupancy",
        "/map/informative",
        "/map/observed",
        "/plan/coverage",
        "/plan/skeleton",
        "/plan/junctions",
        "/plan/viewpoints",
        "/plan/visited",
        "/plan/route",
        "/explore/frontiers",
        "/explore/target",
        "/robot/body",
        "/robot/trail",
        "/robot/footprint",
        "/cloud",
    }
    assert expected <= nodes, expected - nodes
    assert any(n.startswith("/world/mesh/part_") for n in nodes)
    # the dashboard's status line reads the API
    page.wait_for_function("() => document.getElementById('status').textContent.includes('env_b')")
    # the share button (an outside tunnel) is hidden
    assert frame.locator("[aria-label*='hare']").count() == 0
    save_screenshot(page, "env_b_connected.png")


def test_step_adds_the_steps_scene_nodes_and_benchmark(page, served):
    _, services = served
    frame = viewer_frame(page)
    frame.evaluate(PROBE_JS)
    origin_ms = frame.evaluate("() => performance.timeOrigin")  # page clock -> epoch, same machine
    step_button = frame.get_by_role("button", name="Step", exact=True)
    rows = []
    for _ in range(BENCH_STEPS):
        before = api(served, "GET", "/api/state")
        if before["done"]:
            break
        frames_before = len(page.frames_received)
        relayed_before = len(services.traffic.recent)
        clicks_before = frame.evaluate("() => window.__probe.clicks.length")
        step_button.click()
        deadline = time.monotonic() + 120
        after = before
        while after["step"] == before["step"] and time.monotonic() < deadline:
            time.sleep(0.02)
            after = api(served, "GET", "/api/state")
        assert after["step"] == before["step"] + 1, "the click did not step the session"
        target = {
            "x": after["pose"]["x_m"],
            "y": after["pose"]["y_m"],
            "chunks": after["cloud_chunks"],
        }
        # wait until the browser's scene shows exactly that state
        frame.wait_for_function(
            """(t) => { const tr = window.__probe.trace; const s = tr[tr.length - 1][1];
                 return s.chunks === t.chunks && Math.abs(s.x - t.x) < 1e-3 && Math.abs(s.y - t.y) < 1e-3; }""",
            arg=target,
            timeout=60_000,
        )
        page.wait_for_timeout(150)  # let the step's last frames (plots, markdown) arrive
        probe = frame.evaluate("() => window.__probe")
        click_ms = probe["clicks"][clicks_before]
        moved = (
            abs(after["pose"]["x_m"] - before["pose"]["x_m"])
            + abs(after["pose"]["y_m"] - before["pose"]["y_m"])
            > 1e-3
        )
        visible_change = moved or after["cloud_chunks"] != before["cloud_chunks"]
        # A step that neither moves the robot nor adds to the cloud (a replan) may change nothing the
        # probe traces, so no trace entry after the click has to exist; its latency is not measured.
        shown_ms = next(
            (
                t
                for t, s in probe["trace"]
                if t >= click_ms
                and s["chunks"] == target["chunks"]
                and abs(s["x"] - target["x"]) < 1e-3
                and abs(s["y"] - target["y"]) < 1e-3
            ),
            None,
        )
        if visible_change:
            assert shown_ms is not None, "the scene never showed the step's new pose or cloud"
        step_bytes = sum(n for _, n in page.frames_received[frames_before:])
        relayed = [t for t, _ in list(services.traffic.recent)[relayed_before:]]
        click_epoch_ms = origin_ms + click_ms
        first_sent_ms = relayed[0] * 1000.0 - click_epoch_ms if relayed else None
        rows.append(
            {
                "step": after["step"],
                "event": after["event"],
                "latency_ms": (shown_ms - click_ms) if visible_change else None,
                "sent_ms": first_sent_ms,
                "planner_s": after["metrics"]["wall_time_s"] - before["metrics"]["wall_time_s"],
                "new_points": after["metrics"]["cloud_points"] - before["metrics"]["cloud_points"],
                "cloud_points": after["metrics"]["cloud_points"],
                "bytes": step_bytes,
            }
        )

    nodes = scene_nodes(frame)
    final = api(served, "GET", "/api/state")
    assert final["step"] >= 1
    assert sum(n.startswith("/cloud/chunk_") for n in nodes) == final["cloud_chunks"]
    if final["cloud_chunks"]:
        assert "/cloud/chunk_000" in nodes
    assert any(n.startswith("/robot/trail/part_") for n in nodes)
    labels = sum(n.startswith("/plan/route/label_") for n in nodes)
    assert labels == final["layers"]["route_targets"]
    save_screenshot(page, f"env_b_step_{final['step']:02d}.png")

    print(
        "\n[browser] step benchmark on env_b (camera 160x120), click Step -> scene shows the step:"
    )
    print(
        "  (sent ms: from the click until the relay forwarded the step's first frame; the rest is the browser)"
    )
    print(
        f"{'step':>4} {'event':>15} {'latency ms':>10} {'sent ms':>8} {'planner s':>9} {'new pts':>8} {'cloud pts':>9} {'ws bytes':>9}"
    )
    for r in rows:
        lat = f"{r['latency_ms']:.0f}" if r["latency_ms"] is not None else "-"
        sent = f"{r['sent_ms']:.0f}" if r["sent_ms"] is not None else "-"
        print(
            f"{r['step']:>4} {r['event']:>15} {lat:>10} {sent:>8} {r['planner_s']:>9.3f} {r['new_points']:>8} {r['cloud_points']:>9} {r['bytes']:>9}"
        )
    latencies = [r["latency_ms"] for r in rows if r["latency_ms"] is not None]
    if latencies:
        print(
            f"[browser] latency median {statistics.median(latencies):.0f} ms, max {max(latencies):.0f} ms (aim < 300 ms)"
        )
    overhead = [r["bytes"] - BYTES_PER_POINT * r["new_points"] for r in rows]
    print(
        f"[browser] bytes per step beyond the new points: median {statistics.median(overhead):.0f}, max {max(overhead):.0f}"
    )
    (ARTIFACTS / "step_benchmark.json").write_text(json.dumps(rows, indent=2))

    # The cloud goes out as new chunks only: a step costs its new points plus a bounded overhead
    # (map images, markers, plots), never the cloud so far.
    for previous, r in itertools.pairwise(rows):
        prior_points = previous["cloud_points"]
        assert r["bytes"] < BYTES_PER_POINT * r["new_points"] + 600_000, r
        if BYTES_PER_POINT * prior_points > 600_000:
            assert r["bytes"] < BYTES_PER_POINT * (prior_points + r["new_points"]), r


def test_changing_a_threshold_in_the_panel_reaches_the_session(page, served):
    frame = viewer_frame(page)
    frame.get_by_text("Parameters", exact=True).click()
    field = frame.get_by_label("replan_free_area_m2", exact=True)
    field.wait_for(state="visible")
    field.fill("55")
    field.press("Enter")
    deadline = time.monotonic() + 20
    value = None
    while time.monotonic() < deadline:
        value = api(served, "GET", "/api/params")["params"]["replan_free_area_m2"]
        if value == 55.0:
            break
        time.sleep(0.05)
    assert value == 55.0
    # and it is in the session (not only queued) after the next step
    api(served, "POST", "/api/step")
    assert api(served, "GET", "/api/metrics")["params"]["replan_free_area_m2"] == 55.0
    # a change made over HTTP shows in the panel
    api(served, "PUT", "/api/params", json={"replan_free_area_m2": 70})
    frame.wait_for_function(
        "(label) => [...document.querySelectorAll('label')].some((l) => l.textContent === label"
        " && document.getElementById(l.htmlFor).value === '70')",
        arg="replan_free_area_m2",
        timeout=10_000,
    )


def test_a_layer_checkbox_hides_its_node(page, served):
    frame = viewer_frame(page)
    frame.get_by_text("Layers", exact=True).click()
    box = frame.get_by_label("3D cloud", exact=True)
    box.wait_for(state="visible")
    box.uncheck()
    frame.wait_for_function(
        "() => window.__viserSceneTree.getState()['/cloud'].visibility === false", timeout=10_000
    )
    box.check()
    frame.wait_for_function(
        "() => window.__viserSceneTree.getState()['/cloud'].visibility === true", timeout=10_000
    )


def test_a_new_tab_sees_the_current_state(browser, served):
    base, _ = served
    s = api(served, "GET", "/api/state")
    pg = browser.new_page(viewport=VIEWPORT)
    try:
        pg.goto(base + "/")
        frame = viewer_frame(pg)
        target = {"x": s["pose"]["x_m"], "y": s["pose"]["y_m"], "chunks": s["cloud_chunks"]}
        frame.wait_for_function(
            """(t) => { const b = window.__viserMutable.nodeRefFromName['/robot/body'];
                 const n = Object.keys(window.__viserSceneTree.getState()).filter((k) => k.startsWith('/cloud/chunk_')).length;
                 return b && n === t.chunks && Math.abs(b.position.x - t.x) < 1e-3 && Math.abs(b.position.y - t.y) < 1e-3; }""",
            arg=target,
            timeout=60_000,
        )
        pg.wait_for_timeout(500)  # let software GL draw the replayed scene
        save_screenshot(pg, "env_b_new_tab.png")
    finally:
        pg.close()
