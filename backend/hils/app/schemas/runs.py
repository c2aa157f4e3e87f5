"""Runs, their events, live status, traces, comparisons (``routes/runs.py``, ``run_traces.py``).

A run's row (``RunPublic``) is what the ``runs`` table holds; while the run is active ``live``
adds what the run manager sees now. Numbers that are not finite (a diverged solver's NaN) are
sent as null in traces and comparisons.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

# a run's status and mode as the schema states them (the frontend's lists are typed from these;
# tests/api/test_run_status_schema.py checks them against hils.realtime.run_record.STATUSES)
RunStatus = Literal[
    "created", "starting", "running", "completed", "stopped", "faulted", "aborted", "failed"
]
RunMode = Literal["hils", "simulation"]

RUN_ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"


class RunEventPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    t_s: float | None = Field(description="run time [s] (the trace's time_s) it refers to")
    kind: str = Field(description="note, state, warning, warning_cleared, trip, refused, ...")
    text: str
    user: str | None
    created_at: datetime


class RunLive(BaseModel):
    """An active run as the run manager sees it now."""

    status: RunStatus
    phase: str = Field(
        description="HILS: bench coming up, compiling, arming, running, stopping, ended; "
        "simulation: starting, running, ended (hils.app.runs.run_phase)"
    )
    phase_since_s: float = Field(description="server wall clock when the phase began [s, epoch]")
    created_s: float = Field(description="server wall clock when the run was started [s, epoch]")
    progress: float | None = Field(
        description="fraction of the planned plant time done, 0..1 (None: unknown)"
    )
    duration_s: float | None = Field(
        description="planned plant time of the run, every repetition [s]"
    )
    run_state: int = Field(description="0 idle 1 armed 2 running 3 stopping 4 stopped 5 faulted")
    run_state_name: str
    time_s: float | None = Field(description="plant time of the newest telemetry row [s]")
    rows_recorded: int
    rows_lost: int
    stop_requested: bool
    judging: bool = Field(
        False, description="the run (of a test campaign) ended and is being judged"
    )
    health: dict[str, Any] = Field(
        description="lateness_p99_us, step_time_p99_us, missed_periods, can_rx_rejected, ..."
    )


class RunPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: str
    campaign_id: int | None
    campaign_version: int | None = Field(
        None,
        description="the campaign's version the run ran (GET /api/campaigns/{id}/versions/"
        "{version}); null: a run from before campaigns were versioned",
    )
    campaign_name: str
    mode: RunMode
    status: RunStatus = Field(
        description="created, starting, running, completed, stopped, faulted, aborted, failed"
    )
    cause: str
    created_by: str | None
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    statistics: dict[str, Any] | None
    first_trip: dict[str, Any] | None = Field(
        description="the first condition that tripped the run: cause, limit_name, value and "
        "level (in the condition's unit, ``hils.realtime.limits.Trip``), t_s [s]"
    )
    simulated_time_s: float | None = Field(
        None,
        description="plant (simulated) time the run reached [s]: the final plant time once it "
        "ended, the newest telemetry row's while it is active; null when not known",
    )
    wall_time_s: float | None = Field(
        None,
        description="wall-clock time from the run's start to its end (to now while it is "
        "active) [s]; null before it started",
    )
    acknowledged_at: datetime | None = Field(None, description="when the trip was acknowledged")
    acknowledged_by: str | None = None
    acknowledge_note: str | None = None
    verdict: Literal["pass", "fail", "error"] | None = Field(
        None,
        description="a test run's verdict once judged (GET /api/runs/{run_id}/report); null: "
        "not a test, or not judged yet (``live.judging`` while it is being judged)",
    )
    verdict_message: str | None = Field(None, description="why judging failed (verdict error)")
    live: RunLive | None = None


class RunStep(BaseModel):
    """A step of a test run: its nominal place in the schedule and, once judged, where it
    actually ran and how it ended."""

    index: int
    name: str
    kind: str
    nominal_start_s: float | None = Field(description="planned start in run time [s]")
    nominal_s: float | None = Field(description="planned length [s] (a wait: its timeout)")
    start_s: float | None = Field(None, description="judged: run time it started [s]")
    end_s: float | None = Field(None, description="judged: run time it ended [s]")
    status: str | None = Field(None, description="judged: completed, timeout, stopped, not reached")


class AssessmentsSummary(BaseModel):
    total: int
    passed: int
    failed: int = Field(description="failed assessments of severity error")
    errors: int = Field(description="assessments that could not be judged")
    warnings: int = Field(description="failed assessments of severity warning")


class RunDetail(RunPublic):
    document: dict[str, Any] = Field(description="the campaign document frozen at start")
    events: list[RunEventPublic]
    steps: list[RunStep] = Field(
        default_factory=list,
        description="a test run's steps (the run record's sequence.steps); empty: not a test",
    )
    assessments_summary: AssessmentsSummary | None = Field(
        None, description="counts of the judged assessments; null: not judged"
    )


class NoteCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    text: str = Field(min_length=1, max_length=4000, description="no NUL characters")
    t_s: float | None = Field(
        None,
        allow_inf_nan=False,
        ge=-1e9,
        le=1e9,
        description="run time [s] it refers to; unset: the live run's current time, 0 (the "
        "run's start) while it has no sample yet, the run's end time once it ended",
    )

    @field_validator("text")
    @classmethod
    def _no_nul(cls, v: str) -> str:
        if "\x00" in v:  # PostgreSQL text cannot hold it
            raise ValueError("must not contain NUL characters")
        return v


class StopPublic(BaseModel):
    run_id: str
    status: Literal["stopping"] = Field(
        description="the stop is requested: the run's own status follows (GET /api/runs/{id})"
    )
    message: str


class EstopPublic(BaseModel):
    stopped: list[str] = Field(description="ids of the HILS runs that were sent the e-stop")
    message: str


class SignalInfo(BaseModel):
    name: str
    unit: str = Field(description="from the name's suffix; empty for codes and counters")


class SignalsPublic(BaseModel):
    run_id: str
    source: Literal["trace.parquet", "trace.arrow"] = Field(
        description="trace.arrow while a HILS run is recording, trace.parquet when it is done"
    )
    signals: list[SignalInfo]


class TracePublic(BaseModel):
    """A window of a trace, min/max-decimated (``hils.app.traces.decimate``): every signal has one
    value per entry of ``time_s``; each bucket contributes its minimum and maximum."""

    run_id: str
    source: str
    t0: float | None
    t1: float | None
    max_points: int
    samples_in_window: int
    bucket_samples: int
    decimated: bool
    time_s: list[float | None]
    signals: dict[str, list[float | None]]
    units: dict[str, str]


class SignalDifferencePublic(BaseModel):
    signal: str
    run_id: str
    column: str = Field(description="the column read in that run (HILS: the measured speed)")
    reference_column: str
    rms_difference: float | None
    max_abs_difference: float | None
    mean_difference: float | None
    reference_range: float | None
    rms_pct_of_range: float | None
    max_abs_pct_of_range: float | None
    unit: str


class ComparePublic(BaseModel):
    """``run_ids[1:]`` against ``run_ids[0]`` on its time grid over the common interval."""

    reference_run_id: str
    run_ids: list[str]
    signals: list[str]
    t_start_s: float
    t_end_s: float
    samples: int
    differences: list[SignalDifferencePublic]
