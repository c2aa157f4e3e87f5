"""Creating users and setting passwords: the one place the REST routes (``routes.users``) and
the ``hils user`` command (``hils.cli.users``) both go through, so both check the same rules.

The rules are the schema's (``schemas.users``: user name pattern, role, password length, no
NUL); here: a taken user name is a ``FieldError`` on ``username`` with status 409, and a new
password ends every session of that user. The queries are ``user_store``'s and ``auth_store``'s.
"""

from __future__ import annotations

from sqlalchemy.orm import Session

from hils.app.core import audit, auth_store, user_store
from hils.app.core.errors import FieldError
from hils.app.core.security import hash_password
from hils.app.core.tables import User
from hils.app.schemas.users import UserCreate


def create_user(
    db: Session, body: UserCreate, by: User | str | None, detail: dict[str, str] | None = None
) -> User:
    """Add the user (not committed) and its ``user.create`` audit entry by ``by``."""
    if user_store.name_taken(db, body.username):
        raise FieldError("username", f"user {body.username!r} exists", 409)
    user = User(username=body.username, password_hash=hash_password(body.password), role=body.role)
    user_store.add(db, user)
    audit.record(
        db, by, "user.create", f"user:{user.username}", {"role": user.role, **(detail or {})}
    )
    return user


def set_password(db: Session, user: User, password: str) -> None:
    """Hash and store ``password`` (already validated) and end ``user``'s sessions."""
    user.password_hash = hash_password(password)
    auth_store.revoke_sessions(db, user)
