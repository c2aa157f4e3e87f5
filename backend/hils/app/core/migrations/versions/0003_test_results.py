"""Test results: a run's verdict and one row per judged assessment.

A run of a test campaign (one with steps or assessments, docs/test-sequences.md) is judged
when it ends: ``runs.verdict`` (pass, fail, error; null: not a test or not judged yet) with
``runs.verdict_message`` (why judging failed, when it did), and ``run_assessments`` the
result's assessments in their order, for the campaign's history and trend plots.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-18
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.add_column(sa.Column("verdict", sa.String(length=16), nullable=True))
        batch_op.add_column(sa.Column("verdict_message", sa.Text(), nullable=True))
    op.create_table(
        "run_assessments",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.String(length=64), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("assessment_id", sa.String(length=200), nullable=False),
        sa.Column("title", sa.Text(), nullable=False),
        sa.Column("step", sa.String(length=200), nullable=True),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("severity", sa.String(length=16), nullable=False),
        sa.Column("result", sa.String(length=16), nullable=False),
        sa.Column("measured", sa.Float(), nullable=True),
        sa.Column("bound_min", sa.Float(), nullable=True),
        sa.Column("bound_max", sa.Float(), nullable=True),
        sa.Column("margin", sa.Float(), nullable=True),
        sa.Column("unit", sa.String(length=32), nullable=False),
        sa.Column("message", sa.Text(), nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id"],
            ["runs.id"],
            name=op.f("fk_run_assessments_run_id_runs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_run_assessments")),
    )
    with op.batch_alter_table("run_assessments", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_run_assessments_run_id"), ["run_id"], unique=False)
        batch_op.create_index(
            batch_op.f("ix_run_assessments_assessment_id"), ["assessment_id"], unique=False
        )


def downgrade() -> None:
    with op.batch_alter_table("run_assessments", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_run_assessments_assessment_id"))
        batch_op.drop_index(batch_op.f("ix_run_assessments_run_id"))
    op.drop_table("run_assessments")
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.drop_column("verdict_message")
        batch_op.drop_column("verdict")
