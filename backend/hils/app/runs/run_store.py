"""The run manager's writes to the ``runs`` and ``run_events`` tables.

A run's row is created (status "created", the campaign document frozen) with its audit entry in
the request's transaction; the background task then moves it to "starting"/"running" and, at
the end, copies the final run record (``run.json``) into it with the record's events, in one
commit, so the row and the run directory agree. Each background write has its own session.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from hils.app.core import audit
from hils.app.core.tables import Run, RunEvent, User, utc_now
from hils.realtime.campaign import Campaign
from hils.realtime.run_record import FINAL_STATUSES, clean_json

KIND_LENGTH = 32


def create_run(
    db: Session,
    run_id: str,
    campaign: Campaign,
    campaign_id: int | None,
    user: User,
    run_dir: Path,
    campaign_version: int | None = None,
) -> Run:
    """The run's row and its audit entry, committed; ``campaign_version``: the version of the
    stored campaign that ``campaign`` was read from (with its document, in the same row)."""
    version = campaign_version
    row = Run(
        id=run_id,
        campaign_id=campaign_id,
        campaign_version=version,
        campaign_name=campaign.name,
        document=campaign.to_dict(),
        mode=campaign.mode,
        status="created",
        cause="",
        created_by=user.username,
        run_dir=str(run_dir),
    )
    db.add(row)
    detail = {"campaign": campaign.name, "mode": campaign.mode, "campaign_version": version}
    audit.record(db, user, "run.start", f"run:{run_id}", detail)
    db.commit()
    return row


def write_status(
    factory: sessionmaker[Session], run_id: str, status: str, started_at: str | None
) -> None:
    with factory() as db:
        row = db.get(Run, run_id)
        if row is None or row.status in FINAL_STATUSES:
            return
        row.status = status
        if started_at:
            row.started_at = parse_time(started_at)
        db.commit()


def write_end(factory: sessionmaker[Session], run_id: str, status: str, cause: str) -> None:
    """A run that ended without a final record of its session."""
    with factory() as db:
        row = db.get(Run, run_id)
        if row is not None and row.status not in FINAL_STATUSES:
            row.status, row.cause, row.ended_at = status, cause, utc_now()
            audit.record(db, None, "run.end", f"run:{run_id}", {"status": status, "cause": cause})
            db.commit()


def write_final(
    factory: sessionmaker[Session],
    run_id: str,
    record: dict[str, Any],
    poll_time_max_s: float = 0.0,
) -> None:
    """The final record into the row (and its events into run_events), in one commit."""
    with factory() as db:
        row = db.get(Run, run_id)
        if row is None:
            return
        apply_final_record(db, row, record, poll_time_max_s)
        detail = {"status": row.status, "cause": row.cause}
        audit.record(db, None, "run.end", f"run:{row.id}", detail)
        db.commit()


def apply_final_record(
    db: Session, row: Run, record: dict[str, Any], poll_time_max_s: float = 0.0
) -> None:
    """Status, cause, times, statistics, first trip and events of a final record into ``row``
    (no commit): a run's end, and a run recovered from its worker's journal at start-up."""
    rec = clean_json(record)
    row.status = rec.get("status") or "aborted"
    row.cause = rec.get("cause") or ""
    row.started_at = parse_time(rec.get("started_at")) or row.started_at
    row.ended_at = parse_time(rec.get("ended_at")) or utc_now()
    stats = dict(rec.get("statistics") or {})
    stats["poll_time_max_ms"] = round(poll_time_max_s * 1e3, 3)  # the server's poll
    row.statistics = stats
    row.first_trip = rec.get("first_trip")
    for e in rec.get("events") or []:
        t_s, kind, text = [*list(e), None, "", ""][:3]
        db.add(
            RunEvent(
                run_id=row.id,
                t_s=float(t_s) if isinstance(t_s, int | float) else None,
                kind=str(kind)[:KIND_LENGTH],
                text=str(text),
            )
        )


def parse_time(iso: str | None) -> datetime | None:
    if not iso:
        return None
    try:
        return datetime.fromisoformat(iso)
    except ValueError:
        return None
