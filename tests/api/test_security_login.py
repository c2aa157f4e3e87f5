"""Login rate limiting, bounded password hashing and the aggregated failed-login audit
(finding 6: "no login rate limit or lockout (3.3 tries/s, each failure an audit row)").

The throttle's clock is replaced by a fake one, so the backoff sequence is checked exactly and
without waiting; hashing runs the real argon2.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from hils.app.core import security
from hils.app.core.login_throttle import LoginThrottle, backoff_delay_s
from hils.app.core.tables import AuditLog
from hils.app.main import create_app
from hils.app.routes import auth as auth_route

from .conftest import ADMIN_PASSWORD

WRONG = "not-the-password"


class FakeClock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def _login(client: TestClient, username: str = "admin", password: str = WRONG):
    r = client.post("/api/auth/login", json={"username": username, "password": password})
    client.cookies.clear()
    return r


def _failed_rows(client: TestClient) -> list[AuditLog]:
    with client.app.state.session_factory() as db:
        q = select(AuditLog).where(AuditLog.action == "auth.login_failed").order_by(AuditLog.id)
        return list(db.scalars(q))


@pytest.fixture
def clock(client: TestClient) -> FakeClock:
    fake = FakeClock()
    client.app.state.login_throttle.clock = fake
    return fake


@pytest.fixture
def verifications(monkeypatch) -> list[str]:
    """The passwords the login route verified (so a 429 is seen to cost no hash)."""
    seen: list[str] = []
    real = auth_route.verify_password

    def counting(password_hash: str | None, password: str) -> bool:
        seen.append(password)
        return real(password_hash, password)

    monkeypatch.setattr(auth_route, "verify_password", counting)
    return seen


def test_backoff_sequence_is_5_free_then_doubling_to_the_cap():
    delays = [backoff_delay_s(n, 5, 1.0, 60.0) for n in range(1, 15)]
    assert delays == [0, 0, 0, 0, 1, 2, 4, 8, 16, 32, 60, 60, 60, 60]


def test_twenty_wrong_logins_end_in_429_with_backoff_and_one_audit_row(
    client, clock, verifications
):
    answers = [_login(client) for _ in range(20)]
    assert [r.status_code for r in answers] == [401] * 5 + [429] * 15
    assert {r.headers["retry-after"] for r in answers[5:]} == {"1"}
    assert "try again in 1 s" in answers[5].json()["detail"]
    assert len(verifications) == 5  # a throttled attempt never reaches the password hash
    rows = _failed_rows(client)
    assert len(rows) == 1  # was: one row per failure
    d = rows[0].detail
    assert (rows[0].target, d["client"], d["count"], d["refused"]) == (
        "user:admin",
        "testclient",
        5,
        0,
    )
    assert datetime.fromisoformat(d["first_at"]) <= datetime.fromisoformat(d["last_at"])

    # each failure past the free ones doubles the lock, up to the 60 s cap
    for wait_s in (1, 2, 4, 8, 16, 32, 60, 60):
        r = _login(client)
        assert (r.status_code, r.headers.get("retry-after")) == (429, str(wait_s))
        clock.t += wait_s - 0.01
        assert _login(client).status_code == 429  # not a moment early
        clock.t += 0.01
        assert _login(client).status_code == 401
    # the right password is refused too while locked: the lock tells nothing
    assert _login(client, password=ADMIN_PASSWORD).status_code == 429
    rows = _failed_rows(client)
    assert len(rows) == 1 and rows[0].detail["count"] == 13
    assert rows[0].detail["refused"] == 15 + 2 * 8  # the 429s, counted in the row, not as rows

    clock.t += 60
    assert _login(client, password=ADMIN_PASSWORD).status_code == 200
    assert [_login(client).status_code for _ in range(5)] == [401] * 5  # reset on success
    assert len(verifications) == 13 + 1 + 5


def test_the_limit_is_per_client_across_accounts_and_per_account_across_clients(client, clock):
    app = client.app
    for i in range(5):  # one client sprays five accounts
        assert _login(client, f"nobody{i}").status_code == 401
    assert _login(client, "nobody5").status_code == 429  # that client is locked
    other = TestClient(app, client=("10.0.0.2", 40000))  # the app is already started
    assert _login(other, "nobody5").status_code == 401  # another client, another account
    for _ in range(4):
        assert _login(other, "admin").status_code == 401
    third = TestClient(app, client=("10.0.0.3", 40000))
    # admin has 4 attempts from 10.0.0.2, a fifth from 10.0.0.3 is still free, the sixth not
    assert _login(third, "admin").status_code == 401
    assert _login(third, "admin", ADMIN_PASSWORD).status_code == 429  # locked for everyone
    clock.t += 1
    assert _login(third, "admin", ADMIN_PASSWORD).status_code == 200
    rows = _failed_rows(client)
    per_pair = {(r.target, r.detail["client"]): r.detail["count"] for r in rows}
    assert per_pair == {
        **{(f"user:nobody{i}", "testclient"): 1 for i in range(5)},
        ("user:nobody5", "10.0.0.2"): 1,
        ("user:admin", "10.0.0.2"): 4,
        ("user:admin", "10.0.0.3"): 1,
    }


def test_the_throttle_forgets_idle_keys_and_bounds_its_memory():
    clock = FakeClock()
    t = LoginThrottle(forget_after_s=900, max_entries=100, clock=clock)
    for _ in range(4):
        assert t.begin("a", "c") == 0
    clock.t += 901
    assert t.attempts("a", "c") == (4, 4)
    assert t.begin("a", "c") == 0 and t.attempts("a", "c") == (1, 1)  # forgotten, then counted
    for i in range(1000):
        t.begin(f"user{i}", f"10.0.{i // 256}.{i % 256}")
    assert len(t._entries) <= 100


class CountingHasher:
    """The real argon2 hasher, counting how many computations run at once."""

    def __init__(self, real: Any) -> None:
        self.real = real
        self.lock = threading.Lock()
        self.now = self.most = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.real, name)

    def verify(self, *args: Any) -> Any:
        with self.lock:
            self.now += 1
            self.most = max(self.most, self.now)
        try:
            return self.real.verify(*args)
        finally:
            with self.lock:
                self.now -= 1


@pytest.fixture
def hashing_app(app_settings, monkeypatch):
    """The real argon2id at 2 passes over 32 MiB (~0.1 s a hash here), 2 slots."""

    def make(wait_s: float) -> TestClient:
        settings = app_settings.model_copy(
            update={
                "password_hash_time_cost": 2,
                "password_hash_memory_kib": 32 * 1024,
                "password_hash_concurrency": 2,
                "password_hash_wait_s": wait_s,
                "login_free_attempts": 1000,  # this test is about hashing, not the throttle
            }
        )
        return TestClient(create_app(settings))

    return make


def _flood(client: TestClient, n: int) -> list[Any]:
    with ThreadPoolExecutor(n) as pool:
        return list(pool.map(lambda i: _login(client, f"flood{i}"), range(n)))


@pytest.mark.parametrize("db_url", ["sqlite"], indirect=True)
def test_concurrent_password_hashing_is_bounded(hashing_app, monkeypatch):
    with hashing_app(wait_s=30.0) as client:
        counting = CountingHasher(security._hasher)
        monkeypatch.setattr(security, "_hasher", counting)
        answers = _flood(client, 8)
    assert [r.status_code for r in answers] == [401] * 8  # all served, two at a time
    assert counting.most == 2


@pytest.mark.parametrize("db_url", ["sqlite"], indirect=True)
def test_a_login_finding_no_hashing_slot_gets_503_and_is_not_counted(hashing_app, monkeypatch):
    with hashing_app(wait_s=0.0) as client:
        counting = CountingHasher(security._hasher)
        monkeypatch.setattr(security, "_hasher", counting)
        answers = _flood(client, 8)
        throttle = client.app.state.login_throttle
        counted = throttle.attempts("x", "testclient")[1]
    codes = [r.status_code for r in answers]
    busy = [r for r in answers if r.status_code == 503]
    assert set(codes) == {401, 503} and counting.most <= 2, codes
    assert all(r.headers["retry-after"] == "1" for r in busy)
    assert "password checks" in busy[0].json()["detail"]
    assert counted == codes.count(401)  # a 503 was never verified: not held against anyone
