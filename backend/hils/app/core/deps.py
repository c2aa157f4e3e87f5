"""Request dependencies (``Annotated``): settings, database session, current user, roles.

A token comes from ``Authorization: Bearer <token>`` or, for the browser's WebSocket and the
viser iframe (which cannot send headers), the HttpOnly cookie ``hils_token``. No token, an
unknown, expired or revoked token, or an inactive user: 401. A role below the route's: 403.
Roles: viewer < engineer < operator < admin.

    @router.post("/things")
    def create(db: SessionDep, user: EngineerUser) -> ...

    @router.websocket("/api/live")
    async def live(ws: WebSocket):
        with ws.app.state.session_factory() as db:
            user = user_from_token(db, token_from_websocket(ws))
"""

from __future__ import annotations

from collections.abc import Callable
from datetime import UTC, datetime
from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request, WebSocket, status
from sqlalchemy.orm import Session

from hils.app.core import auth_store
from hils.app.core.db import SessionDep
from hils.app.core.errors import FieldError
from hils.app.core.security import token_sha256
from hils.app.core.settings import Settings
from hils.app.core.tables import ROLES, AuthToken, User

COOKIE_NAME = "hils_token"
ROLE_RANK = {r: i for i, r in enumerate(ROLES)}
MAX_TOKEN_LENGTH = 256
MAX_ID = 2**31 - 1  # integer primary keys (PostgreSQL INTEGER)

IdPath = Annotated[int, Path(ge=1, le=MAX_ID, description="row id")]


def query_time_utc(name: str, value: datetime | None) -> datetime | None:
    """A time query parameter (``since``, ``until``) in UTC; 422 naming ``name`` if it has no
    zone or lies beyond what UTC can hold (year 1 at +01:00, year 9999 at -05:00)."""
    if value is None:
        return None
    if value.utcoffset() is None:
        raise FieldError(
            name, "give the time with its zone, e.g. 2026-12-17T15:00:00Z", loc=["query", name]
        )
    try:
        return value.astimezone(UTC)
    except OverflowError:
        raise FieldError(name, "out of range once in UTC", loc=["query", name]) from None


def get_app_settings(request: Request) -> Settings:
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_app_settings)]


def role_at_least(role: str, minimum: str) -> bool:
    return ROLE_RANK.get(role, -1) >= ROLE_RANK[minimum]


def _valid_token(db: Session, token: str | None) -> AuthToken | None:
    if not token or len(token) > MAX_TOKEN_LENGTH:
        return None
    row = auth_store.by_token_sha256(db, token_sha256(token))
    if row is None or row.revoked_at is not None or row.expires_at <= datetime.now(UTC):
        return None
    if not row.user.active:
        return None
    return row


def user_from_token(db: Session, token: str | None) -> User | None:
    """The active user a valid (unexpired, unrevoked) token belongs to, else None."""
    row = _valid_token(db, token)
    return row.user if row is not None else None


def token_from_headers(authorization: str | None, cookie: str | None) -> str | None:
    if authorization:
        scheme, _, value = authorization.partition(" ")
        if scheme.lower() == "bearer" and value.strip():
            return value.strip()
    return cookie or None


def token_from_request(request: Request) -> str | None:
    return token_from_headers(
        request.headers.get("authorization"), request.cookies.get(COOKIE_NAME)
    )


def token_from_websocket(ws: WebSocket) -> str | None:
    """Header, cookie, or a ``?token=`` query parameter (for clients that can set neither)."""
    return token_from_headers(
        ws.headers.get("authorization"), ws.cookies.get(COOKIE_NAME)
    ) or ws.query_params.get("token")


def current_token(request: Request, db: SessionDep) -> AuthToken:
    row = _valid_token(db, token_from_request(request))
    if row is None:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "not logged in (missing, expired or revoked token)",
            headers={"WWW-Authenticate": "Bearer"},
        )
    return row


CurrentToken = Annotated[AuthToken, Depends(current_token)]


def current_user(token: CurrentToken) -> User:
    return token.user


CurrentUser = Annotated[User, Depends(current_user)]


def require_role(minimum: str) -> Callable[[User], User]:
    """A dependency giving the current user if their role is at least ``minimum``, else 403."""
    if minimum not in ROLE_RANK:
        raise ValueError(f"unknown role {minimum!r} (roles: {', '.join(ROLES)})")

    def dependency(user: CurrentUser) -> User:
        if not role_at_least(user.role, minimum):
            raise HTTPException(
                status.HTTP_403_FORBIDDEN, f"needs role {minimum} or above (you are {user.role})"
            )
        return user

    dependency.__name__ = f"require_{minimum}"
    return dependency


ViewerUser = Annotated[User, Depends(require_role("viewer"))]
EngineerUser = Annotated[User, Depends(require_role("engineer"))]
OperatorUser = Annotated[User, Depends(require_role("operator"))]
AdminUser = Annotated[User, Depends(require_role("admin"))]
