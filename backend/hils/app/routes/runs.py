"""Runs: start one from a campaign, list, read, stop, e-stop, notes.

Roles: viewers read; engineers start and stop simulation runs and write notes; operators (and
admins) also start and stop HILS runs and press the e-stop. Only one HILS run at a time (the
bench has one motor) and ``MAX_SIMULATION_RUNS`` simulation runs: another start is 409. The
run's row exists (status "created") when the start answers; the run manager then moves it
through starting/running to its final status. Every state change is in the audit log.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from pathlib import Path as FsPath
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Request, status
from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from hils.app.core import audit
from hils.app.core.db import SessionDep
from hils.app.core.deps import (
    EngineerUser,
    IdPath,
    OperatorUser,
    SettingsDep,
    ViewerUser,
    query_time_utc,
    role_at_least,
)
from hils.app.core.errors import ResponsesDoc
from hils.app.core.tables import Run, RunEvent, User
from hils.app.runs import campaign_store, report_files, run_results
from hils.app.runs.active_run import ActiveRun
from hils.app.runs.run_manager import RunConflict, RunManager

from ..schemas.runs import (
    RUN_ID_PATTERN,
    AssessmentsSummary,
    EstopPublic,
    NoteCreate,
    RunDetail,
    RunEventPublic,
    RunLive,
    RunPublic,
    RunStatus,
    RunStep,
    StopPublic,
)
from .campaigns import validate_campaign_document

router = APIRouter(tags=["runs"])
RunIdPath = Annotated[str, Path(pattern=RUN_ID_PATTERN, description="run id")]
NOT_FOUND: ResponsesDoc = {404: {"description": "no such run"}}
CONFLICT: ResponsesDoc = {
    409: {"description": "a HILS run is active (or too many simulation runs)"}
}
MAX_LIST = 1000


def manager_of(request: Request) -> RunManager:
    m = getattr(request.app.state, "run_manager", None)
    if m is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the run manager is not running")
    if m.scene is None:  # the 3D view follows live runs when the app has one
        m.scene = getattr(request.app.state, "scene", None)
    return m


def run_row(db: Session, run_id: str) -> Run:
    row = db.get(Run, run_id)
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id}")
    return row


def run_times(row: Run, active: ActiveRun | None) -> tuple[float | None, float | None]:
    """(simulated time [s], wall time [s]) of a run: the plant time it reached (the final
    statistics' ``plant_time_s``, else the trace's ``duration_s``; while active the newest
    telemetry row's) and the wall-clock time from its start to its end (to now while active)."""
    stats = row.statistics or {}
    simulated = None
    for key in ("plant_time_s", "duration_s"):
        v = stats.get(key)
        if isinstance(v, int | float) and math.isfinite(v):
            simulated = float(v)
            break
    if active is not None:
        simulated = active.computed_time_s()
    wall = None
    if row.started_at is not None:
        started = as_utc(row.started_at)
        end = as_utc(row.ended_at) if row.ended_at is not None else datetime.now(UTC)
        wall = max(0.0, (end - started).total_seconds())
    return simulated, wall


def as_utc(t: datetime) -> datetime:
    """SQLite gives naive datetimes back (stored as UTC)."""
    return t if t.tzinfo is not None else t.replace(tzinfo=UTC)


def public(row: Run, manager: RunManager | None, out_type: type[RunPublic] = RunPublic) -> Any:
    """The run's row as ``out_type``, with its times and, while active, its live status."""
    out = out_type.model_validate(row)
    active = manager.get(row.id) if manager is not None else None
    if active is not None:
        out.live = RunLive(**active.live_status())
    out.simulated_time_s, out.wall_time_s = run_times(row, active)
    return out


# who may start and stop a run of each mode (``deps.ROLE_RANK``: this role or above)
ROLE_FOR_MODE = {"hils": "operator", "simulation": "engineer"}
MODE_LABEL = {"hils": "a HILS", "simulation": "a simulation"}


def need_role_for_mode(user: User, mode: str, action: str) -> None:
    """403 naming the role that ``action`` (starting, stopping) needs for a run of ``mode``."""
    need = ROLE_FOR_MODE.get(mode, "operator")
    if not role_at_least(user.role, need):
        raise HTTPException(
            status.HTTP_403_FORBIDDEN,
            f"{action} {MODE_LABEL.get(mode, 'a')} run needs role {need} or above "
            f"(you are {user.role})",
        )


@router.post(
    "/api/campaigns/{campaign_id}/runs",
    response_model=RunPublic,
    status_code=status.HTTP_201_CREATED,
    responses={404: {"description": "no such campaign"}, **CONFLICT, 422: {}},
)
def start_run(
    campaign_id: IdPath,
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    user: ViewerUser,
) -> RunPublic:
    """Start a run of the campaign (simulation: engineer or above; HILS: operator or above; a
    refusal names the role the campaign's mode needs). The campaign document is checked
    against the model files again (they may have changed) and frozen into the run with its
    version (``campaign_version``). A HILS start is refused (409, the reason in ``detail``)
    while a HILS run is active or a tripped run is not acknowledged
    (``POST /api/runs/{run_id}/acknowledge``)."""
    row = campaign_store.get_live(db, campaign_id)
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no campaign {campaign_id}")
    need_role_for_mode(user, row.mode, "starting")
    campaign = validate_campaign_document(row.document, settings.models_dir)
    manager = manager_of(request)
    try:
        run = manager.start_run(db, campaign, row.id, user, row.version)
    except RunConflict as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    return public(run, manager)


@router.get("/api/runs", response_model=list[RunPublic])
def list_runs(
    request: Request,
    db: SessionDep,
    _user: ViewerUser,
    campaign_id: Annotated[int | None, Query(ge=1, le=2**31 - 1)] = None,
    status_: Annotated[RunStatus | None, Query(alias="status")] = None,
    mode: Annotated[Literal["hils", "simulation"] | None, Query()] = None,
    since: Annotated[datetime | None, Query(description="created at or after (ISO 8601)")] = None,
    until: Annotated[datetime | None, Query(description="created before (ISO 8601)")] = None,
    limit: Annotated[int, Query(ge=1, le=MAX_LIST)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[RunPublic]:
    """Runs, newest first."""
    q = select(Run)
    if campaign_id is not None:
        q = q.where(Run.campaign_id == campaign_id)
    if status_ is not None:
        q = q.where(Run.status == status_)
    if mode is not None:
        q = q.where(Run.mode == mode)
    since, until = query_time_utc("since", since), query_time_utc("until", until)
    if since is not None:
        q = q.where(Run.created_at >= since)
    if until is not None:
        q = q.where(Run.created_at < until)
    rows = db.scalars(q.order_by(Run.created_at.desc(), Run.id.desc()).limit(limit).offset(offset))
    manager = getattr(request.app.state, "run_manager", None)
    return [public(r, manager) for r in rows]


@router.get("/api/runs/{run_id}", response_model=RunDetail, responses=NOT_FOUND)
def get_run(run_id: RunIdPath, request: Request, db: SessionDep, _user: ViewerUser) -> RunDetail:
    """The run's row (settings frozen at start, statistics, first trip, a test's verdict), its
    events and notes, a test's steps and the counts of its judged assessments, and while it is
    active its live status."""
    q = select(Run).where(Run.id == run_id)
    row = db.scalar(q.options(selectinload(Run.events), selectinload(Run.assessments)))
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id}")
    out: RunDetail = public(row, getattr(request.app.state, "run_manager", None), RunDetail)
    judged = row.verdict is not None
    out.steps = [RunStep(**s) for s in report_files.run_steps(FsPath(row.run_dir), judged)]
    if judged and row.assessments:
        out.assessments_summary = AssessmentsSummary(
            **run_results.assessments_summary(row.assessments)
        )
    return out


@router.post(
    "/api/runs/{run_id}/stop",
    response_model=StopPublic,
    responses={**NOT_FOUND, 409: {"description": "the run is not active"}},
)
def stop_run(run_id: RunIdPath, request: Request, db: SessionDep, user: ViewerUser) -> StopPublic:
    """Controlled stop (HILS: torque ramps to zero, then the drives are disabled). Simulation
    runs need engineer or above, HILS runs operator or above (a refusal
    names the one needed). The answer comes at once; the run's status follows."""
    row = run_row(db, run_id)
    need_role_for_mode(user, row.mode, "stopping")
    manager = manager_of(request)
    if manager.stop_run(run_id, user.username) is None:
        raise HTTPException(status.HTTP_409_CONFLICT, f"run {run_id} is not active ({row.status})")
    audit.record(db, user, "run.stop", f"run:{run_id}", {"mode": row.mode})
    db.commit()
    return StopPublic(run_id=run_id, status="stopping", message="stop requested")


@router.post("/api/estop", response_model=EstopPublic)
def estop(request: Request, db: SessionDep, user: OperatorUser) -> EstopPublic:
    """E-stop: immediate torque-off and disable of every active HILS run (the bench's watchdog
    backs it up). Answers 200 also when nothing runs, saying so."""
    manager = manager_of(request)
    stopped = manager.estop(user.username)
    audit.record(db, user, "run.estop", ",".join(f"run:{r}" for r in stopped), {"runs": stopped})
    db.commit()
    if stopped:
        return EstopPublic(stopped=stopped, message="e-stop sent to " + ", ".join(stopped))
    return EstopPublic(stopped=[], message="no HILS run is active: nothing to stop")


@router.post(
    "/api/runs/{run_id}/notes",
    response_model=RunEventPublic,
    status_code=status.HTTP_201_CREATED,
    responses=NOT_FOUND,
)
def add_note(
    run_id: RunIdPath, body: NoteCreate, request: Request, db: SessionDep, user: EngineerUser
) -> RunEventPublic:
    """An operator note on the run's timeline (kind "note"). ``t_s`` unset: the live run's
    current time; t = 0 (the run's start) while the run has no sample yet (created, starting);
    the run's end (its simulated time) once it ended (0 when it ended without one)."""
    row = run_row(db, run_id)
    t_s = body.t_s
    if t_s is None:
        manager = getattr(request.app.state, "run_manager", None)
        active = manager.get(run_id) if manager is not None else None
        t_s = note_time_s(row, active)
    ev = RunEvent(run_id=run_id, t_s=t_s, kind="note", text=body.text, user=user.username)
    db.add(ev)
    db.flush()
    audit.record(db, user, "run.note", f"run:{run_id}", {"event": ev.id, "t_s": t_s})
    db.commit()
    return RunEventPublic.model_validate(ev)


def note_time_s(row: Run, active: ActiveRun | None) -> float:
    """Where a note without a time goes [s]: the live time, 0 before the first sample, the
    end of a finished run."""
    if active is not None:
        t = active.time_s()
        return t if t is not None else 0.0
    simulated, _ = run_times(row, None)
    return simulated if simulated is not None else 0.0
