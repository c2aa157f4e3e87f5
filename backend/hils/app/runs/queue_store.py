"""The bench queue's reads (``bench_queue.BenchQueue`` changes it): its control row, its items in
order, the current pass and its progress, and the verdict of a run.

The *pass* is what the console shows: the items finished since the queue was last started from
idle (``queue_control.pass_started_at``), then the running one, then the queued ones in order.
"""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from hils.app.core.tables import QueueControl, QueueItem, Run, utc_now

ACTIVE_ITEM_STATES = ("queued", "running")
RESULT_FILE = "test-result.json"  # hils.assessment.reports' JSON result (its verdict)
MAX_FINISHED_LISTED = 200


def run_verdict(row: Run) -> str | None:
    """The verdict of a judged test run: the row's (once the schema has it), else the run
    directory's test-result.json; None for a run that was not judged."""
    v = getattr(row, "verdict", None)
    if isinstance(v, str) and v:
        return v
    try:
        data = json.loads((Path(row.run_dir) / RESULT_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    v = data.get("verdict") if isinstance(data, dict) else None
    return v if isinstance(v, str) and v else None


def trip_cause(row: Run) -> str:
    return str((row.first_trip or {}).get("cause") or row.cause or row.status)


def control_row(db: Session) -> QueueControl:
    row = db.get(QueueControl, 1)
    if row is None:
        row = QueueControl(id=1, state="idle", reason="", changed_at=utc_now())
        db.add(row)
        db.flush()
    return row


def queued_items(db: Session) -> list[QueueItem]:
    """Items waiting (state queued), in queue order."""
    q = select(QueueItem).where(QueueItem.state == "queued")
    return list(db.scalars(q.order_by(QueueItem.position, QueueItem.id)))


def running_item(db: Session) -> QueueItem | None:
    q = select(QueueItem).where(QueueItem.state == "running").order_by(QueueItem.id)
    return db.scalars(q.limit(1)).first()


def pass_items(db: Session, control: QueueControl) -> list[QueueItem]:
    """The items of the current pass: finished since the queue was started from idle, then the
    running one, then the queued ones in order."""
    finished: list[QueueItem] = []
    if control.pass_started_at is not None:
        q = (
            select(QueueItem)
            .where(
                QueueItem.state.not_in(ACTIVE_ITEM_STATES),
                QueueItem.ended_at >= control.pass_started_at,
            )
            .order_by(QueueItem.ended_at, QueueItem.id)
            .limit(MAX_FINISHED_LISTED)
        )
        finished = list(db.scalars(q))
    running = running_item(db)
    return [*finished, *([running] if running else []), *queued_items(db)]


def progress(items: list[QueueItem]) -> dict[str, Any]:
    """Where the pass is: item i of n (cancelled items not counted), repetition k of m."""
    counted = [i for i in items if i.state != "cancelled"]
    counts = {s: sum(i.state == s for i in items) for s in ("queued", "running", "done")}
    counts["stopped"] = sum(i.state in ("stopped", "skipped") for i in items)
    current = next((i for i in counted if i.state == "running"), None)
    out: dict[str, Any] = {
        "item_id": None,
        "item_index": None,
        "items_total": len(counted),
        "repetition": None,
        "repetitions": None,
        "campaign_name": None,
        "run_id": None,
        "text": "",
        "counts": counts,
    }
    if current is not None:
        index = counted.index(current) + 1
        k = max(1, len(current.run_ids))
        out.update(
            item_id=current.id,
            item_index=index,
            repetition=k,
            repetitions=current.repetitions,
            campaign_name=current.campaign_name,
            run_id=current.run_ids[-1] if current.run_ids else None,
            text=f"item {index} of {len(counted)}, repetition {k} of {current.repetitions}",
        )
    return out


def iso(t: datetime | None) -> str | None:
    return t.isoformat() if t is not None else None


def refusal_text(exc: Exception) -> str:
    detail = getattr(exc, "detail", None)
    if callable(detail):
        items = detail()
        return "; ".join(f"{i['field']}: {i['msg']}" for i in items)
    return str(exc)
