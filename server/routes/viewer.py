"""The one address: the dashboard page at ``/``, the viser client at ``/viewer/``, and its websocket.

viser listens on its own port, bound to 127.0.0.1; it cannot be mounted inside FastAPI. So FastAPI
serves the viser client's bundled ``index.html`` itself and relays the client's websocket
(``/viewer/ws``) to viser's port, frame for frame. Browsers only ever talk to this one port, which is
also the only one a non-local ``--host`` exposes. The relay forwards the ``sec-websocket-protocol``
offer (it carries the client's viser version, which viser checks), lifts the 1 MiB default frame limit
(cloud chunks reach megabytes) and counts the bytes it forwards (``GET /api/state`` -> ``viewer``).
"""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path

import viser
import websockets
import websockets.asyncio.client
from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse

from server.routes.deps import websocket_services

router = APIRouter(tags=["viewer"])

WEB_ASSETS = Path(__file__).resolve().parents[2] / "web_assets"
VISER_CLIENT_HTML = Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(WEB_ASSETS / "index.html", media_type="text/html")


@router.get("/viewer", include_in_schema=False)
def viewer_redirect() -> RedirectResponse:
    return RedirectResponse("/viewer/")


@router.get("/viewer/", include_in_schema=False)
def viewer_page() -> HTMLResponse:
    # served from memory each time: the file is the installed viser build, the same as the server's
    return HTMLResponse(VISER_CLIENT_HTML.read_text(encoding="utf-8"))


@router.websocket("/viewer/ws")
async def viewer_socket(websocket: WebSocket) -> None:
    services = websocket_services(websocket)
    if services.viser_port is None:
        await websocket.close(code=1011, reason="no viewer in this server")
        return
    offered = list(websocket.scope.get("subprotocols") or [])
    try:
        upstream = await websockets.asyncio.client.connect(
            f"ws://127.0.0.1:{services.viser_port}",
            subprotocols=offered or None,  # type: ignore[arg-type]
            max_size=None,
            compression=None,
            open_timeout=10,
            ping_interval=None,
        )
    except (OSError, websockets.exceptions.InvalidHandshake, TimeoutError):
        await websocket.close(code=1011, reason="viewer unavailable")
        return
    await websocket.accept(subprotocol=upstream.subprotocol)
    traffic = services.traffic
    traffic.connections += 1

    async def to_browser() -> None:
        async for message in upstream:
            if isinstance(message, bytes):
                traffic.add(len(message))
                await websocket.send_bytes(message)
            else:
                traffic.add(len(message.encode()))
                await websocket.send_text(message)

    async def to_viser() -> None:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            if message.get("bytes") is not None:
                await upstream.send(message["bytes"])
            elif message.get("text") is not None:
                await upstream.send(message["text"])

    tasks = [asyncio.create_task(to_browser()), asyncio.create_task(to_viser())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        traffic.connections -= 1
        code, reason = upstream.close_code, upstream.close_reason
        await upstream.close()
        # pass viser's own close (e.g. 1002 "Version mismatch") on to the browser
        with contextlib.suppress(RuntimeError, WebSocketDisconnect, Exception):
            await websocket.close(code=code if code and code != 1005 else 1000, reason=reason or "")
