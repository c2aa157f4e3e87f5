"""GET /api/machines, GET /api/machines/{name}: the machine files and their parameters (units,
descriptions, defaults, bounds, current values) for the campaign forms."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, status

from hils.app.core.deps import SettingsDep, ViewerUser

from ..catalog import NotFound, list_machines, machine_detail, machine_summary
from ..schemas.catalog import MachineDetail, MachineSummary

router = APIRouter(prefix="/api/machines", tags=["models"])
NamePath = Annotated[str, Path(max_length=64, description="a machine of GET /api/machines")]


@router.get("", response_model=list[MachineSummary])
def list_all(settings: SettingsDep, _user: ViewerUser) -> list[MachineSummary]:
    return [machine_summary(n, settings.models_dir) for n in list_machines(settings.models_dir)]


@router.get("/{name}", response_model=MachineDetail, responses={404: {"description": "unknown"}})
def get_one(name: NamePath, settings: SettingsDep, _user: ViewerUser) -> MachineDetail:
    try:
        return machine_detail(name, settings.models_dir)
    except NotFound as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from exc
