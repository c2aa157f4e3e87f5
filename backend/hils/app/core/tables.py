"""The database tables (SQLAlchemy 2.x ORM). Schema changes go through Alembic migrations
(``hils/app/core/migrations/versions``), never ``create_all``.

Times are stored as timezone-aware UTC (``UTCDateTime``: SQLite keeps no zone, so values read
back are marked UTC again). JSON columns hold plain JSON (finite numbers only).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy import text as sql_text
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

ROLES = ("viewer", "engineer", "operator", "admin")  # in increasing order of rights
NAME_LENGTH = 64
TEXT_LENGTH = 200

# named constraints, so that migrations can alter them on every backend
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def utc_now() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every backend."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime: use datetime.now(UTC)")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    username: Mapped[str] = mapped_column(String(NAME_LENGTH), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    role: Mapped[str] = mapped_column(String(16))  # one of ROLES
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)


class AuthToken(Base):
    """A session token: only its SHA-256 is stored; revoked at logout or deactivation."""

    __tablename__ = "auth_tokens"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    token_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    expires_at: Mapped[datetime] = mapped_column(UTCDateTime)
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)

    user: Mapped[User] = relationship(lazy="joined")


class Campaign(Base):
    """A campaign document (``hils.realtime.campaign.Campaign.to_dict()``) and its key fields.

    Soft delete: ``deleted_at`` set; the name is unique among campaigns not deleted.
    """

    __tablename__ = "campaigns"
    __table_args__ = (
        Index(
            "uq_campaigns_name_live",
            "name",
            unique=True,
            sqlite_where=sql_text("deleted_at IS NULL"),
            postgresql_where=sql_text("deleted_at IS NULL"),
        ),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(NAME_LENGTH))
    document: Mapped[dict[str, Any]] = mapped_column(JSON)
    mode: Mapped[str] = mapped_column(String(16))
    machine: Mapped[str] = mapped_column(String(NAME_LENGTH))
    cycle: Mapped[str] = mapped_column(String(NAME_LENGTH))
    created_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now, onupdate=utc_now)
    deleted_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    # the current version (``CampaignVersion``): 1 at creation, +1 per PUT that changes it
    version: Mapped[int] = mapped_column(Integer, default=1, server_default=sql_text("1"))


class Run(Base):
    """One run (written by the run manager); ``document`` is the campaign frozen at start."""

    __tablename__ = "runs"

    id: Mapped[str] = mapped_column(String(NAME_LENGTH), primary_key=True)
    campaign_id: Mapped[int | None] = mapped_column(
        ForeignKey("campaigns.id", ondelete="SET NULL"), nullable=True, index=True
    )
    campaign_name: Mapped[str] = mapped_column(String(NAME_LENGTH))
    document: Mapped[dict[str, Any]] = mapped_column(JSON)
    mode: Mapped[str] = mapped_column(String(16))
    status: Mapped[str] = mapped_column(String(16), index=True)
    cause: Mapped[str] = mapped_column(Text, default="")
    created_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now, index=True)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    ended_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    run_dir: Mapped[str] = mapped_column(Text)
    statistics: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    first_trip: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # the trip latch (``hils.app.runs.trip_latch``): set when an operator acknowledged the trip
    acknowledged_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    acknowledged_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    acknowledge_note: Mapped[str | None] = mapped_column(Text, nullable=True)
    # a test's verdict (``hils.app.runs.run_judging``): pass, fail, error; null: not a test or
    # not judged yet; ``verdict_message`` says why judging failed (verdict "error")
    verdict: Mapped[str | None] = mapped_column(String(16), nullable=True)
    verdict_message: Mapped[str | None] = mapped_column(Text, nullable=True)
    # the campaign's version the run ran (``Campaign.version`` at start); null: run before
    # campaigns were versioned, or not started from a stored campaign
    campaign_version: Mapped[int | None] = mapped_column(Integer, nullable=True)

    events: Mapped[list[RunEvent]] = relationship(
        back_populates="run", order_by="RunEvent.id", cascade="all, delete-orphan"
    )
    assessments: Mapped[list[RunAssessment]] = relationship(
        back_populates="run", order_by="RunAssessment.position", cascade="all, delete-orphan"
    )


class RunEvent(Base):
    """An operator note (``kind`` "note") or a worker event copied from the run record."""

    __tablename__ = "run_events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[str] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    t_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    kind: Mapped[str] = mapped_column(String(32))
    text: Mapped[str] = mapped_column(Text)
    user: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)

    run: Mapped[Run] = relationship(back_populates="events")


class RunAssessment(Base):
    """One judged assessment of a test run (the result document's ``assessments[position]``);
    ``bound_min``/``bound_max`` null where the bound has no such side, ``measured`` and
    ``margin`` null where nothing was measured."""

    __tablename__ = "run_assessments"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[str] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    position: Mapped[int] = mapped_column(Integer)
    assessment_id: Mapped[str] = mapped_column(String(TEXT_LENGTH), index=True)
    title: Mapped[str] = mapped_column(Text)
    step: Mapped[str | None] = mapped_column(String(TEXT_LENGTH), nullable=True)
    kind: Mapped[str] = mapped_column(String(32))
    severity: Mapped[str] = mapped_column(String(16))
    result: Mapped[str] = mapped_column(String(16))
    measured: Mapped[float | None] = mapped_column(Float, nullable=True)
    bound_min: Mapped[float | None] = mapped_column(Float, nullable=True)
    bound_max: Mapped[float | None] = mapped_column(Float, nullable=True)
    margin: Mapped[float | None] = mapped_column(Float, nullable=True)
    unit: Mapped[str] = mapped_column(String(32))
    message: Mapped[str] = mapped_column(Text)

    run: Mapped[Run] = relationship(back_populates="assessments")


class AuditLog(Base):
    """Who did what, when: one row per state-changing action (``hils.app.core.audit.record``)."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now, index=True)
    username: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    action: Mapped[str] = mapped_column(String(64), index=True)
    target: Mapped[str] = mapped_column(String(TEXT_LENGTH), default="")
    detail: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)


