"""Users (admin only): list, read, create, update (role, active, password), deactivate.

A deactivated user, or one whose password changed, loses every session at once. The last
active admin cannot be demoted or deactivated (409), so the console is never left without one.
Answers are ``UserAdminView``: the public user and ``last_login_at`` (their newest session's
start; session rows are kept after logout or revocation, so it survives both).
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status
from sqlalchemy.orm import Session

from hils.app.core import accounts, audit, auth_store, user_store
from hils.app.core.db import SessionDep
from hils.app.core.deps import AdminUser, IdPath
from hils.app.core.errors import FieldError, ResponsesDoc
from hils.app.core.tables import User

from ..schemas.users import UserAdminView, UserCreate, UserUpdate

router = APIRouter(prefix="/api/users", tags=["users"])
NOT_FOUND: ResponsesDoc = {404: {"description": "no such user"}}


def _get(db: Session, user_id: int) -> User:
    user = user_store.get(db, user_id)
    if user is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no user {user_id}")
    return user


def _views(db: Session, users: list[User]) -> list[UserAdminView]:
    last = auth_store.last_login_at(db, [u.id for u in users])
    return [
        UserAdminView.model_validate(u).model_copy(update={"last_login_at": last.get(u.id)})
        for u in users
    ]


def _view(db: Session, user: User) -> UserAdminView:
    return _views(db, [user])[0]


@router.get("", response_model=list[UserAdminView])
def list_users(db: SessionDep, _admin: AdminUser) -> list[UserAdminView]:
    return _views(db, user_store.all_users(db))


@router.get("/{user_id}", response_model=UserAdminView, responses=NOT_FOUND)
def get_user(user_id: IdPath, db: SessionDep, _admin: AdminUser) -> UserAdminView:
    return _view(db, _get(db, user_id))


@router.post(
    "",
    response_model=UserAdminView,
    status_code=status.HTTP_201_CREATED,
    responses={409: {"description": "user name taken"}},
)
def create_user(body: UserCreate, db: SessionDep, admin: AdminUser) -> UserAdminView:
    user = accounts.create_user(db, body, admin)
    db.commit()
    return _view(db, user)


@router.patch(
    "/{user_id}",
    response_model=UserAdminView,
    responses={**NOT_FOUND, 409: {"description": "would leave no active admin"}},
)
def update_user(
    user_id: IdPath, body: UserUpdate, db: SessionDep, admin: AdminUser
) -> UserAdminView:
    user = _get(db, user_id)
    changes: dict[str, object] = {}
    demoted = body.role is not None and body.role != "admin" and user.role == "admin"
    deactivated = body.active is False and user.active
    if (
        (demoted or deactivated)
        and user.role == "admin"
        and not user_store.other_active_admins(db, user)
    ):
        field = "role" if demoted else "active"
        raise FieldError(field, "the last active admin cannot lose that role", 409)
    if body.role is not None and body.role != user.role:
        changes["role"] = [user.role, body.role]
        user.role = body.role
    if body.active is not None and body.active != user.active:
        changes["active"] = body.active
        user.active = body.active
    if body.password is not None:
        accounts.set_password(db, user, body.password)
        changes["password"] = "changed"
    if deactivated:
        auth_store.revoke_sessions(db, user)
    audit.record(db, admin, "user.update", f"user:{user.username}", changes)
    db.commit()
    return _view(db, user)


@router.delete(
    "/{user_id}",
    response_model=UserAdminView,
    responses={**NOT_FOUND, 409: {"description": "would leave no active admin"}},
)
def deactivate_user(user_id: IdPath, db: SessionDep, admin: AdminUser) -> UserAdminView:
    """Deactivate (users are never deleted: the audit log and runs name them)."""
    user = _get(db, user_id)
    if user.role == "admin" and user.active and not user_store.other_active_admins(db, user):
        raise FieldError(
            "user_id", "the last active admin cannot be deactivated", 409, ["path", "user_id"]
        )
    if user.active:
        user.active = False
        auth_store.revoke_sessions(db, user)
        audit.record(db, admin, "user.deactivate", f"user:{user.username}", {})
        db.commit()
    return _view(db, user)
