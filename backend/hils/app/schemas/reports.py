"""A test run's result document (``hils-test-result/1``, docs/test-sequences.md) and a
campaign's history of judged runs (``routes/run_reports.py``).

The result models follow ``hils.assessment.evaluate`` (the document ``judge`` writes to
test-result.json); they allow fields they do not name, so a newer document passes through
whole. Numbers that are not finite are null.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from .runs import RunMode, RunStatus

Verdict = Literal["pass", "fail", "error"]
AssessmentResult = Literal["pass", "fail", "error"]
_OPEN = ConfigDict(extra="allow")


class ResultRun(BaseModel):
    model_config = _OPEN

    id: str
    hostname: str = ""
    campaign: str
    mode: RunMode
    status: str | None = Field(description="the run's final status")
    cause: str | None = None
    started_at: str | None = Field(None, description="ISO 8601")
    ended_at: str | None = Field(None, description="ISO 8601")
    machine: str
    machine_sha256: str = ""
    campaign_sha256: str = ""
    model_version: str = ""
    bench: str = ""
    reference_note: str | None = Field(
        None, description="set when the run is its own simulation reference (simulation mode)"
    )


class Percentiles(BaseModel):
    model_config = _OPEN

    p50: float | None = None
    p99: float | None = None
    max: float | None = None


class ResultTiming(BaseModel):
    model_config = _OPEN

    lateness_us: Percentiles | None = Field(None, description="HILS: the loop's lateness [us]")
    step_time_us: Percentiles | None = Field(None, description="HILS: the step's time [us]")
    missed_periods: int | None = None
    wall_time_s: float | None = None
    real_time_factor: float | None = None
    periods: int | None = None


class ResultEvent(BaseModel):
    model_config = _OPEN

    t_s: float | None = Field(description="run time [s]")
    kind: str
    text: str


class ResultStep(BaseModel):
    model_config = _OPEN

    index: int
    name: str
    kind: str
    start_s: float | None = Field(description="run time the step started [s]")
    end_s: float | None = Field(description="run time the step ended [s]")
    status: str = Field(description="completed, timeout, stopped, not reached")


class AssessmentBound(BaseModel):
    model_config = _OPEN

    min: float | None = None
    max: float | None = None


class ResultAssessment(BaseModel):
    model_config = _OPEN

    id: str
    title: str
    step: str | None
    kind: str = Field(description="statistic, reference, event, energy, step")
    severity: Literal["error", "warning"]
    signal: str | None = None
    statistic: str | None = None
    unit: str
    measured: float | None
    bound: AssessmentBound
    margin: float | None = Field(
        description="distance to the nearest bound in the measured value's unit, positive "
        "inside, negative outside; null when nothing was measured"
    )
    window_s: list[float | None] | None = None
    result: AssessmentResult
    message: str


class ResultSummary(BaseModel):
    model_config = _OPEN

    total: int
    passed: int
    failed: int = Field(description="failed assessments of severity error")
    errors: int = Field(description="assessments that could not be judged")
    warnings: int = Field(description="failed assessments of severity warning")


class TestResultDocument(BaseModel):
    """The result of a judged test run, as ``test-result.json`` in its run directory."""

    model_config = _OPEN

    format: Literal["hils-test-result/1"]
    verdict: Verdict
    run: ResultRun
    settings: dict[str, Any] = Field(description="the campaign document")
    timing: ResultTiming
    events: list[ResultEvent]
    steps: list[ResultStep]
    assessments: list[ResultAssessment]
    summary: ResultSummary


class HistoryAssessment(BaseModel):
    """One assessment of one judged run: a point of its trend."""

    id: str
    title: str
    result: AssessmentResult
    measured: float | None
    bound_min: float | None
    bound_max: float | None
    unit: str


class HistoryRun(BaseModel):
    run_id: str
    campaign_version: int | None = Field(
        description="the campaign's version the run ran: where it changes, a trend plot marks"
        " the change (GET /api/campaigns/{id}/versions); null: run before versions"
    )
    created_at: datetime
    mode: RunMode
    status: RunStatus
    verdict: Verdict
    assessments: list[HistoryAssessment]


class HistoryAssessmentInfo(BaseModel):
    """An assessment id of the campaign's history with its latest title, unit and bound (of
    the newest run that has it)."""

    id: str
    title: str
    unit: str
    bound_min: float | None
    bound_max: float | None


class CampaignHistory(BaseModel):
    campaign_id: int
    runs: list[HistoryRun] = Field(description="judged runs, newest first")
    assessments: list[HistoryAssessmentInfo] = Field(
        description="every assessment id of those runs, in the newest run's order first"
    )
