"""Fixtures of the API tests, for every test file under tests/api.

``db_url``        a fresh, empty database, parametrized: ``sqlite`` (a file in tmp_path) and
                  ``postgresql`` (a database ``hils_test_<random>`` created for this pytest
                  process, emptied after every test, dropped at the end; skipped only when the
                  server is unreachable). ``HILS_TEST_POSTGRES_URL`` overrides the server URL;
                  ``HILS_TEST_REQUIRE_POSTGRES=1`` (for CI) turns that skip into a failure.
``app_settings``  ``Settings`` on that database, data under tmp_path, viser on any free port,
                  admin password ``ADMIN_PASSWORD``.
``client``        ``TestClient(create_app(app_settings))`` with the lifespan run (migrations,
                  seeding, run manager, scene). It keeps no cookie after ``login``.
``login``         ``login(client, role) -> headers``: ``{"Authorization": "Bearer ..."}`` of a
                  user with that role (viewer, engineer, operator, admin), created through the
                  admin API on first use.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.engine import make_url

from hils.app.core.settings import Settings
from hils.app.main import create_app

ADMIN_PASSWORD = "admin-test-password"
USER_PASSWORD = "user-test-password"
ROLES = ("viewer", "engineer", "operator", "admin")
PG_SERVER_URL = os.environ.get(
    "HILS_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
PG_START_HINT = (
    "start it with: pg_ctlcluster --skip-systemctl-redirect $(ls /etc/postgresql) main start"
)


def _pg_connect(url: str, dbname: str | None = None):  # type: ignore[no-untyped-def]
    import psycopg

    u = make_url(url)
    return psycopg.connect(
        host=u.host or "127.0.0.1",
        port=u.port or 5432,
        user=u.username,
        password=u.password,
        dbname=dbname or u.database,
        autocommit=True,
        connect_timeout=5,
    )


@pytest.fixture(scope="session")
def pg_database_url() -> Iterator[str]:
    """URL of a database created for this pytest process (one per xdist worker)."""
    import psycopg

    try:
        conn = _pg_connect(PG_SERVER_URL)
    except psycopg.OperationalError as first:
        try:  # the server is up but the named database may be missing
            conn = _pg_connect(PG_SERVER_URL, "postgres")
        except psycopg.OperationalError:
            reason = f"PostgreSQL unreachable at {PG_SERVER_URL} ({first}); {PG_START_HINT}"
            if os.environ.get("HILS_TEST_REQUIRE_POSTGRES") == "1":
                pytest.fail(reason)
            pytest.skip(reason)
    name = f"hils_test_{secrets.token_hex(6)}"
    conn.execute(f'CREATE DATABASE "{name}"')
    try:
        yield make_url(PG_SERVER_URL).set(database=name).render_as_string(hide_password=False)
    finally:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        conn.close()


def _empty_pg_database(url: str) -> None:
    with _pg_connect(url) as conn:
        conn.execute(
            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
            "WHERE datname = current_database() AND pid <> pg_backend_pid()"
        )
        conn.execute("DROP SCHEMA public CASCADE")
        conn.execute("CREATE SCHEMA public")


@pytest.fixture(params=["sqlite", "postgresql"])
def db_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """An empty database (no tables: the app's migrations create them)."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'hils-test.db'}"
        return
    url = request.getfixturevalue("pg_database_url")
    try:
        yield url
    finally:
        _empty_pg_database(url)


@pytest.fixture
def app_settings(tmp_path: Path, db_url: str) -> Settings:
    data = tmp_path / "data"
    return Settings(
        database_url=db_url,
        data_dir=data,
        runs_dir=data / "runs",
        admin_password=ADMIN_PASSWORD,
        viser_port=0,
        frontend_dir=tmp_path / "no-frontend",
        token_lifetime_s=3600,
        bench_can_port=None,
        # cheap argon2 for tests only (the default is 3 passes over 64 MiB, ~0.3 s a hash here)
        password_hash_time_cost=1,
        password_hash_memory_kib=1024,
    )


@pytest.fixture
def client(app_settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(app_settings)) as c:
        yield c


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def login_as(client: TestClient, username: str, password: str) -> dict[str, str]:
    r = client.post("/api/auth/login", json={"username": username, "password": password})
    assert r.status_code == 200, r.text
    client.cookies.clear()  # requests authenticate by the header only, unless a test sets a cookie
    return bearer(r.json()["access_token"])


@pytest.fixture
def login() -> Callable[[TestClient, str], dict[str, str]]:
    """``login(client, role) -> headers`` (users ``<role>-user`` made on first use)."""
    cache: dict[tuple[int, str], dict[str, str]] = {}

    def _login(client: TestClient, role: str) -> dict[str, str]:
        assert role in ROLES, role
        key = (id(client), role)
        if key not in cache:
            admin = cache.get((id(client), "admin")) or login_as(client, "admin", ADMIN_PASSWORD)
            cache[(id(client), "admin")] = admin
            if role != "admin":
                body = {"username": f"{role}-user", "password": USER_PASSWORD, "role": role}
                r = client.post("/api/users", json=body, headers=admin)
                assert r.status_code in (201, 409), r.text
                cache[key] = login_as(client, f"{role}-user", USER_PASSWORD)
        return cache[key]

    return _login
