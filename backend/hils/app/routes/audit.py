"""GET /api/audit (admin): the audit log, newest first, filtered; GET /api/audit/actions.

Filters (all optional, combined with AND):

==================  ==============================================================
``username``        exact user who acted (``user.create`` by ``admin``: ``admin``)
``action``          exact action, e.g. ``user.update``
``action_prefix``   actions starting with it, e.g. ``user.`` (every user change)
``target``          exact target, e.g. ``user:alice`` (everything done *to* alice)
``since``           entries at or after this ISO 8601 time (with a zone: ``Z``, ``+01:00``)
``until``           entries before this time (so ``since``..``until`` never overlap)
==================  ==============================================================

Paging: ``limit`` (1..1000, default 100) and ``offset``. A time without a zone or out of
range in UTC, or ``until`` not after ``since``, is a 422 naming that query field.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Query
from sqlalchemy import select

from hils.app.core.db import SessionDep
from hils.app.core.deps import AdminUser, query_time_utc
from hils.app.core.errors import FieldError
from hils.app.core.tables import AuditLog

from ..schemas.audit import AuditEntryPublic

router = APIRouter(prefix="/api/audit", tags=["audit"])
TEXT_PATTERN = r"^[A-Za-z0-9_.@:-]*$"


@router.get("", response_model=list[AuditEntryPublic])
def list_audit(
    db: SessionDep,
    _admin: AdminUser,
    action: Annotated[
        str | None, Query(max_length=64, pattern=TEXT_PATTERN, description="exact action")
    ] = None,
    username: Annotated[
        str | None, Query(max_length=64, pattern=TEXT_PATTERN, description="exact user")
    ] = None,
    action_prefix: Annotated[
        str | None,
        Query(max_length=64, pattern=TEXT_PATTERN, description="action starts with, e.g. user."),
    ] = None,
    target: Annotated[
        str | None,
        Query(max_length=200, pattern=TEXT_PATTERN, description="exact target, e.g. user:alice"),
    ] = None,
    since: Annotated[
        datetime | None, Query(description="at or after (ISO 8601 with a time zone)")
    ] = None,
    until: Annotated[
        datetime | None, Query(description="before (ISO 8601 with a time zone)")
    ] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[AuditEntryPublic]:
    since, until = query_time_utc("since", since), query_time_utc("until", until)
    if since is not None and until is not None and until <= since:
        raise FieldError("until", "must be after since", loc=["query", "until"])
    q = select(AuditLog).order_by(AuditLog.id.desc())
    if action is not None:
        q = q.where(AuditLog.action == action)
    if action_prefix:
        escaped = action_prefix.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
        q = q.where(AuditLog.action.like(f"{escaped}%", escape="\\"))
    if username is not None:
        q = q.where(AuditLog.username == username)
    if target is not None:
        q = q.where(AuditLog.target == target)
    if since is not None:
        q = q.where(AuditLog.at >= since)
    if until is not None:
        q = q.where(AuditLog.at < until)
    rows = db.scalars(q.limit(limit).offset(offset))
    return [AuditEntryPublic.model_validate(r) for r in rows]


@router.get("/actions", response_model=list[str])
def list_audit_actions(db: SessionDep, _admin: AdminUser) -> list[str]:
    """The distinct actions the log holds, sorted (for a filter's choices)."""
    return list(db.scalars(select(AuditLog.action).distinct().order_by(AuditLog.action)))