# ------------------------------------------------------------------ campaign versions (issue 15)
class CampaignVersion(Base):
    """One saved version of a campaign's document (``hils.app.runs.campaign_store``): version
    1 at creation, a new row for each PUT that changes the document; kept when the campaign is
    soft-deleted. ``saved_by`` null: seeded, or saved before campaigns were versioned."""

    __tablename__ = "campaign_versions"
    __table_args__ = (UniqueConstraint("campaign_id", "version"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    campaign_id: Mapped[int] = mapped_column(ForeignKey("campaigns.id", ondelete="CASCADE"))
    version: Mapped[int] = mapped_column(Integer)
    document: Mapped[dict[str, Any]] = mapped_column(JSON)
    name: Mapped[str] = mapped_column(String(NAME_LENGTH))  # the campaign's name in it
    saved_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    saved_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)


# ---------------------------------------------------------------------------- alarms (issue 15)
class Alarm(Base):
    """A warning of a HILS run latched on the console (``hils.app.runs.alarm_latch``): raised
    by a worker event of kind "warning", ``cleared_at`` set by its "warning_cleared", latched
    until an operator acknowledges it. At most one unacknowledged alarm per (run, limit): a
    repeat counts (``count``) and updates ``text``/``t_s``/``last_raised_at``."""

    __tablename__ = "alarms"
    __table_args__ = (
        Index(
            "uq_alarms_run_limit_open",
            "run_id",
            "limit_name",
            unique=True,
            sqlite_where=sql_text("acknowledged_at IS NULL"),
            postgresql_where=sql_text("acknowledged_at IS NULL"),
        ),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[str] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    limit_name: Mapped[str] = mapped_column(String(NAME_LENGTH))
    level: Mapped[str] = mapped_column(String(16), default="warning")
    text: Mapped[str] = mapped_column(Text)  # the newest raise's text
    t_s: Mapped[float | None] = mapped_column(Float, nullable=True)  # plant time of the newest
    count: Mapped[int] = mapped_column(Integer, default=1)  # raises folded into this alarm
    raised_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now, index=True)
    last_raised_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    cleared_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    acknowledged_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    acknowledged_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    note: Mapped[str | None] = mapped_column(Text, nullable=True)


# ---------------------------------------------------------------------------- the bench queue
class QueueItem(Base):
    """One entry of the bench queue (``hils.app.runs.bench_queue``): a campaign run
    ``repetitions`` times, one run after another, unattended. ``run_ids`` and ``verdicts`` are
    parallel lists (a verdict is null until its run ended, or when the run was not judged)."""

    __tablename__ = "queue_items"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    position: Mapped[int] = mapped_column(Integer, index=True)  # order among the queued items
    campaign_id: Mapped[int | None] = mapped_column(
        ForeignKey("campaigns.id", ondelete="SET NULL"), nullable=True, index=True
    )
    campaign_name: Mapped[str] = mapped_column(String(NAME_LENGTH))  # at queueing time
    mode: Mapped[str] = mapped_column(String(16))  # hils | simulation
    repetitions: Mapped[int] = mapped_column(Integer, default=1)  # runs of the test, >= 1
    continue_on_trip: Mapped[bool] = mapped_column(Boolean, default=False)
    queued_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    queued_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    state: Mapped[str] = mapped_column(
        String(16), index=True
    )  # queued running done skipped cancelled stopped
    run_ids: Mapped[list[str]] = mapped_column(JSON, default=list)
    verdicts: Mapped[list[str | None]] = mapped_column(JSON, default=list)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    ended_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True, index=True)
    note: Mapped[str] = mapped_column(Text, default="")


