"""The current mission's artifacts for download (the files of ``vantage run --out DIR``).

The runner thread writes them (``planner.mission.artifacts.write_artifacts``) into a temporary folder
once per snapshot; every file of that set is then served from there.
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse

from server.routes.deps import RunnerDep
from server.runner import ExportArtifacts

router = APIRouter(prefix="/api", tags=["artifacts"])

_MEDIA = {
    ".json": "application/json",
    ".csv": "text/csv",
    ".yaml": "application/yaml",
    ".pgm": "image/x-portable-graymap",
    ".ply": "application/octet-stream",
    ".glb": "model/gltf-binary",
}
EXPORT_TIMEOUT_S = 600.0


def _names() -> tuple[str, ...]:
    # imported when first asked: the exporters pull in the PLY/mesh writers
    from planner.mission.artifacts import ARTIFACTS

    return ARTIFACTS


@router.get("/artifacts", summary="Names of the downloadable artifacts")
def list_artifacts() -> list[str]:
    return list(_names())


@router.get(
    "/artifacts/{name}", summary="One artifact of the current mission", response_class=FileResponse
)
def get_artifact(name: str, runner: RunnerDep) -> FileResponse:
    if name not in _names():
        raise HTTPException(404, f"unknown artifact {name!r}; known: {', '.join(_names())}")
    folder = runner.call(ExportArtifacts(), timeout_s=EXPORT_TIMEOUT_S)
    path = folder / name
    if not path.is_file():
        raise HTTPException(404, f"artifact {name} was not written for this mission")
    suffix = path.suffix.lower()
    return FileResponse(
        path, media_type=_MEDIA.get(suffix, "application/octet-stream"), filename=name
    )
