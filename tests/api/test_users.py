"""User administration: create, list, update, deactivate, and the last-admin guard."""

from __future__ import annotations

from sqlalchemy import select

from hils.app.core.tables import AuditLog, User

from .conftest import ADMIN_PASSWORD, login_as


def _audit(client, action: str) -> list[AuditLog]:
    with client.app.state.session_factory() as db:
        return list(db.scalars(select(AuditLog).where(AuditLog.action == action)))


def _create(client, admin, username="alice", role="engineer", password="alice-password"):
    body = {"username": username, "password": password, "role": role}
    return client.post("/api/users", json=body, headers=admin)


def test_create_list_get(client, login):
    admin = login(client, "admin")
    r = _create(client, admin)
    assert r.status_code == 201, r.text
    user = r.json()
    assert user["username"] == "alice" and user["role"] == "engineer" and user["active"]
    assert "password" not in user and "password_hash" not in user
    names = [u["username"] for u in client.get("/api/users", headers=admin).json()]
    assert names == ["admin", "alice"]
    assert client.get(f"/api/users/{user['id']}", headers=admin).json() == user
    assert client.get("/api/users/999", headers=admin).status_code == 404
    entry = _audit(client, "user.create")[0]
    assert (entry.username, entry.target, entry.detail) == (
        "admin",
        "user:alice",
        {"role": "engineer"},
    )
    with client.app.state.session_factory() as db:
        stored = db.scalar(select(User).where(User.username == "alice"))
        assert stored.password_hash.startswith("$argon2id$")
    login_as(client, "alice", "alice-password")


def test_create_errors(client, login):
    admin = login(client, "admin")
    assert _create(client, admin).status_code == 201
    r = _create(client, admin)
    assert r.status_code == 409 and r.json()["detail"][0]["field"] == "username"
    r = _create(client, admin, username="bob", password="short")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "password"
    r = _create(client, admin, username="bob", role="root")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "role"
    r = _create(client, admin, username="bad name")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "username"


def test_update_role_password_and_active(client, login):
    admin = login(client, "admin")
    uid = _create(client, admin).json()["id"]
    alice = login_as(client, "alice", "alice-password")
    r = client.patch(f"/api/users/{uid}", json={"role": "operator"}, headers=admin)
    assert r.status_code == 200 and r.json()["role"] == "operator"
    assert client.get("/api/auth/me", headers=alice).json()["role"] == "operator"
    # a new password ends the user's sessions
    r = client.patch(f"/api/users/{uid}", json={"password": "new-alice-password"}, headers=admin)
    assert r.status_code == 200
    assert client.get("/api/auth/me", headers=alice).status_code == 401
    alice = login_as(client, "alice", "new-alice-password")
    r = client.patch(f"/api/users/{uid}", json={"active": False}, headers=admin)
    assert r.status_code == 200 and not r.json()["active"]
    assert client.get("/api/auth/me", headers=alice).status_code == 401
    bad = {"username": "alice", "password": "new-alice-password"}
    assert client.post("/api/auth/login", json=bad).status_code == 401
    changes = [e.detail for e in _audit(client, "user.update")]
    assert changes == [
        {"role": ["engineer", "operator"]},
        {"password": "changed"},
        {"active": False},
    ]
    r = client.patch(f"/api/users/{uid}", json={"role": "king"}, headers=admin)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "role"
    assert client.patch("/api/users/999", json={}, headers=admin).status_code == 404


def test_delete_deactivates(client, login):
    admin = login(client, "admin")
    uid = _create(client, admin).json()["id"]
    alice = login_as(client, "alice", "alice-password")
    r = client.delete(f"/api/users/{uid}", headers=admin)
    assert r.status_code == 200 and r.json()["active"] is False
    assert client.get("/api/auth/me", headers=alice).status_code == 401
    assert len(_audit(client, "user.deactivate")) == 1
    with client.app.state.session_factory() as db:  # still there, for the audit trail
        assert db.scalar(select(User).where(User.username == "alice")) is not None


def test_the_last_active_admin_stays(client, login):
    admin = login(client, "admin")
    admin_id = client.get("/api/auth/me", headers=admin).json()["id"]
    r = client.patch(f"/api/users/{admin_id}", json={"role": "viewer"}, headers=admin)
    assert r.status_code == 409 and r.json()["detail"][0]["field"] == "role"
    r = client.patch(f"/api/users/{admin_id}", json={"active": False}, headers=admin)
    assert r.status_code == 409 and r.json()["detail"][0]["field"] == "active"
    assert client.delete(f"/api/users/{admin_id}", headers=admin).status_code == 409
    # with a second admin, the first may step down
    _create(client, admin, username="root2", role="admin")
    r = client.patch(f"/api/users/{admin_id}", json={"role": "viewer"}, headers=admin)
    assert r.status_code == 200
    assert client.get("/api/users", headers=admin).status_code == 403
    login_as(client, "root2", "alice-password")
    assert (
        client.post(
            "/api/auth/login", json={"username": "admin", "password": ADMIN_PASSWORD}
        ).status_code
        == 200
    )
