"""GET /api/audit (admin): the audit log, newest first."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from sqlalchemy import select

from ..db import SessionDep
from ..deps import AdminUser
from ..schemas.audit import AuditEntryPublic
from ..tables import AuditLog

router = APIRouter(prefix="/api/audit", tags=["audit"])
TEXT_PATTERN = r"^[A-Za-z0-9_.@:-]*$"


@router.get("", response_model=list[AuditEntryPublic])
def list_audit(
    db: SessionDep,
    _admin: AdminUser,
    action: Annotated[
        str | None, Query(max_length=64, pattern=TEXT_PATTERN, description="exact action")
    ] = None,
    username: Annotated[str | None, Query(max_length=64, pattern=TEXT_PATTERN)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[AuditEntryPublic]:
    q = select(AuditLog).order_by(AuditLog.id.desc())
    if action is not None:
        q = q.where(AuditLog.action == action)
    if username is not None:
        q = q.where(AuditLog.username == username)
    rows = db.scalars(q.limit(limit).offset(offset))
    return [AuditEntryPublic.model_validate(r) for r in rows]
