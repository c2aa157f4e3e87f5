"""The trip latch: state of the server, not of a browser tab.

A HILS run that ended ``faulted`` (a trip or an e-stop; its first trip latched by the worker) or
``aborted`` (a process died: the bench's state is not known) *latches* until an operator
acknowledges it (``acknowledge``: named, timed, with an optional note, audited, and an event of
the run). While any HILS run is latched, a new HILS start is refused with the reason
(``start_blocker``), through the browser and through REST alike. Every console and the monitor
show the same latch: the run manager pushes ``latched()`` with the live state.

A run stopped by an operator, completed, or failed at set-up (nothing was energized) does not
latch.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from hils.app.core import audit
from hils.app.core.tables import Run, RunEvent, User, utc_now

LATCHING_STATUSES = ("faulted", "aborted")
MAX_LATCHED_LISTED = 20


class NotLatched(ValueError):
    """The run has nothing to acknowledge (not a HILS run, not ended by a trip, or done)."""


def _latched_query() -> Any:
    return (
        select(Run)
        .where(
            Run.mode == "hils",
            Run.status.in_(LATCHING_STATUSES),
            Run.acknowledged_at.is_(None),
        )
        .order_by(Run.created_at.desc(), Run.id.desc())
    )


def latched_runs(db: Session) -> list[Run]:
    """Unacknowledged tripped HILS runs, newest first."""
    return list(db.scalars(_latched_query().limit(MAX_LATCHED_LISTED)))


def describe(run: Run) -> dict[str, Any]:
    """What a console shows of one latched run (JSON-ready)."""
    stats = run.statistics or {}
    trips = stats.get("trips") or ([run.first_trip] if run.first_trip else [])
    return {
        "run_id": run.id,
        "campaign_name": run.campaign_name,
        "status": run.status,
        "cause": run.cause,
        "first_trip": run.first_trip,
        "trips": trips,
        "bench_faults": stats.get("bench_faults") or {},
        "ended_at": run.ended_at.isoformat() if run.ended_at else None,
    }


def latched(db: Session) -> dict[str, Any] | None:
    """The latch as every console shows it: the newest latched run and how many are latched
    (None: nothing latched)."""
    runs = latched_runs(db)
    if not runs:
        return None
    return {**describe(runs[0]), "count": len(runs), "runs": [r.id for r in runs]}


def start_blocker(db: Session) -> str | None:
    """Why a HILS start must be refused now (None: it may start)."""
    runs = latched_runs(db)
    if not runs:
        return None
    r = runs[0]
    trip = (r.first_trip or {}).get("cause") or r.cause or r.status
    more = f" (and {len(runs) - 1} more)" if len(runs) > 1 else ""
    return (
        f"run {r.id} ended {r.status} (first trip: {trip}) and is not acknowledged{more}: "
        "an operator must acknowledge the trip first"
    )


def acknowledge(db: Session, run: Run, user: User, note: str) -> RunEvent:
    """Acknowledge ``run``'s trip (commits). ``NotLatched`` when there is nothing to clear."""
    if run.mode != "hils" or run.status not in LATCHING_STATUSES:
        raise NotLatched(f"run {run.id} is {run.status}: it has no trip to acknowledge")
    if run.acknowledged_at is not None:
        raise NotLatched(
            f"run {run.id} was acknowledged by {run.acknowledged_by} at "
            f"{run.acknowledged_at.isoformat()}"
        )
    now = utc_now()
    run.acknowledged_at, run.acknowledged_by, run.acknowledge_note = now, user.username, note
    trip = (run.first_trip or {}).get("cause") or run.cause
    text = f"trip acknowledged by {user.username}: {trip}" + (f" - {note}" if note else "")
    ev = RunEvent(run_id=run.id, t_s=None, kind="acknowledge", text=text, user=user.username)
    db.add(ev)
    audit.record(db, user, "run.acknowledge", f"run:{run.id}", {"trip": trip, "note": note})
    db.commit()
    return ev
