"""The alarm latch: warnings of HILS runs, latched on the server until an operator acknowledges.

The worker raises an event of kind "warning" when a limit stays above its warning level for its
persistence (``hils.realtime.limits``: ``"speed_error: 37.6 rad/s above warn 30 rad/s for 200
ms"``) and "warning_cleared" when it is back (``"speed_error: back at or below 30 rad/s"``).
The run manager hands every new event of a HILS run to ``take_events`` after each poll (and
the last ones at the run's end):

- "warning": a new ``Alarm`` row (``record_warning``), unless the run already has an
  unacknowledged alarm of that limit: then that one counts the repeat (``count`` + 1, newest
  ``text``/``t_s``/``last_raised_at``, ``cleared_at`` back to null): a chattering limit makes
  one alarm, not thousands (the flooding guard; a partial unique index enforces it);
- "warning_cleared": ``cleared_at`` of that limit's newest alarm of the run not yet cleared
  (``record_cleared``). A cleared alarm stays latched (active) until it is acknowledged.

``acknowledge`` (one alarm) and ``acknowledge_all`` (every active one, or a run's) name the
operator, the time and the note, are audited (``alarm.acknowledge``, ``alarm.acknowledge_all``)
and become an event of the run (kind ``alarm_acknowledge``), like the trip latch
(``trip_latch``). The end of a run does not acknowledge anything: its alarms stay latched.

Every console shows the same alarms: the run manager pushes ``summary()`` with the live state
(``alarm_latch`` of the state message) after every change and every acknowledgement. Alarms are
independent of the trip latch: acknowledging alarms does not re-enable HILS starts, and a trip
acknowledgement does not acknowledge the run's alarms.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from hils.app.core import audit
from hils.app.core.tables import NAME_LENGTH, Alarm, RunEvent, User, utc_now

KIND_WARNING = "warning"
KIND_CLEARED = "warning_cleared"
EVENT_KINDS = (KIND_WARNING, KIND_CLEARED)
EVENT_ACKNOWLEDGE = "alarm_acknowledge"
ACTION_ACKNOWLEDGE = "alarm.acknowledge"
ACTION_ACKNOWLEDGE_ALL = "alarm.acknowledge_all"
MAX_ACTIVE_LISTED = 50
MAX_LATEST = 5  # alarms in the live state message
MAX_TEXT = 1000


class AlreadyAcknowledged(ValueError):
    """The alarm was acknowledged before."""


def limit_of(text: str) -> str:
    """The limit's name of a warning event's text (what precedes the first colon)."""
    name = text.split(":", 1)[0].strip() if ":" in text else text.strip()
    return (name or "unknown")[:NAME_LENGTH]


def _open_unacknowledged(db: Session, run_id: str, limit_name: str) -> Alarm | None:
    return db.scalars(
        select(Alarm)
        .where(
            Alarm.run_id == run_id,
            Alarm.limit_name == limit_name,
            Alarm.acknowledged_at.is_(None),
        )
        .with_for_update()
    ).first()


def record_warning(db: Session, run_id: str, t_s: float | None, text: str) -> Alarm:
    """A "warning" event of ``run_id``: a new alarm, or the repeat of its unacknowledged one
    (no commit)."""
    limit_name = limit_of(text)
    text = text[:MAX_TEXT]
    now = utc_now()
    alarm = _open_unacknowledged(db, run_id, limit_name)
    if alarm is None:
        alarm = Alarm(
            run_id=run_id,
            limit_name=limit_name,
            level="warning",
            text=text,
            t_s=t_s,
            count=1,
            raised_at=now,
            last_raised_at=now,
        )
        db.add(alarm)
    else:
        alarm.count += 1
        alarm.text, alarm.t_s, alarm.last_raised_at, alarm.cleared_at = text, t_s, now, None
    db.flush()
    return alarm


def record_cleared(db: Session, run_id: str, t_s: float | None, text: str) -> Alarm | None:
    """A "warning_cleared" event: ``cleared_at`` of the limit's newest alarm of the run not yet
    cleared (None: there is none); it stays latched until acknowledged (no commit)."""
    alarm = db.scalars(
        select(Alarm)
        .where(
            Alarm.run_id == run_id,
            Alarm.limit_name == limit_of(text),
            Alarm.cleared_at.is_(None),
        )
        .order_by(Alarm.id.desc())
        .limit(1)
    ).first()
    if alarm is not None:
        alarm.cleared_at = utc_now()
        db.flush()
    return alarm


def take_events(db: Session, run_id: str, events: Iterable[Sequence[Any]]) -> int:
    """The run record's events ``[t_s, kind, text]`` into alarms (commits); returns how many
    were warnings or clearings (0: nothing changed, nothing committed)."""
    n = 0
    for e in events:
        if len(e) < 3 or e[1] not in EVENT_KINDS:
            continue
        t_s = float(e[0]) if isinstance(e[0], int | float) else None
        if e[1] == KIND_WARNING:
            record_warning(db, run_id, t_s, str(e[2]))
        else:
            record_cleared(db, run_id, t_s, str(e[2]))
        n += 1
    if n:
        db.commit()
    return n


def _listed(run_id: str | None, active_only: bool) -> Any:
    q = select(Alarm)
    if active_only:
        q = q.where(Alarm.acknowledged_at.is_(None))
    if run_id is not None:
        q = q.where(Alarm.run_id == run_id)
    return q


def active(db: Session, run_id: str | None = None, limit: int = MAX_ACTIVE_LISTED) -> list[Alarm]:
    """Unacknowledged alarms (of ``run_id``, or of every run), newest raise first."""
    return listing(db, "active", run_id, limit)


def listing(
    db: Session, state: str = "active", run_id: str | None = None, limit: int = MAX_ACTIVE_LISTED
) -> list[Alarm]:
    """Alarms, newest raise first: ``state`` "active" (unacknowledged) or "all"."""
    q = _listed(run_id, state == "active")
    q = q.order_by(Alarm.last_raised_at.desc(), Alarm.id.desc()).limit(limit)
    return list(db.scalars(q))


def count_active(db: Session) -> int:
    return int(
        db.scalar(select(func.count()).select_from(Alarm).where(Alarm.acknowledged_at.is_(None)))
        or 0
    )


def describe(alarm: Alarm) -> dict[str, Any]:
    """What the live state message carries of one alarm (JSON-ready)."""
    return {
        "id": alarm.id,
        "run_id": alarm.run_id,
        "limit_name": alarm.limit_name,
        "text": alarm.text,
        "t_s": alarm.t_s,
        "count": alarm.count,
        "cleared": alarm.cleared_at is not None,
    }


def summary(db: Session) -> dict[str, Any]:
    """The alarm latch as every console shows it: how many alarms are active and the newest."""
    return {
        "active": count_active(db),
        "latest": [describe(a) for a in active(db, limit=MAX_LATEST)],
    }


def _ack_text(user: User, alarms: Sequence[Alarm], note: str) -> str:
    if len(alarms) == 1:
        a = alarms[0]
        times = f" ({a.count} times)" if a.count > 1 else ""
        what = f"alarm acknowledged by {user.username}: {a.text}{times}"
    else:
        names = ", ".join(dict.fromkeys(a.limit_name for a in alarms))
        what = f"{len(alarms)} alarms acknowledged by {user.username}: {names}"
    return what + (f" - {note}" if note else "")


def _acknowledge_rows(db: Session, alarms: Sequence[Alarm], user: User, note: str) -> None:
    now = utc_now()
    by_run: dict[str, list[Alarm]] = {}
    for a in alarms:
        a.acknowledged_at, a.acknowledged_by, a.note = now, user.username, note
        by_run.setdefault(a.run_id, []).append(a)
    for run_id, rows in by_run.items():
        db.add(
            RunEvent(
                run_id=run_id,
                t_s=None,
                kind=EVENT_ACKNOWLEDGE,
                text=_ack_text(user, rows, note),
                user=user.username,
            )
        )


def acknowledge(db: Session, alarm: Alarm, user: User, note: str) -> Alarm:
    """Acknowledge one alarm (commits). ``AlreadyAcknowledged`` when it was before."""
    if alarm.acknowledged_at is not None:
        raise AlreadyAcknowledged(
            f"alarm {alarm.id} was acknowledged by {alarm.acknowledged_by} at "
            f"{alarm.acknowledged_at.isoformat()}"
        )
    _acknowledge_rows(db, [alarm], user, note)
    detail = {
        "run_id": alarm.run_id,
        "limit_name": alarm.limit_name,
        "count": alarm.count,
        "cleared": alarm.cleared_at is not None,
        "note": note,
    }
    audit.record(db, user, ACTION_ACKNOWLEDGE, f"alarm:{alarm.id}", detail)
    db.commit()
    return alarm


def acknowledge_all(db: Session, user: User, note: str, run_id: str | None = None) -> list[Alarm]:
    """Acknowledge every active alarm (of ``run_id``, or of every run; commits). Nothing active:
    returns [] and records nothing."""
    q = _listed(run_id, True).order_by(Alarm.id).with_for_update()
    alarms = list(db.scalars(q))
    if not alarms:
        return []
    _acknowledge_rows(db, alarms, user, note)
    detail = {
        "alarms": [a.id for a in alarms],
        "runs": list(dict.fromkeys(a.run_id for a in alarms)),
        "note": note,
    }
    target = f"run:{run_id}" if run_id is not None else "alarms"
    audit.record(db, user, ACTION_ACKNOWLEDGE_ALL, target, detail)
    db.commit()
    return alarms
