"""GET /api/benches: the bench settings files (bus, periods, ratings)."""

from __future__ import annotations

from fastapi import APIRouter

from hils.app.core.deps import SettingsDep, ViewerUser
from hils.bench.settings import list_benches

from ..catalog import bench_public
from ..schemas.catalog import BenchPublic

router = APIRouter(prefix="/api/benches", tags=["models"])


@router.get("", response_model=list[BenchPublic])
def list_all(settings: SettingsDep, _user: ViewerUser) -> list[BenchPublic]:
    return [bench_public(n, settings.models_dir) for n in list_benches(settings.models_dir)]
