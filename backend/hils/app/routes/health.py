"""GET /api/health: open without login (for load balancers and docker health checks)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from sqlalchemy import text

from hils import __version__

from ..schemas.health import HealthPublic

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health", response_model=HealthPublic)
def health(request: Request) -> HealthPublic:
    state = request.app.state
    try:
        with state.session_factory() as db:
            db.execute(text("SELECT 1"))
        database = "ok"
    except Exception as exc:  # reported, not raised: health answers even when the DB is down
        database = type(exc).__name__
    return HealthPublic(
        status="ok" if database == "ok" else "degraded",
        version=__version__,
        database=database,
        run_manager=getattr(state, "run_manager", None) is not None,
        scene=getattr(state, "scene", None) is not None,
    )
