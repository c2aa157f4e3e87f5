"""The bench queue: GET /api/queue, items (add, cancel, move), start, pause, the summary.

Roles: viewers read the queue and its summary; operators (and admins) change it. Each change
is audited (``queue.add``, ``queue.cancel``, ``queue.move``, ``queue.start``, ``queue.pause``)
and pushed to every console with the live state (``hils.app.runs.bench_queue``).
"""

from __future__ import annotations

from collections import Counter
from datetime import UTC, datetime, timedelta
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, status
from sqlalchemy import or_, select

from hils.app.core.db import SessionDep
from hils.app.core.deps import IdPath, OperatorUser, ViewerUser, query_time_utc
from hils.app.core.errors import FieldError, ResponsesDoc
from hils.app.core.tables import QueueItem, Run
from hils.app.runs.bench_queue import BenchQueue, QueueError
from hils.app.runs.queue_store import run_verdict

from ..schemas.queue import (
    QueueItemCreate,
    QueueItemMove,
    QueueItemPublic,
    QueuePublic,
    QueueSummary,
    QueueSummaryRun,
)
from .runs import manager_of

router = APIRouter(prefix="/api/queue", tags=["queue"])
NOT_FOUND: ResponsesDoc = {404: {"description": "no such queue item"}}
CONFLICT: ResponsesDoc = {409: {"description": "the item is not queued (or nothing is queued)"}}
SUMMARY_DEFAULT = timedelta(hours=24)


def queue_of(request: Request) -> BenchQueue:
    return manager_of(request).queue


def item_row(db: SessionDep, item_id: int) -> QueueItem:
    row = db.get(QueueItem, item_id)
    if row is None:
        raise FieldError("item_id", f"no queue item {item_id}", 404, loc=["path", "item_id"])
    return row


def conflict(exc: QueueError, field: str) -> FieldError:
    return FieldError(field, str(exc), status.HTTP_409_CONFLICT, loc=["path", field])


@router.get("", response_model=QueuePublic)
def get_queue(request: Request, db: SessionDep, _user: ViewerUser) -> Any:
    """The queue's state (running, paused with its reason, idle), the items of the current pass
    with their runs and verdicts, and the progress ("item i of n, repetition k of m")."""
    return queue_of(request).snapshot(db)


@router.post(
    "/items",
    response_model=QueueItemPublic,
    status_code=status.HTTP_201_CREATED,
    responses={404: {"description": "no such campaign"}, 422: {}},
)
def add_item(
    body: QueueItemCreate, request: Request, db: SessionDep, user: OperatorUser
) -> QueueItem:
    """Queue a campaign (a test) to run ``repetitions`` times, after the items queued before."""
    try:
        return queue_of(request).add(
            db, user, body.campaign_id, body.mode or "", body.repetitions, body.continue_on_trip
        )
    except LookupError as exc:
        raise FieldError("campaign_id", str(exc), status.HTTP_404_NOT_FOUND) from exc


@router.delete(
    "/items/{item_id}", response_model=QueueItemPublic, responses={**NOT_FOUND, **CONFLICT}
)
def cancel_item(item_id: IdPath, request: Request, db: SessionDep, user: OperatorUser) -> Any:
    """Cancel a queued item (a running item's run is stopped with POST /api/runs/{id}/stop)."""
    try:
        return queue_of(request).cancel(db, user, item_row(db, item_id))
    except QueueError as exc:
        raise conflict(exc, "item_id") from exc


@router.post(
    "/items/{item_id}/move",
    response_model=QueueItemPublic,
    responses={**NOT_FOUND, **CONFLICT, 422: {}},
)
def move_item(
    item_id: IdPath, body: QueueItemMove, request: Request, db: SessionDep, user: OperatorUser
) -> Any:
    """Put a queued item at ``position`` among the queued items (1: next)."""
    try:
        return queue_of(request).move(db, user, item_row(db, item_id), body.position)
    except QueueError as exc:
        raise conflict(exc, "item_id") from exc


@router.post("/start", response_model=QueuePublic, responses=CONFLICT)
def start_queue(request: Request, db: SessionDep, user: OperatorUser) -> Any:
    """Run the queue: its items one after another, each re-checking its permissives."""
    queue = queue_of(request)
    try:
        queue.start_queue(db, user)
    except QueueError as exc:
        raise FieldError("queue", str(exc), status.HTTP_409_CONFLICT, loc=["path"]) from exc
    return queue.snapshot(db)


@router.post("/pause", response_model=QueuePublic)
def pause_queue(request: Request, db: SessionDep, user: OperatorUser) -> Any:
    """Pause: the current run goes on to its end, nothing more is started."""
    queue = queue_of(request)
    queue.pause(db, user)
    return queue.snapshot(db)


@router.get("/summary", response_model=QueueSummary, responses={422: {}})
def summary(
    db: SessionDep,
    _user: ViewerUser,
    since: Annotated[
        datetime | None, Query(description="runs created at or after (ISO 8601; default 24 h ago)")
    ] = None,
) -> QueueSummary:
    """The morning summary: every queue run since ``since`` with its campaign, mode, status,
    cause, verdict and times, and how many runs had each verdict and status."""
    until = datetime.now(UTC)
    start = query_time_utc("since", since) or until - SUMMARY_DEFAULT
    items = db.scalars(
        select(QueueItem).where(
            QueueItem.started_at.is_not(None),
            or_(QueueItem.ended_at.is_(None), QueueItem.ended_at >= start),
        )
    )
    where = {rid: (item, k) for item in items for k, rid in enumerate(item.run_ids, start=1)}
    rows = db.scalars(
        select(Run)
        .where(Run.id.in_(list(where)), Run.created_at >= start)
        .order_by(Run.created_at, Run.id)
    )
    runs = []
    for r in rows:
        item, k = where[r.id]
        runs.append(
            QueueSummaryRun(
                run_id=r.id,
                item_id=item.id,
                repetition=k,
                campaign_name=r.campaign_name,
                mode=r.mode,
                status=r.status,
                cause=r.cause,
                verdict=run_verdict(r),
                acknowledged_by=r.acknowledged_by,
                created_at=r.created_at,
                started_at=r.started_at,
                ended_at=r.ended_at,
            )
        )
    verdicts = Counter(r.verdict or "none" for r in runs)
    statuses = Counter(r.status for r in runs)
    return QueueSummary(
        since=start, until=until, runs=runs, verdicts=dict(verdicts), statuses=dict(statuses)
    )
