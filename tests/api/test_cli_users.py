"""``hils user create / password / list`` on the console's database: the API's rules, one-line
errors, audit entries, and a first admin made before the console ever started."""

from __future__ import annotations

import pytest
from click.testing import CliRunner
from fastapi.testclient import TestClient
from sqlalchemy import select

from hils.app.core.settings import get_settings
from hils.app.core.tables import ROLES, AuditLog, User
from hils.app.main import create_app
from hils.cli import main
from hils.cli.users import ROLES as CLI_ROLES

from .conftest import ADMIN_PASSWORD, login_as


@pytest.fixture
def hils_user(monkeypatch, app_settings):
    """``hils_user(*args, input=...) -> Result`` on the database of ``app_settings``."""
    monkeypatch.setenv("HILS_DATABASE_URL", app_settings.database_url)
    monkeypatch.setenv("HILS_DATA_DIR", str(app_settings.data_dir))
    monkeypatch.setenv("HILS_PASSWORD_HASH_TIME_COST", "1")
    monkeypatch.setenv("HILS_PASSWORD_HASH_MEMORY_KIB", "1024")
    get_settings.cache_clear()

    def run(*args: str, input: str | None = None):  # type: ignore[no-untyped-def]
        return CliRunner().invoke(main, ["user", *args], input=input, catch_exceptions=False)

    yield run
    get_settings.cache_clear()


def _audit(client: TestClient, action: str) -> list[AuditLog]:
    with client.app.state.session_factory() as db:
        return list(db.scalars(select(AuditLog).where(AuditLog.action == action)))


def test_roles_are_the_tables_roles():
    assert CLI_ROLES == ROLES


def test_create_then_log_in_through_the_api(client, hils_user):
    r = hils_user("create", "alice", "--role", "engineer", input="alice-password\n")
    assert r.exit_code == 0, r.output
    assert "created user 'alice' with role engineer" in r.stdout
    headers = login_as(client, "alice", "alice-password")
    me = client.get("/api/auth/me", headers=headers).json()
    assert (me["username"], me["role"]) == ("alice", "engineer")
    entry = _audit(client, "user.create")[-1]
    assert entry.username is None and entry.target == "user:alice"
    assert entry.detail["role"] == "engineer" and entry.detail["via"] == "hils user create"
    r = hils_user("list")
    assert r.exit_code == 0 and "alice\tengineer\tactive" in r.stdout.splitlines()


@pytest.mark.parametrize(
    ("args", "stdin", "code", "message"),
    [
        (["bob", "--role", "root"], "bob-password\n", 2, "'root' is not one of 'viewer', "),
        (["bad name"], "bob-password\n", 2, "error: username: 'bad name' is not a user name"),
        (["bob"], "short\n", 2, "error: password: String should have at least 8 characters"),
        (["bob"], "", 2, "error: password: none on stdin"),
        (["admin"], "bob-password\n", 1, "error: username: user 'admin' exists"),
    ],
)
def test_create_refuses_bad_input_in_one_line(client, hils_user, args, stdin, code, message):
    r = hils_user("create", *args, input=stdin)
    assert r.exit_code == code, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr
    if "root" in message:
        assert "'operator', 'admin'" in lines[0]
    with client.app.state.session_factory() as db:
        assert db.scalar(select(User).where(User.username == "bob")) is None


def test_password_reset_ends_sessions(client, hils_user, login):
    admin = login(client, "admin")
    r = hils_user("password", "admin", input="brand-new-admin-password\n")
    assert r.exit_code == 0, r.output
    assert client.get("/api/auth/me", headers=admin).status_code == 401
    bad = {"username": "admin", "password": ADMIN_PASSWORD}
    assert client.post("/api/auth/login", json=bad).status_code == 401
    login_as(client, "admin", "brand-new-admin-password")
    assert _audit(client, "user.update")[-1].detail["via"] == "hils user password"
    r = hils_user("password", "nobody", input="whatever-password\n")
    assert r.exit_code == 1 and r.stderr.strip() == "error: name: no user 'nobody'"
    r = hils_user("password", "admin", input="short\n")
    assert r.exit_code == 2 and "error: password: " in r.stderr


def test_first_admin_before_the_console_started(app_settings, hils_user):
    r = hils_user("create", "chief", "--role", "admin", input="chief-password\n")
    assert r.exit_code == 0, r.output
    with TestClient(create_app(app_settings)) as client:  # migrations were already applied
        headers = login_as(client, "chief", "chief-password")
        names = [u["username"] for u in client.get("/api/users", headers=headers).json()]
        assert names == ["chief"]  # an admin exists: no 'admin' seeded
