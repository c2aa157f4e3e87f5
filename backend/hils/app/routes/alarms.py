"""The alarm latch: GET /api/alarms, POST /api/alarms/{alarm_id}/acknowledge,
POST /api/alarms/acknowledge.

Every role sees the alarms; acknowledging needs operator or above, is audited
(``alarm.acknowledge``, ``alarm.acknowledge_all``) and becomes an event of the run (kind
``alarm_acknowledge``). Every console is told at once (the live state's ``alarm_latch``).
Alarms do not block starts: the trip latch does (``routes/trips.py``).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, Query, Request, status

from hils.app.core.db import SessionDep
from hils.app.core.deps import OperatorUser, ViewerUser
from hils.app.core.tables import Alarm
from hils.app.runs import alarm_latch

from ..schemas.alarms import (
    AlarmAcknowledge,
    AlarmAcknowledgeAll,
    AlarmPublic,
    AlarmsAcknowledged,
    AlarmState,
)
from ..schemas.runs import RUN_ID_PATTERN

router = APIRouter(prefix="/api/alarms", tags=["alarms"])

MAX_LIST = 500
AlarmIdPath = Annotated[int, Path(ge=1, le=2**31 - 1, description="alarm id")]


def _refresh(request: Request) -> None:
    manager = getattr(request.app.state, "run_manager", None)
    if manager is not None:
        manager.refresh_alarms()


@router.get("", response_model=list[AlarmPublic])
def list_alarms(
    db: SessionDep,
    _user: ViewerUser,
    state: Annotated[
        AlarmState, Query(description="active: not acknowledged yet; all: acknowledged too")
    ] = "active",
    run_id: Annotated[
        str | None, Query(pattern=RUN_ID_PATTERN, description="only this run's")
    ] = None,
    limit: Annotated[int, Query(ge=1, le=MAX_LIST)] = alarm_latch.MAX_ACTIVE_LISTED,
) -> list[AlarmPublic]:
    """Alarms, newest raise first (default: the active ones, at most 50)."""
    rows = alarm_latch.listing(db, state, run_id, limit)
    return [AlarmPublic.model_validate(a) for a in rows]


@router.post(
    "/acknowledge",
    response_model=AlarmsAcknowledged,
    responses={422: {"description": "a bad run id or note"}},
)
def acknowledge_all(
    body: AlarmAcknowledgeAll, request: Request, db: SessionDep, user: OperatorUser
) -> AlarmsAcknowledged:
    """Acknowledge every active alarm, or those of ``run_id`` (operator); none active: an empty
    list, nothing recorded."""
    rows = alarm_latch.acknowledge_all(db, user, body.note, body.run_id)
    out = AlarmsAcknowledged(acknowledged=[AlarmPublic.model_validate(a) for a in rows])
    if rows:
        _refresh(request)
    return out


@router.post(
    "/{alarm_id}/acknowledge",
    response_model=AlarmPublic,
    responses={
        404: {"description": "no such alarm"},
        409: {"description": "already acknowledged"},
    },
)
def acknowledge(
    alarm_id: AlarmIdPath,
    body: AlarmAcknowledge,
    request: Request,
    db: SessionDep,
    user: OperatorUser,
) -> AlarmPublic:
    """Acknowledge one alarm (operator): it leaves the latch, named, timed and audited."""
    row = db.get(Alarm, alarm_id, with_for_update=True)
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no alarm {alarm_id}")
    try:
        alarm_latch.acknowledge(db, row, user, body.note)
    except alarm_latch.AlreadyAcknowledged as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    out = AlarmPublic.model_validate(row)
    _refresh(request)
    return out
