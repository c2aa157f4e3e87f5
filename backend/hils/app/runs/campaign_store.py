"""Every query of the ``campaigns`` table, as ``run_store`` is for runs: the REST routes
(``routes.campaigns``, and ``routes.runs`` starting a stored campaign) and the first-start seed
call these.

Soft delete: a deleted campaign keeps its row (``deleted_at`` set; its runs still point at it)
and its versions; "live" means not deleted. Writes add to the caller's session and never commit.

Versions (``campaign_versions``): ``add`` writes version 1, ``replace`` a new version when the
document changed (an identical document keeps the version); ``campaigns.version`` is the
current one, which a run records at start (``run_store.create_run``).
"""

from __future__ import annotations

import json
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from hils.app.core.tables import Campaign as CampaignRow
from hils.app.core.tables import CampaignVersion, utc_now
from hils.realtime.campaign import Campaign


def get_live(db: Session, campaign_id: int, for_update: bool = False) -> CampaignRow | None:
    """The row of ``campaign_id`` unless it is deleted; ``for_update``: locked until the
    transaction ends (PostgreSQL), so that concurrent PUTs number their versions in turn."""
    row = db.get(CampaignRow, campaign_id, with_for_update=for_update or None)
    return row if row is not None and row.deleted_at is None else None


def name_taken(db: Session, name: str, except_id: int | None = None) -> bool:
    """True if a live campaign other than ``except_id`` is named ``name``."""
    q = select(CampaignRow.id).where(CampaignRow.name == name, CampaignRow.deleted_at.is_(None))
    if except_id is not None:
        q = q.where(CampaignRow.id != except_id)
    return db.scalar(q) is not None


def list_live(db: Session, mode: str | None, limit: int, offset: int) -> list[CampaignRow]:
    """The live campaigns (of ``mode`` if given), by name."""
    q = select(CampaignRow).where(CampaignRow.deleted_at.is_(None))
    if mode is not None:
        q = q.where(CampaignRow.mode == mode)
    return list(db.scalars(q.order_by(CampaignRow.name).limit(limit).offset(offset)))


def any_campaign(db: Session) -> bool:
    """True if the table holds any campaign (deleted ones included)."""
    return bool(db.scalar(select(func.count()).select_from(CampaignRow)))


def stored_document(c: Campaign) -> dict[str, Any]:
    """``c``'s document as the JSON column gives it back (tuples as lists), to compare."""
    doc: dict[str, Any] = json.loads(json.dumps(c.to_dict()))
    return doc


def apply(row: CampaignRow, c: Campaign) -> None:
    """The campaign's document and key fields into ``row``."""
    row.name, row.document, row.mode = c.name, stored_document(c), c.mode
    row.machine, row.cycle = c.machine, c.cycle


def _save_version(db: Session, row: CampaignRow, saved_by: str | None) -> None:
    db.add(
        CampaignVersion(
            campaign_id=row.id,
            version=row.version,
            document=row.document,
            name=row.name,
            saved_by=saved_by,
            saved_at=row.updated_at,
        )
    )


def add(db: Session, c: Campaign, created_by: str | None) -> CampaignRow:
    """A new row for ``c`` and its version 1, flushed so that its ``id`` is known (not
    committed)."""
    now = utc_now()
    row = CampaignRow(created_by=created_by, version=1, created_at=now, updated_at=now)
    apply(row, c)
    db.add(row)
    db.flush()
    _save_version(db, row, created_by)
    db.flush()
    return row


def replace(db: Session, row: CampaignRow, c: Campaign, saved_by: str | None) -> bool:
    """``c`` into ``row`` as its next version; False (and nothing written) if ``c``'s document
    is the current one."""
    if stored_document(c) == row.document:
        return False
    apply(row, c)
    row.updated_at = utc_now()
    row.version += 1
    _save_version(db, row, saved_by)
    return True


def versions(db: Session, campaign_id: int, limit: int, offset: int) -> list[CampaignVersion]:
    """The campaign's versions, newest first."""
    q = (
        select(CampaignVersion)
        .where(CampaignVersion.campaign_id == campaign_id)
        .order_by(CampaignVersion.version.desc())
        .limit(limit)
        .offset(offset)
    )
    return list(db.scalars(q))


def get_version(db: Session, campaign_id: int, version: int) -> CampaignVersion | None:
    q = select(CampaignVersion).where(
        CampaignVersion.campaign_id == campaign_id, CampaignVersion.version == version
    )
    return db.scalar(q)


def soft_delete(row: CampaignRow) -> None:
    row.deleted_at = utc_now()
