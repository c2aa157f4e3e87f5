"""One router per resource; ``create_app`` includes every router of ``ROUTERS``.

Each part of the project appends its own import line and list entry below.
"""

from __future__ import annotations

from fastapi import APIRouter

from .alarms import router as alarms_router
from .audit import router as audit_router
from .auth import router as auth_router
from .bench_control import router as bench_control_router
from .benches import router as benches_router
from .calibrations import router as calibrations_router
from .campaign_versions import router as campaign_versions_router
from .campaigns import router as campaigns_router
from .cycle_imports import router as cycle_imports_router
from .cycles import router as cycles_router
from .health import router as health_router
from .host import router as host_router
from .live import router as live_router
from .machines import router as machines_router
from .measured import router as measured_router
from .metrics import router as metrics_router
from .queue import router as queue_router
from .run_reports import router as run_reports_router
from .run_traces import router as run_traces_router
from .runs import router as runs_router
from .scene import router as scene_router
from .studies import router as studies_router
from .study_results import router as study_results_router
from .study_runs import router as study_runs_router
from .trips import router as trips_router
from .users import router as users_router

ROUTERS: list[APIRouter] = [
    health_router,
    auth_router,
    users_router,
    audit_router,
    machines_router,
    cycles_router,
    benches_router,
    bench_control_router,
    campaigns_router,
    campaign_versions_router,
    scene_router,
    run_traces_router,  # before runs_router: /api/runs/compare is not a run id
    runs_router,
    run_reports_router,
    trips_router,
    alarms_router,
    live_router,
    metrics_router,
    host_router,
    queue_router,
    studies_router,
    study_runs_router,
    study_results_router,
    calibrations_router,
    cycle_imports_router,
    measured_router,
]
