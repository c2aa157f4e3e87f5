"""The trip latch: GET /api/trips/latched, POST /api/runs/{run_id}/acknowledge.

Every role sees the latch; acknowledging a trip needs operator or above, is audited and becomes
an event of the run (kind "acknowledge", with the user and the note). A HILS start is refused
while any tripped run is unacknowledged (``trip_latch.start_blocker``).
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, status

from hils.app.core.db import SessionDep
from hils.app.core.deps import OperatorUser, ViewerUser
from hils.app.runs import trip_latch

from ..schemas.runs import RunEventPublic
from ..schemas.trips import AcknowledgeCreate, LatchPublic
from .runs import RunIdPath, run_row

router = APIRouter(tags=["trips"])


@router.get("/api/trips/latched", response_model=LatchPublic | None)
def latched(db: SessionDep, _user: ViewerUser) -> LatchPublic | None:
    """The newest tripped HILS run not yet acknowledged (null: nothing latched)."""
    latch = trip_latch.latched(db)
    return LatchPublic(**latch) if latch is not None else None


@router.post(
    "/api/runs/{run_id}/acknowledge",
    response_model=RunEventPublic,
    responses={404: {"description": "no such run"}, 409: {"description": "nothing to clear"}},
)
def acknowledge(
    run_id: RunIdPath,
    body: AcknowledgeCreate,
    request: Request,
    db: SessionDep,
    user: OperatorUser,
) -> RunEventPublic:
    """Acknowledge the run's trip (operator): clears its latch, names who and when."""
    row = run_row(db, run_id)
    manager = getattr(request.app.state, "run_manager", None)
    if manager is not None and manager.get(run_id) is not None:
        raise HTTPException(status.HTTP_409_CONFLICT, f"run {run_id} is still active")
    try:
        ev = trip_latch.acknowledge(db, row, user, body.note)
    except trip_latch.NotLatched as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    out = RunEventPublic.model_validate(ev)
    if manager is not None:
        manager.refresh_latch()
    return out
