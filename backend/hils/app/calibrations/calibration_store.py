"""Every query of the ``calibrations`` table: the routes (``routes.calibrations``), the
calibration manager's thread and the lifespan's recovery call these. Writes add to the
caller's session and never commit."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, defer

from hils.app.core.tables import utc_now

from .calibration_table import ACTIVE_STATUSES, CalibrationRow


def add(db: Session, name: str, document: dict[str, Any], created_by: str | None) -> CalibrationRow:
    """A new row, status ``queued``, flushed (its id known), not committed."""
    row = CalibrationRow(
        name=name, document=document, status="queued", created_by=created_by, created_at=utc_now()
    )
    db.add(row)
    db.flush()
    return row


def get(db: Session, calibration_id: int) -> CalibrationRow | None:
    return db.get(CalibrationRow, calibration_id)


def list_newest(db: Session, limit: int, offset: int) -> list[CalibrationRow]:
    """Newest first, without the results (the summaries do not show them)."""
    q = (
        select(CalibrationRow)
        .options(defer(CalibrationRow.result), defer(CalibrationRow.progress))
        .order_by(CalibrationRow.created_at.desc(), CalibrationRow.id.desc())
    )
    return list(db.scalars(q.limit(limit).offset(offset)))


def mark_interrupted(db: Session) -> list[int]:
    """Calibrations left queued or running by a previous server: ``interrupted``. Their ids."""
    rows = list(
        db.scalars(select(CalibrationRow).where(CalibrationRow.status.in_(ACTIVE_STATUSES)))
    )
    for r in rows:
        r.status = "interrupted"
        r.ended_at = r.ended_at or utc_now()
        r.error = r.error or "the server stopped during the calibration"
    return [r.id for r in rows]
