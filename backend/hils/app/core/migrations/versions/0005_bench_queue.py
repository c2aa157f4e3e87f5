"""The bench queue: queued tests run one after another unattended (queue_items), and the
queue's own state (queue_control: running, paused or idle, and why).

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-18
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None

TZ = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "queue_items",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("campaign_id", sa.Integer(), nullable=True),
        sa.Column("campaign_name", sa.String(length=64), nullable=False),
        sa.Column("mode", sa.String(length=16), nullable=False),
        sa.Column("repetitions", sa.Integer(), nullable=False),
        sa.Column("continue_on_trip", sa.Boolean(), nullable=False),
        sa.Column("queued_by", sa.String(length=64), nullable=True),
        sa.Column("queued_at", TZ, nullable=False),
        sa.Column("state", sa.String(length=16), nullable=False),
        sa.Column("run_ids", sa.JSON(), nullable=False),
        sa.Column("verdicts", sa.JSON(), nullable=False),
        sa.Column("started_at", TZ, nullable=True),
        sa.Column("ended_at", TZ, nullable=True),
        sa.Column("note", sa.Text(), nullable=False),
        sa.ForeignKeyConstraint(
            ["campaign_id"],
            ["campaigns.id"],
            name=op.f("fk_queue_items_campaign_id_campaigns"),
            ondelete="SET NULL",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_queue_items")),
    )
    with op.batch_alter_table("queue_items", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_queue_items_position"), ["position"], unique=False)
        batch_op.create_index(
            batch_op.f("ix_queue_items_campaign_id"), ["campaign_id"], unique=False
        )
        batch_op.create_index(batch_op.f("ix_queue_items_state"), ["state"], unique=False)
        batch_op.create_index(batch_op.f("ix_queue_items_ended_at"), ["ended_at"], unique=False)
    op.create_table(
        "queue_control",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("state", sa.String(length=16), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("changed_by", sa.String(length=64), nullable=True),
        sa.Column("changed_at", TZ, nullable=False),
        sa.Column("pass_started_at", TZ, nullable=True),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_queue_control")),
    )


def downgrade() -> None:
    op.drop_table("queue_control")
    with op.batch_alter_table("queue_items", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_queue_items_ended_at"))
        batch_op.drop_index(batch_op.f("ix_queue_items_state"))
        batch_op.drop_index(batch_op.f("ix_queue_items_campaign_id"))
        batch_op.drop_index(batch_op.f("ix_queue_items_position"))
    op.drop_table("queue_items")
