"""What the routers share, created once in the app's lifespan and reached through ``Depends``.

Handlers get the :class:`Services` of the running app from ``request.app.state``; tests can
override :func:`get_services` with ``app.dependency_overrides``.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Annotated, Any

from fastapi import Depends, Request, WebSocket

from server.runner import CompareJob, Runner


@dataclass
class ViewerTraffic:
    """Bytes and frames the viewer proxy forwarded to browsers (all connections, since start)."""

    bytes_to_browsers: int = 0
    frames_to_browsers: int = 0
    connections: int = 0
    #: (wall-clock epoch s, bytes) of the latest frames forwarded, for latency measurements.
    recent: deque = field(default_factory=lambda: deque(maxlen=1024), repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def add(self, nbytes: int) -> None:
        with self._lock:
            self.bytes_to_browsers += nbytes
            self.frames_to_browsers += 1
            self.recent.append((time.time(), nbytes))


@dataclass
class Services:
    """The long-lived objects of one server process.

    Attributes:
        runner: owns and steps the Session.
        compare: the background Table I job.
        viser_server: the viser server (None when the app runs without a browser view).
        viser_port: the port viser listens on (127.0.0.1 only; browsers reach it through the proxy).
        traffic: what the viewer proxy has forwarded.
        extra: adapters kept alive for the app's lifetime (scene, GUI).
    """

    runner: Runner
    compare: CompareJob
    viser_server: Any = None
    viser_port: int | None = None
    traffic: ViewerTraffic = field(default_factory=ViewerTraffic)
    extra: dict[str, Any] = field(default_factory=dict)


def get_services(request: Request) -> Services:
    return request.app.state.services


def get_runner(request: Request) -> Runner:
    return request.app.state.services.runner


def get_compare(request: Request) -> CompareJob:
    return request.app.state.services.compare


def websocket_services(websocket: WebSocket) -> Services:
    return websocket.app.state.services


#: Handler parameter types (FastAPI's Annotated dependencies).
ServicesDep = Annotated[Services, Depends(get_services)]
RunnerDep = Annotated[Runner, Depends(get_runner)]
CompareDep = Annotated[CompareJob, Depends(get_compare)]
