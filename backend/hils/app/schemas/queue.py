"""The bench queue (``routes/queue.py``, ``hils.app.runs.bench_queue``): its items, its state and
progress, and the morning summary of the runs it made."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .live import LiveQueueCounts
from .runs import RunMode, RunStatus

QueueItemState = Literal["queued", "running", "done", "skipped", "cancelled", "stopped"]
QueueState = Literal["running", "paused", "idle"]
MAX_REPETITIONS = 1000

_BODY = ConfigDict(extra="forbid", strict=True)


class QueueItemCreate(BaseModel):
    model_config = _BODY

    campaign_id: int = Field(ge=1, le=2**31 - 1, description="the campaign (a test) to run")
    repetitions: int = Field(1, ge=1, le=MAX_REPETITIONS, description="runs of it, one by one")
    continue_on_trip: bool = Field(
        False,
        description="after a trip, acknowledge it automatically (user bench-queue, recorded) "
        "and go on; false: a trip pauses the queue for an operator",
    )
    mode: RunMode | None = Field(None, description="run it in this mode (null: the campaign's)")


class QueueItemMove(BaseModel):
    model_config = _BODY

    position: int = Field(
        ge=1, le=10**6, description="its new place among the queued items (1: next)"
    )


class QueueItemPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    position: int = Field(description="order among the queued items (smaller: sooner)")
    campaign_id: int | None = Field(description="null once the campaign is deleted")
    campaign_name: str = Field(description="the campaign's name when it was queued")
    mode: RunMode
    repetitions: int
    continue_on_trip: bool
    queued_by: str | None
    queued_at: datetime
    state: QueueItemState
    run_ids: list[str] = Field(description="its runs so far, in order")
    verdicts: list[str | None] = Field(
        description="the verdict of each ended run (pass, fail, error; null: not judged)"
    )
    started_at: datetime | None
    ended_at: datetime | None
    note: str = Field(description="why it was refused, stopped, skipped or cancelled")


class QueueProgress(BaseModel):
    item_id: int | None = Field(description="the running item (null: none)")
    item_index: int | None = Field(description="its place in the pass, from 1")
    items_total: int = Field(description="items of the pass, cancelled ones not counted")
    repetition: int | None
    repetitions: int | None
    campaign_name: str | None
    run_id: str | None = Field(description="the running item's current (or last) run")
    text: str = Field(description='"item i of n, repetition k of m" (empty: none running)')
    counts: LiveQueueCounts


class QueuePublic(BaseModel):
    state: QueueState = Field(description="running, paused (reason says why) or idle")
    reason: str
    changed_by: str | None = Field(description="who changed the state (null: the queue itself)")
    changed_at: datetime
    pass_started_at: datetime | None = Field(
        description="when the queue was last started from idle (the pass's items finished since)"
    )
    items: list[QueueItemPublic] = Field(
        description="the pass: finished items, the running one, the queued ones in order"
    )
    progress: QueueProgress


class QueueSummaryRun(BaseModel):
    run_id: str
    item_id: int
    repetition: int = Field(description="from 1")
    campaign_name: str
    mode: RunMode
    status: RunStatus
    cause: str
    verdict: str | None = Field(description="pass, fail, error; null: not judged (yet)")
    acknowledged_by: str | None = Field(description="who acknowledged its trip (bench-queue: auto)")
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None


class QueueSummary(BaseModel):
    since: datetime
    until: datetime
    runs: list[QueueSummaryRun] = Field(description="every queue run since ``since``, oldest first")
    verdicts: dict[str, int] = Field(description='runs per verdict ("none": not judged)')
    statuses: dict[str, int] = Field(description="runs per final status")