class QueueControl(Base):
    """The bench queue's own state (one row, id 1): running, paused or idle, and why; kept
    across restarts (a queue running when the server stopped comes back paused)."""

    __tablename__ = "queue_control"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    state: Mapped[str] = mapped_column(String(16))  # running paused idle
    reason: Mapped[str] = mapped_column(Text, default="")
    changed_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    changed_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    pass_started_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)


# ---------------------------------------------------------------------------- studies (issue 16)
class Study(Base):
    """A study document (``hils.studies.study_spec.Study.to_dict()``) and its last run's state
    (``hils.app.studies.study_manager``). Soft delete like campaigns: ``deleted_at`` set; the
    name is unique among studies not deleted. ``fingerprint``: the design the stored points
    (``study_points`` and the Parquet files under ``<studies_dir>/<id>``) belong to."""

    __tablename__ = "studies"
    __table_args__ = (
        Index(
            "uq_studies_name_live",
            "name",
            unique=True,
            sqlite_where=sql_text("deleted_at IS NULL"),
            postgresql_where=sql_text("deleted_at IS NULL"),
        ),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(NAME_LENGTH))
    description: Mapped[str] = mapped_column(Text, default="")
    campaign_name: Mapped[str] = mapped_column(String(NAME_LENGTH))
    document: Mapped[dict[str, Any]] = mapped_column(JSON)
    version: Mapped[int] = mapped_column(Integer, default=1)
    created_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    deleted_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    state: Mapped[str] = mapped_column(String(16), default="idle", index=True)  # StudyState
    progress: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str] = mapped_column(Text, default="")
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    ended_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    fingerprint: Mapped[str | None] = mapped_column(String(64), nullable=True)


class StudyVersion(Base):
    """One saved version of a study's document: 1 at creation, +1 per PUT that changes it."""

    __tablename__ = "study_versions"
    __table_args__ = (UniqueConstraint("study_id", "version"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"))
    version: Mapped[int] = mapped_column(Integer)
    document: Mapped[dict[str, Any]] = mapped_column(JSON)
    changed_by: Mapped[str | None] = mapped_column(String(NAME_LENGTH), nullable=True)
    changed_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)


class StudyPoint(Base):
    """One computed point of a study (written as each batch completes; the Parquet files of
    ``hils.studies.results_store`` are the other copy). NaN figures are stored as null."""

    __tablename__ = "study_points"
    __table_args__ = (UniqueConstraint("study_id", "index"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(16))  # ok | failed
    error: Mapped[str] = mapped_column(Text, default="")
    wall_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    verdict: Mapped[str | None] = mapped_column(String(16), nullable=True)
    values: Mapped[dict[str, Any]] = mapped_column(JSON)
    figures: Mapped[dict[str, Any]] = mapped_column(JSON)
    assessments: Mapped[dict[str, Any]] = mapped_column(JSON)
