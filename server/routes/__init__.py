"""The HTTP API's routers; :func:`server.app.create_app` includes every one of :data:`ROUTERS`."""

from server.routes import artifacts, compare, layers, mission, params, viewer

ROUTERS = (
    mission.router,
    params.router,
    layers.router,
    artifacts.router,
    compare.router,
    viewer.router,
)

__all__ = ["ROUTERS"]
