"""The audit log: who did what, when. Every state-changing route calls ``record``.

    audit.record(db, user, "campaign.create", f"campaign:{row.id}", {"name": row.name})
    db.commit()

``record`` only adds the row to the session, so the change and its audit entry are committed
(or rolled back) together. ``user`` is a ``User``, a user name, or None (the system).

Failed logins are aggregated, not one row each (a password-guessing run would otherwise fill
the table): ``record_failed_login(db, username, client, window_s)`` keeps one
``auth.login_failed`` row per (account as typed, client address) and window, target
``user:<name>``, detail::

    {"client": "127.0.0.1", "count": 7, "first_at": "<ISO 8601>", "last_at": "<ISO 8601>",
     "refused": 12, "window_s": 900.0}

``count`` failed verifications, ``refused`` attempts answered 429 by the login throttle in
between (never written one by one), the row's ``at`` is the first failure. A failure more
than ``window_s`` after the row's first one opens a new row. It commits by itself, under a
process-wide lock, so concurrent failures never lose a count (one uvicorn worker).
"""

from __future__ import annotations

import math
import threading
from datetime import timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from hils.app.core.tables import TEXT_LENGTH, AuditLog, User, utc_now

LOGIN_FAILED = "auth.login_failed"
_failed_login_lock = threading.Lock()
MAX_ROWS_SCANNED = 100  # rows of one account inside one window (one per client address)


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if x is None or isinstance(x, bool | int | float | str):
        return x
    return str(x)


def record(
    db: Session,
    user: User | str | None,
    action: str,
    target: str = "",
    detail: dict[str, Any] | None = None,
) -> AuditLog:
    """Add one audit entry to ``db`` (committed with the caller's transaction)."""
    username = user.username if isinstance(user, User) else user
    row = AuditLog(
        username=username,
        action=action,
        target=target[:TEXT_LENGTH],
        detail=_json_safe(detail or {}),
    )
    db.add(row)
    return row


def record_failed_login(
    db: Session, username: str, client: str, window_s: float, refused: int = 0
) -> AuditLog:
    """Count one failed login of ``username`` from ``client`` in its window's row (and commit)."""
    target = f"user:{username}"[:TEXT_LENGTH]
    with _failed_login_lock:
        now = utc_now()
        rows = db.scalars(
            select(AuditLog)
            .where(
                AuditLog.action == LOGIN_FAILED,
                AuditLog.target == target,
                AuditLog.at >= now - timedelta(seconds=window_s),
            )
            .order_by(AuditLog.id.desc())
            .limit(MAX_ROWS_SCANNED)
        )
        row = next((r for r in rows if (r.detail or {}).get("client") == client), None)
        if row is None:
            row = record(db, None, LOGIN_FAILED, target, {"client": client, "count": 0})
            row.at = now
            detail: dict[str, Any] = {"first_at": now.isoformat(), "refused": 0}
        else:
            detail = dict(row.detail)
        detail.update(
            client=client,
            count=int(detail.get("count", 0)) + 1,
            last_at=now.isoformat(),
            refused=int(detail.get("refused", 0)) + refused,
            window_s=float(window_s),
        )
        row.detail = detail  # a new dict: the JSON column sees the change
        db.commit()
        return row
