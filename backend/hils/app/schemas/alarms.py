"""Alarms latched on the console and their acknowledgement (``hils.app.runs.alarm_latch``)."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .runs import RUN_ID_PATTERN
from .text import SafeText

AlarmState = Literal["active", "all"]


class AlarmPublic(BaseModel):
    """A warning of a HILS run, latched until an operator acknowledges it."""

    model_config = ConfigDict(from_attributes=True)

    id: int
    run_id: str
    limit_name: str = Field(description="the limit (hils.realtime.safety_config.LIMIT_NAMES)")
    level: Literal["warning"]
    text: str = Field(description="the newest raise's text, as the worker wrote it")
    t_s: float | None = Field(description="plant time of the newest raise [s]")
    count: int = Field(description="raises folded into this alarm while unacknowledged")
    raised_at: datetime = Field(description="first raise (server wall clock)")
    last_raised_at: datetime = Field(description="newest raise (server wall clock)")
    cleared_at: datetime | None = Field(
        description="when the worker said the limit was back (null: still active, or the run "
        "ended before)"
    )
    acknowledged_at: datetime | None = Field(description="null: latched")
    acknowledged_by: str | None
    note: str | None


class AlarmAcknowledge(BaseModel):
    """Body of POST /api/alarms/{alarm_id}/acknowledge."""

    model_config = ConfigDict(extra="forbid")

    note: SafeText = Field("", max_length=1000, description="what was found and done (optional)")


class AlarmAcknowledgeAll(BaseModel):
    """Body of POST /api/alarms/acknowledge: every active alarm, or those of one run."""

    model_config = ConfigDict(extra="forbid")

    run_id: str | None = Field(
        None, pattern=RUN_ID_PATTERN, description="only this run's alarms (null: every run's)"
    )
    note: SafeText = Field("", max_length=1000, description="what was found and done (optional)")


class AlarmsAcknowledged(BaseModel):
    acknowledged: list[AlarmPublic] = Field(description="the alarms acknowledged now")
