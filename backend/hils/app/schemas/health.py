"""GET /api/health."""

from __future__ import annotations

from pydantic import BaseModel


class HealthPublic(BaseModel):
    status: str  # "ok" or "degraded"
    version: str
    database: str  # "ok" or the error class
    run_manager: bool  # the run manager is running
    scene: bool  # the 3D scene service is running
