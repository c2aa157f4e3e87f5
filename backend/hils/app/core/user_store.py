"""Every query of the ``users`` table (as ``run_store`` is for runs): the REST routes, the
``hils user`` command, the account rules (``accounts``) and the first-start seed call these.

Reads return rows (or None); writes add to the caller's session and never commit: the caller
commits once, with its audit entry, so the change and its record are one transaction.
"""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from hils.app.core.tables import User


def get(db: Session, user_id: int) -> User | None:
    return db.get(User, user_id)


def by_name(db: Session, username: str) -> User | None:
    return db.scalar(select(User).where(User.username == username))


def name_taken(db: Session, username: str) -> bool:
    return db.scalar(select(User.id).where(User.username == username)) is not None


def all_users(db: Session) -> list[User]:
    """Every user, in the order they were created."""
    return list(db.scalars(select(User).order_by(User.id)))


def add(db: Session, user: User) -> User:
    """Add ``user`` and flush, so that its ``id`` is known (not committed)."""
    db.add(user)
    db.flush()
    return user


def any_admin(db: Session) -> bool:
    """True if some user (active or not) has the role admin."""
    return bool(db.scalar(select(func.count()).select_from(User).where(User.role == "admin")))


def other_active_admins(db: Session, user: User) -> int:
    """How many active admins there are besides ``user``."""
    q = select(func.count()).select_from(User)
    q = q.where(User.role == "admin", User.active.is_(True), User.id != user.id)
    return db.scalar(q) or 0
