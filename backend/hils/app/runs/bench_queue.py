"""The bench queue: tests queued by operators run one after another, unattended.

``BenchQueue(manager)`` is owned by the ``RunManager`` (``start``/``stop`` with it). Its rows are
``queue_items`` (one campaign, ``repetitions`` runs of it) and ``queue_control`` (one row: the
queue's state ``running`` | ``paused`` | ``idle`` and why), so the queue outlives the server: a
queue that was running when the server stopped comes back **paused**, with an audit entry and
a reason saying so, never running by itself.

A background task wakes when something changed (a route, a run's end: ``run_ended``) and every
``TICK_S``; ``step`` then, while the queue is ``running``, no HILS run is active, a simulation
slot is free and the trip latch is clear, starts the next repetition of the running item (or
of the first queued one) through ``RunManager.start_run``, the path of
``POST /api/campaigns/{id}/runs``: the campaign is read and checked against the model files
again and the permissives are checked again, as the operator who queued it. A refusal pauses the
queue with its reason (the item stays queued, the reason in its note); a deleted campaign
skips its item.

When a queue run ended, ``settle_run`` records its verdict (the run row's ``verdict`` when the
schema has it, else ``verdict`` of ``test-result.json`` in the run directory, else null) and:

* a trip (status faulted or aborted): with ``continue_on_trip`` the queue recovers by itself:
  the trip latch is acknowledged as user ``bench-queue`` with the note
  ``automatic recovery after <cause>`` (``trip_latch.acknowledge``: audited, an event of the
  run) and the queue goes on; without it the item is ``stopped`` and the queue pauses with the
  reason ``trip: <cause>``, the latch left for an operator;
* a run that failed at set-up pauses the queue (``run <id> failed: <cause>``);
* otherwise the item goes on to its next repetition, or is ``done``.

Pausing lets the current run finish (it is not stopped); the queue then starts nothing more.
Every change is pushed to every console with the live ``state`` message (``queue``).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import threading
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session

from hils.app.core import audit
from hils.app.core.tables import QueueControl, QueueItem, Run, RunEvent, User, utc_now
from hils.app.runs import campaign_store, trip_latch
from hils.app.runs.queue_store import (
    control_row,
    iso,
    pass_items,
    progress,
    queued_items,
    refusal_text,
    run_verdict,
    running_item,
    trip_cause,
)
from hils.realtime.run_record import FINAL_STATUSES

if TYPE_CHECKING:
    from hils.app.runs.run_manager import RunManager

log = logging.getLogger("hils.app.runs.queue")

TICK_S = 0.5  # the queue looks again at least this often
QUEUE_USER = "bench-queue"  # who acknowledges a trip in an automatic recovery
TRIP_STATUSES = trip_latch.LATCHING_STATUSES
RESTART_REASON = "the server restarted while the queue was running: press start to go on"
ROLE_FOR_MODE = {"hils": "operator", "simulation": "engineer"}


class QueueError(ValueError):
    """A queue command that cannot be done now (answered 409 with the reason)."""


class BenchQueue:
    """The queue's commands (any thread; each takes the caller's session and commits) and its
    background task (see the module docstring)."""

    def __init__(self, manager: RunManager) -> None:
        self.manager = manager
        self.session_factory = manager.session_factory
        self._lock = threading.RLock()  # one change of the queue at a time (routes, task)
        self._wake: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None

    # ------------------------------------------------------------------ lifetime
    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._wake = asyncio.Event()
        await asyncio.to_thread(self.resume_after_restart)
        self._task = self._loop.create_task(self._run(), name="bench-queue")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    def wake(self) -> None:
        """Look at the queue now (thread-safe)."""
        if self._loop is not None and self._wake is not None and not self._loop.is_closed():
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(self._wake.set)

    async def run_ended(self, run_id: str) -> None:
        """The run manager's hook: a run ended (the queue's or any other): settle it."""
        try:
            await asyncio.to_thread(self.settle_run, run_id)
        except Exception:  # the run's record is written; the queue's step tries again
            log.exception("bench queue: settling run %s failed", run_id)
            self.wake()

    async def _run(self) -> None:
        assert self._wake is not None
        while True:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), TICK_S)
            self._wake.clear()
            try:
                await asyncio.to_thread(self.step)
            except Exception:  # the queue must survive a bad step (logged, tried again)
                log.exception("bench queue: step failed")

    def resume_after_restart(self) -> None:
        """At start-up: a queue left running comes back paused (audited, with the reason); an
        item left running goes back to queued (its interrupted run was recovered as aborted)."""
        with self._lock, self.session_factory() as db:
            control = control_row(db)
            if control.state == "running":
                self._set_state(db, control, "paused", RESTART_REASON, None)
            item = running_item(db)
            if item is not None:  # its run was recovered (aborted): no automatic recovery
                last = item.run_ids[-1] if item.run_ids else None
                runs = db.scalars(select(Run).where(Run.id.in_(item.run_ids[len(item.verdicts) :])))
                item.verdicts = [*item.verdicts, *(run_verdict(r) for r in runs)]
                item.verdicts += [None] * (len(item.run_ids) - len(item.verdicts))
                item.note = f"interrupted by a server restart (run {last})"
                if len(item.run_ids) < item.repetitions:
                    item.state = "queued"
                else:
                    item.state, item.ended_at = "stopped", utc_now()
            db.commit()
            self.publish(db)

    # ------------------------------------------------------------------ commands
    def add(
        self,
        db: Session,
        user: User,
        campaign_id: int,
        mode: str,
        repetitions: int,
        continue_on_trip: bool,
    ) -> QueueItem:
        campaign = campaign_store.get_live(db, campaign_id)
        if campaign is None:
            raise LookupError(f"no campaign {campaign_id}")
        with self._lock:
            last = db.scalar(select(QueueItem.position).order_by(QueueItem.position.desc()))
            item = QueueItem(
                position=(last or 0) + 1,
                campaign_id=campaign.id,
                campaign_name=campaign.name,
                mode=mode or campaign.mode,
                repetitions=repetitions,
                continue_on_trip=continue_on_trip,
                queued_by=user.username,
                queued_at=utc_now(),
                state="queued",
                run_ids=[],
                verdicts=[],
                note="",
            )
            db.add(item)
            db.flush()
            detail = {
                "campaign": campaign.name,
                "mode": item.mode,
                "repetitions": repetitions,
                "continue_on_trip": continue_on_trip,
            }
            audit.record(db, user, "queue.add", f"queue_item:{item.id}", detail)
            db.commit()
            self._changed(db)
            return item

    def cancel(self, db: Session, user: User, item: QueueItem) -> QueueItem:
        with self._lock:
            db.refresh(item)
            if item.state != "queued":
                raise QueueError(f"item {item.id} is {item.state}: only a queued item is cancelled")
            item.state, item.ended_at = "cancelled", utc_now()
            item.note = f"cancelled by {user.username}"
            audit.record(db, user, "queue.cancel", f"queue_item:{item.id}", {})
            db.commit()
            self._changed(db)
            return item

    def move(self, db: Session, user: User, item: QueueItem, position: int) -> QueueItem:
        """Put a queued item at ``position`` (1: next) among the queued items."""
        with self._lock:
            db.refresh(item)
            if item.state != "queued":
                raise QueueError(f"item {item.id} is {item.state}: only a queued item is moved")
            order = [i for i in queued_items(db) if i.id != item.id]
            order.insert(min(position, len(order) + 1) - 1, item)
            for n, i in enumerate(order, start=1):
                i.position = n
            audit.record(db, user, "queue.move", f"queue_item:{item.id}", {"position": position})
            db.commit()
            self._changed(db)
            return item

    def start_queue(self, db: Session, user: User) -> QueueControl:
        with self._lock:
            control = control_row(db)
            if control.state != "running":
                if running_item(db) is None and not queued_items(db):
                    raise QueueError("nothing is queued: add an item first")
                if control.state == "idle":
                    control.pass_started_at = utc_now()
                self._set_state(db, control, "running", "", user)
                db.commit()
            self._changed(db)
            return control

    def pause(self, db: Session, user: User) -> QueueControl:
        with self._lock:
            control = control_row(db)
            if control.state == "running":
                self._set_state(db, control, "paused", f"paused by {user.username}", user)
                db.commit()
            self._changed(db)
            return control

    # ------------------------------------------------------------------ the background step
    def step(self) -> None:
        """Settle a finished queue run, then start the next repetition when the queue may."""
        with self._lock, self.session_factory() as db:
            control = control_row(db)
            item = running_item(db)
            if item is not None:
                self._settle_finished(db, item)
            db.commit()
            if control.state != "running":
                self.publish(db)
                return
            item = running_item(db)
            if item is not None and len(item.verdicts) < len(item.run_ids):
                return  # its run is going (or ending: settled once the run manager let it go)
            if item is None:
                pending = queued_items(db)
                if not pending:
                    self._set_state(db, control, "idle", "queue finished", None)
                    db.commit()
                    self.publish(db)
                    return
                item = pending[0]
            if self._bench_busy():
                return  # another run holds the bench (or every simulation slot): wait
            self._start_next(db, control, item)
            self.publish(db)

    def _bench_busy(self) -> bool:
        from hils.app.runs.run_manager import MAX_SIMULATION_RUNS

        m = self.manager
        with m._lock:
            modes = [r.mode for r in m.active.values()]
        return "hils" in modes or modes.count("simulation") >= MAX_SIMULATION_RUNS

    def _final(self, db: Session, run_id: str) -> bool:
        row = db.get(Run, run_id)
        return row is None or (row.status in FINAL_STATUSES and self.manager.get(run_id) is None)

    def _start_next(self, db: Session, control: QueueControl, item: QueueItem) -> None:
        from hils.app.core.errors import FieldError
        from hils.app.routes.campaigns import validate_campaign_document
        from hils.app.runs.run_manager import RunConflict

        if len(item.run_ids) >= item.repetitions:  # every repetition ran (not expected here)
            item.state, item.ended_at = "done", item.ended_at or utc_now()
            db.commit()
            self.wake()
            return
        row = campaign_store.get_live(db, item.campaign_id) if item.campaign_id else None
        if row is None:
            item.state, item.ended_at = "skipped", utc_now()
            item.note = f"campaign {item.campaign_name} was deleted: skipped"
            audit.record(db, None, "queue.skip", f"queue_item:{item.id}", {"note": item.note})
            db.commit()
            self.wake()
            return
        blocker = trip_latch.start_blocker(db)
        user = self._operator(db, item)
        try:
            if blocker is not None:
                raise RunConflict(blocker)
            if isinstance(user, str):
                raise RunConflict(user)
            campaign = validate_campaign_document(row.document, self.manager.settings.models_dir)
            if campaign.mode != item.mode:
                campaign = dataclasses.replace(campaign, mode=item.mode)
            run = self.manager.start_run(db, campaign, row.id, user, row.version)
        except (RunConflict, FieldError) as exc:
            db.rollback()
            reason = refusal_text(exc)
            item.note = f"refused: {reason}"
            self._set_state(db, control, "paused", f"item {item.id} refused: {reason}", None)
            db.commit()
            return
        k = len(item.run_ids) + 1
        item.run_ids = [*item.run_ids, run.id]
        item.state, item.note = "running", ""
        item.started_at = item.started_at or utc_now()
        text = f"started by the bench queue: item {item.id}, repetition {k} of {item.repetitions}"
        db.add(RunEvent(run_id=run.id, t_s=0.0, kind="queue", text=text, user=QUEUE_USER))
        db.commit()

    @staticmethod
    def _operator(db: Session, item: QueueItem) -> User | str:
        """The user the run starts as (who queued it), or why it cannot start as them."""
        from hils.app.core.deps import role_at_least

        user = db.scalar(select(User).where(User.username == item.queued_by))
        need = ROLE_FOR_MODE.get(item.mode, "operator")
        if user is None or not user.active:
            return f"user {item.queued_by} who queued it is not an active account"
        if not role_at_least(user.role, need):
            return f"user {item.queued_by} is {user.role}: a {item.mode} run needs {need}"
        return user

    # ------------------------------------------------------------------ a run's end
    def settle_run(self, run_id: str) -> bool:
        """The queue's part of ``run_id``'s end (what the run-end hook leads to); True if the
        run was a queue run that had ended and was not settled yet."""
        with self._lock, self.session_factory() as db:
            item = running_item(db)
            if item is None or not item.run_ids or item.run_ids[-1] != run_id:
                return False
            done = self._settle_finished(db, item)
            db.commit()
            self.publish(db)
        self.wake()
        return done

    def _settle_finished(self, db: Session, item: QueueItem) -> bool:
        if len(item.verdicts) >= len(item.run_ids):
            return False  # settled (or nothing started yet)
        run_id = item.run_ids[-1]
        row = db.get(Run, run_id)
        if row is not None and not self._final(db, run_id):
            return False
        verdict = run_verdict(row) if row is not None else None
        item.verdicts = [*item.verdicts, verdict]
        status = row.status if row is not None else "missing"
        cause = trip_cause(row) if row is not None else "its run row is missing"
        control = control_row(db)
        if status in TRIP_STATUSES and item.continue_on_trip:
            self._recover(db, row, cause)
        elif status in TRIP_STATUSES or status in ("failed", "missing"):
            item.state, item.ended_at = "stopped", utc_now()
            reason = (
                f"trip: {cause}" if status in TRIP_STATUSES else f"run {run_id} {status}: {cause}"
            )
            item.note = reason
            if control.state == "running":
                self._set_state(db, control, "paused", reason, None)
            return True
        if len(item.run_ids) >= item.repetitions:
            item.state, item.ended_at = "done", utc_now()
        return True

    def _recover(self, db: Session, row: Run | None, cause: str) -> None:
        """Automatic recovery after a trip: the latch acknowledged as ``bench-queue``."""
        if row is None or row.mode != "hils" or row.acknowledged_at is not None:
            return
        note = f"automatic recovery after {cause}"
        try:
            trip_latch.acknowledge(db, row, User(username=QUEUE_USER, role="operator"), note)
        except trip_latch.NotLatched:
            return
        self.manager.refresh_latch()

    # ------------------------------------------------------------------ state, publication
    def _set_state(
        self, db: Session, control: QueueControl, state: str, reason: str, user: User | None
    ) -> None:
        control.state, control.reason = state, reason
        control.changed_by, control.changed_at = (user.username if user else None), utc_now()
        action = {"running": "queue.start", "paused": "queue.pause", "idle": "queue.idle"}[state]
        audit.record(db, user, action, "queue", {"reason": reason})

    def _changed(self, db: Session) -> None:
        self.publish(db)
        self.wake()

    def snapshot(self, db: Session) -> dict[str, Any]:
        """The queue as ``GET /api/queue`` and the live state show it."""
        control = control_row(db)
        items = pass_items(db, control)
        return {
            "state": control.state,
            "reason": control.reason,
            "changed_by": control.changed_by,
            "changed_at": control.changed_at,
            "pass_started_at": control.pass_started_at,
            "items": items,
            "progress": progress(items),
        }

    def publish(self, db: Session) -> None:
        """The queue's state to every console (the live state message's ``queue``)."""
        snap = self.snapshot(db)
        live = {
            "state": snap["state"],
            "reason": snap["reason"],
            "changed_at": iso(snap["changed_at"]),
            **snap["progress"],
        }
        try:
            self.manager.hub.set_queue(live)
        except ValidationError:
            log.exception("bench queue: live state not sent")
