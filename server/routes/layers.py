"""Each layer of the current snapshot as a PNG (north up), from :mod:`planner.render.layers`."""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, Response

from planner.render.layers import LAYER_NAMES, encode_png, render_composite, render_layer
from server.routes.deps import RunnerDep

router = APIRouter(prefix="/api", tags=["layers"])

#: Names served: every renderer layer plus "composite" (all of them over one another).
SERVED_LAYERS = (*LAYER_NAMES, "composite")


class _PngCache:
    """The last few encoded PNGs, keyed by (snapshot identity, layer, scale)."""

    def __init__(self, size: int = 32) -> None:
        self._size = size
        self._items: OrderedDict[tuple, tuple[object, bytes]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, snapshot: object, name: str, k: int | None) -> bytes | None:
        with self._lock:
            item = self._items.get((id(snapshot), name, k))
            return item[1] if item is not None and item[0] is snapshot else None

    def put(self, snapshot: object, name: str, k: int | None, png: bytes) -> None:
        with self._lock:
            self._items[(id(snapshot), name, k)] = (snapshot, png)
            while len(self._items) > self._size:
                self._items.popitem(last=False)


_cache = _PngCache()


@router.get(
    "/layers/{name}.png",
    summary="One layer of the current snapshot as a PNG (north up)",
    responses={200: {"content": {"image/png": {}}}},
    response_class=Response,
)
def get_layer_png(
    name: str,
    runner: RunnerDep,
    px_per_cell: Annotated[
        int | None, Query(ge=1, le=16, description="Integer upscale; default ~1000 px.")
    ] = None,
) -> Response:
    if name not in SERVED_LAYERS:
        raise HTTPException(404, f"unknown layer {name!r}; known: {', '.join(SERVED_LAYERS)}")
    snap = runner.snapshot
    png = _cache.get(snap, name, px_per_cell)
    if png is None:
        image = (
            render_composite(snap, px_per_cell=px_per_cell)
            if name == "composite"
            else render_layer(snap, name, px_per_cell)
        )
        png = encode_png(image)
        _cache.put(snap, name, px_per_cell, png)
    return Response(
        png,
        media_type="image/png",
        headers={"Cache-Control": "no-store", "X-Vantage-Step": str(snap.step)},
    )


@router.get("/layers", summary="Names of the layers served as PNG")
def list_layers() -> list[str]:
    return list(SERVED_LAYERS)
