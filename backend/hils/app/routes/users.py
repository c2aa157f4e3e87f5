"""Users (admin only): list, read, create, update (role, active, password), deactivate.

A deactivated user, or one whose password changed, loses every session at once. The last
active admin cannot be demoted or deactivated (409), so the console is never left without one.
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status
from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from .. import audit
from ..db import SessionDep
from ..deps import AdminUser, IdPath
from ..errors import FieldError
from ..schemas.users import UserCreate, UserPublic, UserUpdate
from ..security import hash_password
from ..tables import AuthToken, User, utc_now

router = APIRouter(prefix="/api/users", tags=["users"])
NOT_FOUND = {404: {"description": "no such user"}}


def _get(db: Session, user_id: int) -> User:
    user = db.get(User, user_id)
    if user is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no user {user_id}")
    return user


def _revoke_sessions(db: Session, user: User) -> None:
    db.execute(
        update(AuthToken)
        .where(AuthToken.user_id == user.id, AuthToken.revoked_at.is_(None))
        .values(revoked_at=utc_now())
    )


def _other_active_admins(db: Session, user: User) -> int:
    q = select(func.count()).select_from(User)
    q = q.where(User.role == "admin", User.active.is_(True), User.id != user.id)
    return db.scalar(q) or 0


@router.get("", response_model=list[UserPublic])
def list_users(db: SessionDep, _admin: AdminUser) -> list[UserPublic]:
    users = db.scalars(select(User).order_by(User.id))
    return [UserPublic.model_validate(u) for u in users]


@router.get("/{user_id}", response_model=UserPublic, responses=NOT_FOUND)
def get_user(user_id: IdPath, db: SessionDep, _admin: AdminUser) -> UserPublic:
    return UserPublic.model_validate(_get(db, user_id))


@router.post(
    "",
    response_model=UserPublic,
    status_code=status.HTTP_201_CREATED,
    responses={409: {"description": "user name taken"}},
)
def create_user(body: UserCreate, db: SessionDep, admin: AdminUser) -> UserPublic:
    if db.scalar(select(User.id).where(User.username == body.username)) is not None:
        raise FieldError("username", f"user {body.username!r} exists", status.HTTP_409_CONFLICT)
    user = User(username=body.username, password_hash=hash_password(body.password), role=body.role)
    db.add(user)
    db.flush()
    audit.record(db, admin, "user.create", f"user:{user.username}", {"role": user.role})
    db.commit()
    return UserPublic.model_validate(user)


@router.patch(
    "/{user_id}",
    response_model=UserPublic,
    responses={**NOT_FOUND, 409: {"description": "would leave no active admin"}},
)
def update_user(user_id: IdPath, body: UserUpdate, db: SessionDep, admin: AdminUser) -> UserPublic:
    user = _get(db, user_id)
    changes: dict[str, object] = {}
    demoted = body.role is not None and body.role != "admin" and user.role == "admin"
    deactivated = body.active is False and user.active
    if (demoted or deactivated) and user.role == "admin" and not _other_active_admins(db, user):
        field = "role" if demoted else "active"
        raise FieldError(field, "the last active admin cannot lose that role", 409)
    if body.role is not None and body.role != user.role:
        changes["role"] = [user.role, body.role]
        user.role = body.role
    if body.active is not None and body.active != user.active:
        changes["active"] = body.active
        user.active = body.active
    if body.password is not None:
        user.password_hash = hash_password(body.password)
        changes["password"] = "changed"
    if deactivated or body.password is not None:
        _revoke_sessions(db, user)
    audit.record(db, admin, "user.update", f"user:{user.username}", changes)
    db.commit()
    return UserPublic.model_validate(user)


@router.delete(
    "/{user_id}",
    response_model=UserPublic,
    responses={**NOT_FOUND, 409: {"description": "would leave no active admin"}},
)
def deactivate_user(user_id: IdPath, db: SessionDep, admin: AdminUser) -> UserPublic:
    """Deactivate (users are never deleted: the audit log and runs name them)."""
    user = _get(db, user_id)
    if user.role == "admin" and user.active and not _other_active_admins(db, user):
        raise FieldError(
            "user_id", "the last active admin cannot be deactivated", 409, ["path", "user_id"]
        )
    if user.active:
        user.active = False
        _revoke_sessions(db, user)
        audit.record(db, admin, "user.deactivate", f"user:{user.username}", {})
        db.commit()
    return UserPublic.model_validate(user)
