"""GET /api/cycles, GET /api/cycles/{name}, GET /api/cycles/{name}/preview?max_points=.

The preview is decimated to ``max_points`` by min/max per bucket (``decimate.decimate_minmax``
with ``exact_count``: two points per bucket, each column's min and max in the order they occur,
so peaks survive).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, Query, status

from hils.app.core.deps import SettingsDep, ViewerUser
from hils.app.core.errors import ResponsesDoc
from hils.physics.model.cycle import list_cycles

from ..catalog import NotFound, cycle_detail, cycle_preview, cycle_summary
from ..schemas.catalog import CycleDetail, CyclePreview, CycleSummary

router = APIRouter(prefix="/api/cycles", tags=["models"])
NamePath = Annotated[str, Path(max_length=64, description="a cycle of GET /api/cycles")]
UNKNOWN: ResponsesDoc = {404: {"description": "unknown cycle"}}
MAX_PREVIEW_POINTS = 20000


def _not_found(exc: NotFound) -> HTTPException:
    return HTTPException(status.HTTP_404_NOT_FOUND, str(exc))


@router.get("", response_model=list[CycleSummary])
def list_all(settings: SettingsDep, _user: ViewerUser) -> list[CycleSummary]:
    return [cycle_summary(n, settings.models_dir) for n in list_cycles(settings.models_dir)]


@router.get("/{name}", response_model=CycleDetail, responses=UNKNOWN)
def get_one(name: NamePath, settings: SettingsDep, _user: ViewerUser) -> CycleDetail:
    try:
        return cycle_detail(name, settings.models_dir)
    except NotFound as exc:
        raise _not_found(exc) from exc


@router.get("/{name}/preview", response_model=CyclePreview, responses=UNKNOWN)
def preview(
    name: NamePath,
    settings: SettingsDep,
    _user: ViewerUser,
    max_points: Annotated[int, Query(ge=2, le=MAX_PREVIEW_POINTS)] = 1000,
) -> CyclePreview:
    try:
        return cycle_preview(name, settings.models_dir, max_points)
    except NotFound as exc:
        raise _not_found(exc) from exc
