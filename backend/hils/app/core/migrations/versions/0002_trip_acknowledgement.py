"""Trip acknowledgement: who acknowledged a run's trip, when, and with which note.

A HILS run that faulted (a trip or an e-stop) or was aborted (a process died) latches its trip
on the server until an operator acknowledges it; starts are refused meanwhile.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None

TZ = sa.DateTime(timezone=True)


def upgrade() -> None:
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.add_column(sa.Column("acknowledged_at", TZ, nullable=True))
        batch_op.add_column(sa.Column("acknowledged_by", sa.String(length=64), nullable=True))
        batch_op.add_column(sa.Column("acknowledge_note", sa.Text(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.drop_column("acknowledge_note")
        batch_op.drop_column("acknowledged_by")
        batch_op.drop_column("acknowledged_at")
