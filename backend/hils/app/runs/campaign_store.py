"""Every query of the ``campaigns`` table, as ``run_store`` is for runs: the REST routes
(``routes.campaigns``, and ``routes.runs`` starting a stored campaign) and the first-start seed
call these.

Soft delete: a deleted campaign keeps its row (``deleted_at`` set; its runs still point at it);
"live" means not deleted. Writes add to the caller's session and never commit.
"""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from hils.app.core.tables import Campaign as CampaignRow
from hils.app.core.tables import utc_now
from hils.realtime.campaign import Campaign


def get_live(db: Session, campaign_id: int) -> CampaignRow | None:
    """The row of ``campaign_id`` unless it is deleted."""
    row = db.get(CampaignRow, campaign_id)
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


def apply(row: CampaignRow, c: Campaign) -> None:
    """The campaign's document and key fields into ``row``."""
    row.name, row.document, row.mode = c.name, c.to_dict(), c.mode
    row.machine, row.cycle = c.machine, c.cycle


def add(db: Session, c: Campaign, created_by: str | None) -> CampaignRow:
    """A new row for ``c``, flushed so that its ``id`` is known (not committed)."""
    row = CampaignRow(created_by=created_by)
    apply(row, c)
    db.add(row)
    db.flush()
    return row


def replace(row: CampaignRow, c: Campaign) -> None:
    apply(row, c)
    row.updated_at = utc_now()


def soft_delete(row: CampaignRow) -> None:
    row.deleted_at = utc_now()
