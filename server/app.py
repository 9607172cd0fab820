"""Wiring: the FastAPI app, whose lifespan starts the viser server, the runner and the adapters.

``create_app(config)`` returns the app; nothing starts until its lifespan runs (uvicorn, or
``TestClient`` used as a context manager). Start-up order: viser (its own thread and event loop,
127.0.0.1, an ephemeral port unless told), the runner (which resets the first mission, so a world
that does not load fails start-up with its own message), the scene and GUI adapters subscribed to
the runner, and finally Run if asked. Shut-down reverses it. Handlers reach these objects through
``server.routes.deps``.
"""

from __future__ import annotations

import contextlib
import io
import logging
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any

import anyio.to_thread
from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

from planner.errors import VantageError
from planner.params import Params
from server.routes import ROUTERS
from server.routes.deps import Services
from server.routes.viewer import WEB_ASSETS
from server.runner import CompareJob, MissionSpec, RunMission, Runner, Strategy

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ServeConfig:
    """What ``vantage serve`` starts.

    Attributes:
        world: bundled world name or path to a world file.
        strategy: "integrated" (Strategy 1) or "separate" (Strategy 2).
        seed: the mission's seed.
        params: every parameter.
        run: start the mission running at once.
        speed_factor: simulated seconds per wall second while running.
        viewer: start the viser server (the browser's 3D view and panel); False for an API-only app.
        viser_port: viser's port on 127.0.0.1; 0 picks a free one.
        start_timeout_s: how long start-up may take (the first reset).
    """

    world: str = "env_a"
    strategy: Strategy = "integrated"
    seed: int = 0
    params: Params = field(default_factory=Params)
    run: bool = False
    speed_factor: float = 25.0
    viewer: bool = True
    viser_port: int = 0
    start_timeout_s: float = 300.0


def start_services(
    config: ServeConfig,
    session_factory: Callable[[], Any] | None = None,
    world_loader: Callable[[str], Any] | None = None,
    compare: Callable[..., Any] | None = None,
) -> Services:
    """Start viser, the runner and the adapters (blocking; raises the first reset's error)."""
    from planner.sim.loaders import bundled_worlds, load_world

    if session_factory is None:
        from planner.mission.session import Session

        session_factory = Session
    if compare is None:
        from planner.mission.compare import compare_strategies

        compare = compare_strategies
    world_loader = world_loader or load_world
    runner = Runner(
        session_factory,
        world_loader,
        MissionSpec(
            world=config.world, strategy=config.strategy, seed=config.seed, params=config.params
        ),
        speed_factor=config.speed_factor,
    )
    compare_job = CompareJob(compare, world_loader)
    runner.start(timeout_s=config.start_timeout_s)
    services = Services(runner=runner, compare=compare_job)
    if not config.viewer:
        return services
    try:
        import viser

        from server.gui_adapter import GuiAdapter
        from server.scene_adapter import SceneAdapter

        # viser prints a banner with its own (internal) address; the one URL users need is ours
        with contextlib.redirect_stdout(io.StringIO()):
            viser_server = viser.ViserServer(
                host="127.0.0.1", port=config.viser_port, verbose=False
            )
        viser_server.gui.configure_theme(
            show_share_button=False, control_width="large", show_logo=False
        )
        viser_server.gui.set_panel_label("Vantage")
        scene = SceneAdapter(viser_server)
        runner.subscribe(scene)
        gui = GuiAdapter(viser_server, runner, scene, bundled_worlds(), compare_job)
        runner.subscribe(gui)
    except BaseException:
        runner.stop()
        raise
    services.viser_server = viser_server
    services.viser_port = viser_server.get_port()
    services.extra.update(scene=scene, gui=gui)
    if config.run:
        runner.submit(RunMission())
    return services


def stop_services(services: Services) -> None:
    services.runner.stop()
    if services.viser_server is not None:
        with contextlib.redirect_stdout(io.StringIO()):
            services.viser_server.stop()


def create_app(
    config: ServeConfig | None = None,
    *,
    on_ready: Callable[[Services], None] | None = None,
    session_factory: Callable[[], Any] | None = None,
    world_loader: Callable[[str], Any] | None = None,
    compare: Callable[..., Any] | None = None,
) -> FastAPI:
    """The Vantage app: HTTP API under ``/api``, the page at ``/``, the viewer at ``/viewer/``.

    Args:
        config: what to start (defaults: ``env_a``, integrated, seed 0, paper parameters).
        on_ready: called once everything has started (``vantage serve`` prints its URL there).
        session_factory, world_loader, compare: replace the real Session, ``load_world`` and
            ``compare_strategies`` (tests).
    """
    config = config or ServeConfig()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        services = await anyio.to_thread.run_sync(
            lambda: start_services(config, session_factory, world_loader, compare)
        )
        app.state.services = services
        if on_ready is not None:
            on_ready(services)
        try:
            yield
        finally:
            await anyio.to_thread.run_sync(lambda: stop_services(services))

    app = FastAPI(
        title="Vantage",
        version="0.1.0",
        summary="Integrated exploration and observation planning (Sasongko and Miura), live.",
        description=(
            "Read and steer the running mission: its state and metrics, its parameters (validated), "
            "step/run/pause/reset, each planner layer as a PNG, the mission's artifacts, and the "
            "Table I comparison of both strategies. The 3D view is at `/`."
        ),
        lifespan=lifespan,
    )

    @app.exception_handler(VantageError)
    async def vantage_error(_request: Request, exc: VantageError) -> JSONResponse:
        # a user's mistake (bad parameter, world file, strategy, speed): 422 naming it
        return JSONResponse({"detail": str(exc)}, status_code=422)

    @app.exception_handler(TimeoutError)
    async def timeout_error(_request: Request, exc: TimeoutError) -> JSONResponse:
        return JSONResponse(
            {"detail": "the mission runner did not answer in time"}, status_code=504
        )

    for router in ROUTERS:
        app.include_router(router)
    app.mount("/assets", StaticFiles(directory=WEB_ASSETS), name="assets")
    return app
