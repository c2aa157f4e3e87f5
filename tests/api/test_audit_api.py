"""GET /api/audit's filters (user, action, action prefix, target, time range) and paging, their
422s naming the query field, GET /api/audit/actions, and the users' ``last_login_at``."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from sqlalchemy import update

from hils.app.core.tables import AuditLog

from .conftest import login_as


def _audit(client, headers, **params):
    r = client.get("/api/audit", params=params, headers=headers)
    assert r.status_code == 200, r.text
    return r.json()


def _setup(client, admin):
    """alice is created, promoted, given a new password; bob is created and deactivated."""
    body = {"username": "alice", "password": "alice-password", "role": "viewer"}
    alice = client.post("/api/users", json=body, headers=admin).json()["id"]
    client.patch(f"/api/users/{alice}", json={"role": "engineer"}, headers=admin)
    client.patch(f"/api/users/{alice}", json={"password": "alice-password-2"}, headers=admin)
    body = {"username": "bob", "password": "bob-password", "role": "operator"}
    bob = client.post("/api/users", json=body, headers=admin).json()["id"]
    client.delete(f"/api/users/{bob}", headers=admin)
    login_as(client, "alice", "alice-password-2")


def test_filters_combine(client, login):
    admin = login(client, "admin")
    _setup(client, admin)
    everything = _audit(client, admin, limit=1000)
    assert [e["id"] for e in everything] == sorted((e["id"] for e in everything), reverse=True)
    by_admin = _audit(client, admin, username="admin", action_prefix="user.")
    assert [(e["action"], e["target"]) for e in by_admin] == [
        ("user.deactivate", "user:bob"),
        ("user.create", "user:bob"),
        ("user.update", "user:alice"),
        ("user.update", "user:alice"),
        ("user.create", "user:alice"),
    ]
    to_alice = _audit(client, admin, target="user:alice")
    assert [e["action"] for e in to_alice] == [
        "auth.login",
        "user.update",
        "user.update",
        "user.create",
    ]
    assert [e["username"] for e in _audit(client, admin, username="alice")] == ["alice"]
    assert len(_audit(client, admin, action="user.update", target="user:alice")) == 2
    # "_" is a literal character in the prefix, not a LIKE wildcard
    assert _audit(client, admin, action_prefix="user_") == []
    assert _audit(client, admin, action_prefix="auth.login_failed") == []


def test_time_range_and_paging(client, login):
    admin = login(client, "admin")
    _setup(client, admin)
    now = datetime.now(UTC)
    day_ago = now - timedelta(days=1)
    with client.app.state.session_factory() as db:  # bob's entries happened yesterday
        db.execute(update(AuditLog).where(AuditLog.target == "user:bob").values(at=day_ago))
        db.commit()
    hour = timedelta(hours=1)
    old = _audit(client, admin, since=(day_ago - hour).isoformat(), until=(now - hour).isoformat())
    assert {e["target"] for e in old} == {"user:bob"} and len(old) == 2
    recent = _audit(client, admin, since=(now - hour).isoformat(), action_prefix="user.")
    assert {e["target"] for e in recent} == {"user:admin", "user:alice"}  # admin: seeded
    # until is exclusive: an entry exactly at `until` falls in the next range
    at = old[0]["at"]
    assert old[0]["id"] not in [e["id"] for e in _audit(client, admin, until=at)]
    assert old[0]["id"] in [e["id"] for e in _audit(client, admin, since=at)]
    # paging: disjoint pages in order
    page1 = _audit(client, admin, limit=3, offset=0)
    page2 = _audit(client, admin, limit=3, offset=3)
    all6 = _audit(client, admin, limit=6)
    assert [e["id"] for e in page1 + page2] == [e["id"] for e in all6]


def _field_error(client, headers, **params):
    r = client.get("/api/audit", params=params, headers=headers)
    assert r.status_code == 422, r.text
    item = r.json()["detail"][0]
    return item["field"], item["loc"], item["msg"]


def test_bad_filters_name_the_field(client, login):
    admin = login(client, "admin")
    field, loc, msg = _field_error(client, admin, since="2026-12-17T15:00:00")
    assert (field, loc) == ("since", ["query", "since"]) and "zone" in msg
    assert _field_error(client, admin, until="yesterday")[0] == "until"
    field, _, msg = _field_error(client, admin, since="0001-01-01T00:00:00+01:00")
    assert field == "since" and "out of range" in msg
    assert _field_error(client, admin, until="9999-12-31T23:59:59-05:00")[0] == "until"
    field, _, msg = _field_error(
        client, admin, since="2026-12-17T15:00:00Z", until="2026-12-17T14:00:00Z"
    )
    assert field == "until" and msg == "must be after since"
    assert _field_error(client, admin, action_prefix="user.%")[0] == "action_prefix"
    assert _field_error(client, admin, target="user:a b")[0] == "target"
    assert _field_error(client, admin, username="x" * 65)[0] == "username"
    assert _field_error(client, admin, limit=0)[0] == "limit"
    assert _field_error(client, admin, offset=-1)[0] == "offset"


def test_actions_lists_each_action_once(client, login):
    admin = login(client, "admin")
    _setup(client, admin)
    r = client.get("/api/audit/actions", headers=admin)
    assert r.status_code == 200
    actions = r.json()
    assert actions == sorted(set(actions))
    assert {"auth.login", "user.create", "user.update", "user.deactivate"} <= set(actions)


def test_users_show_their_last_login(client, login):
    admin = login(client, "admin")
    body = {"username": "carol", "password": "carol-password", "role": "viewer"}
    created = client.post("/api/users", json=body, headers=admin).json()
    assert created["last_login_at"] is None
    before = datetime.now(UTC)
    login_as(client, "carol", "carol-password")
    carol = client.get(f"/api/users/{created['id']}", headers=admin).json()
    last = datetime.fromisoformat(carol["last_login_at"])
    assert before - timedelta(seconds=1) <= last <= datetime.now(UTC)
    listed = {u["username"]: u for u in client.get("/api/users", headers=admin).json()}
    assert listed["carol"]["last_login_at"] == carol["last_login_at"]
    assert listed["admin"]["last_login_at"] is not None
    # deactivation revokes the sessions but keeps when the user last logged in
    gone = client.delete(f"/api/users/{created['id']}", headers=admin).json()
    assert gone["last_login_at"] == carol["last_login_at"]
