"""``vantage serve``: the live browser planner, one process, one URL.

Starts the FastAPI app (HTTP API, the page at ``/``, the viewer relay) under uvicorn in this thread;
its lifespan starts viser (127.0.0.1 only, reached through the relay), the runner thread and the
adapters. Binds 127.0.0.1 unless ``--host`` says otherwise, and warns when the address is reachable
from other machines (there is no authentication). ``--run`` starts the mission at once, which is what
the README's main command does: ``vantage serve --world env_a --run``.
"""

from __future__ import annotations

import argparse
import ipaddress
import socket
import sys

from planner.errors import VantageError
from planner.params import Params, parse_param_assignment

NAME = "serve"
HELP = "Serve the live planner in the browser (3D view, controls, HTTP API) at one URL."

#: uvicorn's limit on frames *from* browsers; what viser sends them is not limited.
WS_MAX_FRAME_BYTES = 64 * 1024 * 1024


def uvicorn_server(app):
    """The one uvicorn setup for the app: one worker, the sans-I/O websockets the relay needs, no
    per-message deflate (cloud frames are binary floats), the lifespan that starts viser."""
    import uvicorn

    return uvicorn.Server(
        uvicorn.Config(
            app,
            log_level="warning",
            ws="websockets-sansio",
            ws_max_size=WS_MAX_FRAME_BYTES,
            ws_per_message_deflate=False,
            lifespan="on",
            workers=1,
        )
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--world",
        default="env_a",
        metavar="NAME|PATH",
        help="bundled world or world file (default env_a)",
    )
    parser.add_argument("--strategy", choices=("integrated", "separate"), default="integrated")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="change a parameter (repeatable)",
    )
    parser.add_argument(
        "--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, this machine only)"
    )
    parser.add_argument(
        "--port", type=int, default=8000, help="port to bind (default 8000; 0 picks a free one)"
    )
    parser.add_argument("--run", action="store_true", help="start the mission running at once")
    parser.add_argument(
        "--speed",
        type=float,
        default=25.0,
        metavar="FACTOR",
        help="simulated seconds per wall second (default 25)",
    )


def is_local(host: str) -> bool:
    """Whether ``host`` only accepts connections from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def public_host_warning(host: str) -> str | None:
    """The warning printed when ``host`` accepts connections from other machines, else None."""
    if is_local(host):
        return None
    return (
        f"vantage serve: warning: listening on {host}, reachable from other machines; "
        "anyone who can reach it can control the mission (there is no authentication)"
    )


def display_url(host: str, port: int) -> str:
    """The URL to print for a bound address (an unspecified address is shown as localhost)."""
    shown = host
    try:
        addr = ipaddress.ip_address(host)
        if addr.is_unspecified:
            shown = "localhost"
        elif addr.version == 6:
            shown = f"[{host}]"
    except ValueError:
        pass
    return f"http://{shown}:{port}/"


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket on (host, port), or a VantageError saying why not."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise VantageError(f"cannot resolve --host {host!r}: {exc}") from None
    family, _, _, _, address = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
    except OSError as exc:
        sock.close()
        raise VantageError(
            f"cannot listen on {host}:{port} ({exc.strerror}); pick another --port"
        ) from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def run(args: argparse.Namespace) -> int:
    from planner.sim.loaders import load_world
    from server.app import ServeConfig, create_app

    updates = dict(parse_param_assignment(text) for text in args.set)
    params = Params().with_updates(updates)
    load_world(args.world)  # a bad world fails here with its own message, before anything starts
    config = ServeConfig(
        world=args.world,
        strategy=args.strategy,
        seed=args.seed,
        params=params,
        run=args.run,
        speed_factor=args.speed,
    )
    warning = public_host_warning(args.host)
    if warning:
        print(warning, file=sys.stderr)
    sock = bind_socket(args.host, args.port)
    url = display_url(args.host, sock.getsockname()[1])

    def ready(_services: object) -> None:
        print(f"Vantage is running at {url}  (Ctrl+C to stop)", flush=True)

    app = create_app(config, on_ready=ready)
    print(
        f"vantage serve: starting {args.world} ({args.strategy}, seed {args.seed}) ...",
        file=sys.stderr,
        flush=True,
    )
    server = uvicorn_server(app)
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
    return 0 if server.started else 1
