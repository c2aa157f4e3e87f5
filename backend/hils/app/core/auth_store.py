"""Every query of the ``auth_tokens`` table (the sessions), as ``run_store`` is for runs: login
and logout (``routes.auth``), the token check of every request (``deps``) and the ends of
sessions on a new password or a deactivation (``accounts``, ``routes.users``).

Only a token's SHA-256 is stored (``security.token_sha256``). Writes add to the caller's
session and never commit.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from hils.app.core.tables import AuthToken, User, utc_now


def add_session(db: Session, user: User, token_sha256: str, expires_at: datetime) -> AuthToken:
    row = AuthToken(user_id=user.id, token_sha256=token_sha256, expires_at=expires_at)
    db.add(row)
    return row


def by_token_sha256(db: Session, token_sha256: str) -> AuthToken | None:
    """The session of that token hash (expired, revoked or not), with its user."""
    return db.scalar(select(AuthToken).where(AuthToken.token_sha256 == token_sha256))


def revoke(token: AuthToken) -> None:
    """End one session (logout): its row is in the caller's session."""
    token.revoked_at = utc_now()


def revoke_sessions(db: Session, user: User) -> None:
    """End every open session of ``user`` (their next request is a 401)."""
    db.execute(
        update(AuthToken)
        .where(AuthToken.user_id == user.id, AuthToken.revoked_at.is_(None))
        .values(revoked_at=utc_now())
    )


def last_login_at(db: Session, user_ids: Sequence[int]) -> dict[int, datetime]:
    """Start of each user's newest session (rows are kept after logout or revocation)."""
    if not user_ids:
        return {}
    q = select(AuthToken.user_id, func.max(AuthToken.created_at))
    q = q.where(AuthToken.user_id.in_(list(user_ids))).group_by(AuthToken.user_id)
    return {uid: at for uid, at in db.execute(q)}
