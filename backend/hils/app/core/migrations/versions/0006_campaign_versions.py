"""Campaign versions: every saved document of a campaign, and the version each run ran.

``campaign_versions`` holds one row per (campaign, version): version 1 at creation, a new one
for each PUT that changes the document. ``campaigns.version`` is the current one and
``runs.campaign_version`` the version a run started from. Data step: every existing campaign
(deleted ones too) gets its current document as version 1 (``saved_by`` null: not known,
``saved_at`` its ``updated_at``); the runs made before stay at ``campaign_version`` null.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-18
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None

TZ = sa.DateTime(timezone=True)


def upgrade() -> None:
    with op.batch_alter_table("campaigns", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("version", sa.Integer(), server_default=sa.text("1"), nullable=False)
        )
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.add_column(sa.Column("campaign_version", sa.Integer(), nullable=True))
    op.create_table(
        "campaign_versions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("campaign_id", sa.Integer(), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("document", sa.JSON(), nullable=False),
        sa.Column("name", sa.String(length=64), nullable=False),
        sa.Column("saved_by", sa.String(length=64), nullable=True),
        sa.Column("saved_at", TZ, nullable=False),
        sa.ForeignKeyConstraint(
            ["campaign_id"],
            ["campaigns.id"],
            name=op.f("fk_campaign_versions_campaign_id_campaigns"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_campaign_versions")),
        sa.UniqueConstraint(
            "campaign_id", "version", name=op.f("uq_campaign_versions_campaign_id")
        ),
    )
    op.execute(
        "INSERT INTO campaign_versions (campaign_id, version, document, name, saved_by, saved_at)"
        " SELECT id, 1, document, name, NULL, updated_at FROM campaigns"
    )


def downgrade() -> None:
    op.drop_table("campaign_versions")
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.drop_column("campaign_version")
    with op.batch_alter_table("campaigns", schema=None) as batch_op:
        batch_op.drop_column("version")
