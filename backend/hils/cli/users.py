"""``hils user``: console accounts from the shell, on the database ``hils serve`` uses (HILS_*).

    hils user create alice --role engineer     # prompts for the password twice
    echo "$PASSWORD" | hils user create ci --role viewer   # not a terminal: one line of stdin
    hils user password admin                   # a new password; that user's sessions end
    hils user list

The rules are the REST API's (``hils.app.core.accounts``, ``hils.app.schemas.users``): user name of
letters, digits, ``_ . @ -`` (1-64), a role among viewer, engineer, operator, admin, a password
of 8-1024 characters. A bad value is one line ``error: <field>: <reason>`` and exit code 2; a
taken name or an unknown user exit code 1. Each change is in the audit log with no console user
(``username`` null) and ``detail.via`` = the command, ``detail.unix_user`` = who ran it.
The database is migrated to the newest schema first (as ``hils serve`` does at start), so the
first admin may be made this way before the console ever ran (then no ``admin`` is seeded).
"""

from __future__ import annotations

import getpass
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, NoReturn

import click

# the order of rights; equal to hils.app.core.tables.ROLES (a test checks), not imported from there
# so that `hils --help` does not load SQLAlchemy
ROLES = ("viewer", "engineer", "operator", "admin")
USERNAME_RULE = "letters, digits, '_', '.', '@', '-'; 1-64 characters"


def _fail(message: str, code: int) -> NoReturn:
    click.echo(f"error: {message}", err=True)
    raise SystemExit(code)


def _read_password() -> str:
    """Prompted twice (hidden) on a terminal; otherwise the first line of stdin."""
    if sys.stdin.isatty():
        return str(click.prompt("Password", hide_input=True, confirmation_prompt=True))
    line = sys.stdin.readline()
    if not line:
        _fail("password: none on stdin (give it as one line, or run on a terminal)", 2)
    return line.rstrip("\r\n")


def _validation_line(exc: Any) -> str:
    """The first error of a pydantic ``ValidationError`` as ``field: reason``."""
    err = exc.errors()[0]
    field = ".".join(str(p) for p in err["loc"]) or "input"
    reason = str(err["msg"])
    if field == "username" and err["type"] == "string_pattern_mismatch":
        reason = f"{err['input']!r} is not a user name ({USERNAME_RULE})"
    return f"{field}: {reason}"


@contextmanager
def _database() -> Iterator[Any]:
    """A session on the migrated database of ``HILS_DATABASE_URL`` / ``HILS_DATA_DIR``, with the
    settings' password hashing cost; the engine is disposed of afterwards."""
    from hils.app.core.db import create_db_engine, make_session_factory, run_migrations
    from hils.app.core.security import configure_password_hashing
    from hils.app.core.settings import get_settings

    settings = get_settings()
    configure_password_hashing(settings.password_hash_time_cost, settings.password_hash_memory_kib)
    engine = create_db_engine(settings.database_url)
    try:
        run_migrations(settings.database_url, engine)
        with make_session_factory(engine)() as db:
            yield db
    finally:
        engine.dispose()


def _who(command: str) -> dict[str, str]:
    try:
        unix_user = getpass.getuser()
    except (KeyError, OSError):  # no name for this uid (e.g. a container)
        unix_user = "unknown"
    return {"via": command, "unix_user": unix_user}


@click.group("user")
def user() -> None:
    """Console accounts: create one, set a password, list them (the database of hils serve)."""


@user.command("create")
@click.argument("name")
@click.option(
    "--role",
    type=click.Choice(ROLES),
    default="viewer",
    show_default=True,
    help="viewer < engineer < operator < admin",
)
def create(name: str, role: str) -> None:
    """Create the user NAME; the password is prompted for, or read as one line of stdin."""
    from pydantic import ValidationError

    from hils.app.core.accounts import create_user
    from hils.app.core.errors import FieldError

    from ..app.schemas.users import UserCreate

    try:  # the name and role first: no password typed for nothing
        UserCreate.model_validate({"username": name, "role": role, "password": "x" * 8})
        body = UserCreate.model_validate(
            {"username": name, "role": role, "password": _read_password()}
        )
    except ValidationError as exc:
        _fail(_validation_line(exc), 2)
    with _database() as db:
        try:
            create_user(db, body, None, _who("hils user create"))
        except FieldError as exc:
            _fail(f"{exc.field}: {exc.reason}", 1)
        db.commit()
    click.echo(f"created user {name!r} with role {role}")


@user.command("password")
@click.argument("name")
def password(name: str) -> None:
    """Set a new password for NAME (prompted, or one line of stdin); their sessions end."""
    from pydantic import TypeAdapter, ValidationError

    from hils.app.core.accounts import set_password

    from ..app.core import audit, user_store
    from ..app.schemas.users import NewPassword

    with _database() as db:
        row = user_store.by_name(db, name)
        if row is None:
            _fail(f"name: no user {name!r}", 1)
        try:
            new = TypeAdapter(NewPassword).validate_python(_read_password())
        except ValidationError as exc:
            _fail(f"password: {exc.errors()[0]['msg']}", 2)
        set_password(db, row, new)
        detail = {"password": "changed", **_who("hils user password")}
        audit.record(db, None, "user.update", f"user:{name}", detail)
        db.commit()
    click.echo(f"password of {name!r} changed; their sessions ended")


@user.command("list")
def list_users() -> None:
    """The users: name, role, active."""
    from ..app.core import user_store

    with _database() as db:
        for row in user_store.all_users(db):
            state = "active" if row.active else "inactive"
            click.echo(f"{row.username}\t{row.role}\t{state}")
