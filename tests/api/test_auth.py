"""Login, tokens (expiry, revocation, cookie), logout and me."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import select, update

from hils.app.core.deps import COOKIE_NAME
from hils.app.core.security import token_sha256
from hils.app.core.tables import AuditLog, AuthToken, utc_now

from .conftest import ADMIN_PASSWORD, bearer, login_as


def _audit_actions(client) -> list[str]:
    with client.app.state.session_factory() as db:
        return list(db.scalars(select(AuditLog.action).order_by(AuditLog.id)))


def test_login_returns_bearer_token_and_cookie(client):
    r = client.post("/api/auth/login", json={"username": "admin", "password": ADMIN_PASSWORD})
    assert r.status_code == 200
    body = r.json()
    assert body["token_type"] == "bearer"
    assert body["user"] == {**body["user"], "username": "admin", "role": "admin", "active": True}
    assert "password_hash" not in body["user"]
    cookie = r.headers["set-cookie"]
    assert f"{COOKIE_NAME}={body['access_token']}" in cookie
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie.replace("Strict", "strict")
    # only the hash of the token is stored
    with client.app.state.session_factory() as db:
        row = db.scalar(select(AuthToken))
        assert row.token_sha256 == token_sha256(body["access_token"])
        assert body["access_token"] not in row.token_sha256
    assert "auth.login" in _audit_actions(client)


def test_cookie_authenticates_like_the_header(client):
    r = client.post("/api/auth/login", json={"username": "admin", "password": ADMIN_PASSWORD})
    assert client.get("/api/auth/me").json()["username"] == "admin"  # cookie kept by the client
    client.cookies.clear()
    assert client.get("/api/auth/me").status_code == 401
    client.cookies.set(COOKIE_NAME, r.json()["access_token"])
    assert client.get("/api/auth/me").status_code == 200
    client.cookies.clear()


def test_bad_logins_are_401_and_audited(client, login):
    login(client, "viewer")
    for body in (
        {"username": "admin", "password": "wrong-password"},
        {"username": "nobody", "password": ADMIN_PASSWORD},
    ):
        r = client.post("/api/auth/login", json=body)
        assert r.status_code == 401, r.text
        assert "password" not in r.text or "wrong user name or password" in r.text
    assert _audit_actions(client).count("auth.login_failed") == 2


def test_login_body_errors_name_the_field(client):
    r = client.post("/api/auth/login", json={"username": "admin"})
    assert r.status_code == 422
    assert [d["field"] for d in r.json()["detail"]] == ["password"]
    r = client.post("/api/auth/login", json={"username": "a b\x00", "password": "x"})
    assert r.status_code == 422
    assert r.json()["detail"][0]["field"] == "username"
    assert "input" not in r.json()["detail"][0]  # passwords are never echoed back


def test_missing_or_bad_token_is_401(client):
    assert client.get("/api/auth/me").status_code == 401
    assert client.get("/api/auth/me", headers=bearer("not-a-token")).status_code == 401
    assert client.get("/api/auth/me", headers={"Authorization": "Basic abc"}).status_code == 401
    r = client.get("/api/auth/me", headers=bearer("x" * 5000))
    assert r.status_code == 401
    assert r.headers["www-authenticate"] == "Bearer"


def test_expired_token_is_refused(client):
    headers = login_as(client, "admin", ADMIN_PASSWORD)
    assert client.get("/api/auth/me", headers=headers).status_code == 200
    with client.app.state.session_factory() as db:
        db.execute(update(AuthToken).values(expires_at=utc_now() - timedelta(seconds=1)))
        db.commit()
    assert client.get("/api/auth/me", headers=headers).status_code == 401


def test_token_lifetime_follows_the_setting(client):
    r = client.post("/api/auth/login", json={"username": "admin", "password": ADMIN_PASSWORD})
    with client.app.state.session_factory() as db:
        row = db.scalar(select(AuthToken))
        lifetime = (row.expires_at - row.created_at).total_seconds()
    assert abs(lifetime - client.app.state.settings.token_lifetime_s) < 5
    assert r.json()["expires_at"].startswith(row.expires_at.strftime("%Y-%m-%dT%H:%M"))


def test_logout_revokes_only_that_token(client):
    first = login_as(client, "admin", ADMIN_PASSWORD)
    second = login_as(client, "admin", ADMIN_PASSWORD)
    r = client.post("/api/auth/logout", headers=first)
    assert r.status_code == 204
    assert COOKIE_NAME in r.headers.get("set-cookie", "")  # cleared
    assert client.get("/api/auth/me", headers=first).status_code == 401
    assert client.post("/api/auth/logout", headers=first).status_code == 401
    assert client.get("/api/auth/me", headers=second).status_code == 200
    assert "auth.logout" in _audit_actions(client)


def test_me_shows_the_role(client, login):
    for role in ("viewer", "engineer", "operator", "admin"):
        me = client.get("/api/auth/me", headers=login(client, role)).json()
        assert me["role"] == role
