"""The live browser planner: thin adapters between a running mission and its users.

- :mod:`server.runner`: the one thread that owns and steps the Session; everything else sends commands.
- :mod:`server.scene_adapter`: snapshots -> viser scene nodes (stable paths, switchable layers).
- :mod:`server.gui_adapter`: the viser control panel -> commands, plus live plots and metrics.
- :mod:`server.routes`: the HTTP API (FastAPI routers) and the viewer proxy.
- :mod:`server.app`: ``create_app`` wires them together in a FastAPI lifespan.
"""
