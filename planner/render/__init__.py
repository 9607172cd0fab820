"""Images of a mission's layers (the paper's Figs. 3-11), shared by the browser, the HTTP API and files.

Pure numpy/OpenCV; see :mod:`planner.render.layers` for colours and orientation.
"""

from planner.render.layers import (
    LAYER_NAMES,
    compose,
    default_px_per_cell,
    encode_png,
    render_composite,
    render_layer,
    write_figures,
)

__all__ = [
    "LAYER_NAMES",
    "compose",
    "default_px_per_cell",
    "encode_png",
    "render_composite",
    "render_layer",
    "write_figures",
]
