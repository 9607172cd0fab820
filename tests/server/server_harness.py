"""Shared by the server tests: the app under uvicorn on a free 127.0.0.1 port, as `vantage serve` runs it."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from planner.commands.serve import bind_socket, uvicorn_server
from server.app import ServeConfig, create_app


@contextlib.contextmanager
def live_server(config: ServeConfig) -> Iterator[tuple[str, object]]:
    """Yields (base URL, the app's services) while the server runs in a thread."""
    ready = threading.Event()
    box: dict = {}
    app = create_app(config, on_ready=lambda s: (box.update(services=s), ready.set()))
    sock = bind_socket("127.0.0.1", 0)
    server = uvicorn_server(app)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        if not ready.wait(180):
            raise RuntimeError("server did not start")
        yield f"http://127.0.0.1:{sock.getsockname()[1]}", box["services"]
    finally:
        server.should_exit = True
        thread.join(60)
        sock.close()
