"""POST /api/auth/login, POST /api/auth/logout, GET /api/auth/me.

Login returns the bearer token and also sets it as the HttpOnly, SameSite=Strict cookie
``hils_token`` (for the browser's WebSocket and the viser iframe, which cannot send headers).
"""

from __future__ import annotations

from datetime import timedelta

from fastapi import APIRouter, HTTPException, Response, status
from sqlalchemy import select

from .. import audit
from ..db import SessionDep
from ..deps import COOKIE_NAME, CurrentToken, CurrentUser, SettingsDep
from ..schemas.auth import LoginRequest, TokenPublic
from ..schemas.users import UserPublic
from ..security import new_token, token_sha256, verify_password
from ..tables import AuthToken, User, utc_now

router = APIRouter(prefix="/api/auth", tags=["auth"])
BAD_LOGIN = "wrong user name or password, or the account is inactive"


@router.post(
    "/login",
    response_model=TokenPublic,
    responses={401: {"description": BAD_LOGIN}},
)
def login(
    body: LoginRequest, db: SessionDep, settings: SettingsDep, response: Response
) -> TokenPublic:
    user = db.scalar(select(User).where(User.username == body.username))
    ok = verify_password(user.password_hash if user else None, body.password)
    if user is None or not ok or not user.active:
        audit.record(db, None, "auth.login_failed", f"user:{body.username}", {})
        db.commit()
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, BAD_LOGIN)
    token = new_token()
    expires_at = utc_now() + timedelta(seconds=settings.token_lifetime_s)
    db.add(AuthToken(user_id=user.id, token_sha256=token_sha256(token), expires_at=expires_at))
    audit.record(db, user, "auth.login", f"user:{user.username}", {})
    db.commit()
    response.set_cookie(
        COOKIE_NAME,
        token,
        max_age=settings.token_lifetime_s,
        httponly=True,
        samesite="strict",
        secure=settings.cookie_secure,
        path="/",
    )
    return TokenPublic(
        access_token=token, expires_at=expires_at, user=UserPublic.model_validate(user)
    )


@router.post("/logout", status_code=status.HTTP_204_NO_CONTENT)
def logout(token: CurrentToken, db: SessionDep) -> Response:
    """Revoke the token this request was made with and clear the cookie."""
    token.revoked_at = utc_now()  # the dependency's session is this request's session
    audit.record(db, token.user, "auth.logout", f"user:{token.user.username}", {})
    db.commit()
    out = Response(status_code=status.HTTP_204_NO_CONTENT)
    out.delete_cookie(COOKIE_NAME, path="/", httponly=True, samesite="strict")
    return out


@router.get("/me", response_model=UserPublic)
def me(user: CurrentUser) -> UserPublic:
    return UserPublic.model_validate(user)
