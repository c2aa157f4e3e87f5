"""The audit log: who did what, when. Every state-changing route calls ``record``.

    audit.record(db, user, "campaign.create", f"campaign:{row.id}", {"name": row.name})
    db.commit()

``record`` only adds the row to the session, so the change and its audit entry are committed
(or rolled back) together. ``user`` is a ``User``, a user name, or None (the system).
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy.orm import Session

from .tables import TEXT_LENGTH, AuditLog, User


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
