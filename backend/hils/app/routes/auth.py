"""POST /api/auth/login, POST /api/auth/logout, GET /api/auth/me.

Login returns the bearer token and also sets it as the HttpOnly, SameSite=Strict cookie
``hils_token`` (for the browser's WebSocket and the viser iframe, which cannot send headers).

Login is throttled (``hils.app.core.login_throttle``, ``app.state.login_throttle``): per account and
per client address, after ``login_free_attempts`` attempts without success each further one
locks for 1, 2, 4 ... s up to ``login_backoff_max_s``; a locked login is **429** with
``Retry-After`` before the password is looked at. The password check runs in one of the
bounded hashing slots (``hils.app.core.security``): none free within ``password_hash_wait_s`` ->
**503** with ``Retry-After``. Failures go to one aggregated audit row per account, client and
window (``audit.record_failed_login``).
"""

from __future__ import annotations

from datetime import timedelta

from fastapi import APIRouter, HTTPException, Request, Response, status

from hils.app.core import audit, auth_store, user_store
from hils.app.core.db import SessionDep
from hils.app.core.deps import COOKIE_NAME, CurrentToken, CurrentUser, SettingsDep
from hils.app.core.login_throttle import LoginThrottle, retry_after_header
from hils.app.core.security import PasswordHashingBusy, new_token, token_sha256, verify_password
from hils.app.core.tables import utc_now

from ..schemas.auth import LoginRequest, TokenPublic
from ..schemas.users import UserPublic

router = APIRouter(prefix="/api/auth", tags=["auth"])
BAD_LOGIN = "wrong user name or password, or the account is inactive"
THROTTLED = "too many login attempts for this account or from this address"
BUSY = "too many password checks at once"


def client_address(request: Request) -> str:
    """The client's address as uvicorn reports it (the proxy's, behind a reverse proxy)."""
    return request.client.host if request.client else "unknown"


@router.post(
    "/login",
    response_model=TokenPublic,
    responses={
        401: {"description": BAD_LOGIN},
        429: {"description": f"{THROTTLED}: try again after Retry-After seconds"},
        503: {"description": f"{BUSY}: try again after Retry-After seconds"},
    },
)
def login(
    body: LoginRequest,
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    response: Response,
) -> TokenPublic:
    throttle: LoginThrottle = request.app.state.login_throttle
    client = client_address(request)
    wait_s = throttle.begin(body.username, client)
    if wait_s > 0:
        retry = retry_after_header(wait_s)
        raise HTTPException(
            status.HTTP_429_TOO_MANY_REQUESTS,
            f"{THROTTLED}: try again in {retry} s",
            headers={"Retry-After": retry},
        )
    user = user_store.by_name(db, body.username)
    try:
        ok = verify_password(user.password_hash if user else None, body.password)
    except PasswordHashingBusy:
        throttle.cancel(body.username, client)  # never verified: not held against anyone
        raise
    if user is None or not ok or not user.active:
        throttle.failed(body.username, client)
        refused = throttle.take_refused(body.username, client)
        audit.record_failed_login(db, body.username, client, settings.login_audit_window_s, refused)
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, BAD_LOGIN)
    throttle.succeeded(body.username, client)
    token = new_token()
    expires_at = utc_now() + timedelta(seconds=settings.token_lifetime_s)
    auth_store.add_session(db, user, token_sha256(token), expires_at)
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
    auth_store.revoke(token)  # the dependency's session is this request's session
    audit.record(db, token.user, "auth.logout", f"user:{token.user.username}", {})
    db.commit()
    out = Response(status_code=status.HTTP_204_NO_CONTENT)
    out.delete_cookie(COOKIE_NAME, path="/", httponly=True, samesite="strict")
    return out


@router.get("/me", response_model=UserPublic)
def me(user: CurrentUser) -> UserPublic:
    return UserPublic.model_validate(user)
