"""Calibrations: the REST bodies and answers of ``routes.calibrations``.

The body of POST is ``{"document": {...}}``: the calibration document of
``hils.calibration.calibration_spec`` as JSON (sections ``calibration``, ``parameters``,
``signals``); every error is answered at ``["body", "document", ...its field]``.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from .text import check_document

CalibrationStatus = Literal["queued", "running", "done", "failed", "cancelled", "interrupted"]


class CalibrationParameter(BaseModel):
    """A declared key of a machine: what a calibration may fit, and its value now."""

    key: str
    unit: str
    description: str
    min: float | None = Field(description="the declared minimum [unit] (null: unbounded)")
    max: float | None = Field(description="the declared maximum [unit] (null: unbounded)")
    value: float = Field(description="the machine file's value (else the declared default)")


class CalibrationDocument(BaseModel):
    """Body of POST /api/calibrations."""

    model_config = ConfigDict(extra="forbid")

    document: dict[str, Any] = Field(
        description="the calibration document (calibration, parameters, signals)"
    )

    @field_validator("document")
    @classmethod
    def _doc(cls, v: dict[str, Any]) -> dict[str, Any]:
        check_document({"document": v})  # FieldError at ["body", "document", ...]
        return v


class CalibrationProgress(BaseModel):
    evaluations: int = Field(description="simulations run so far")
    max_evaluations: int
    iteration: int = Field(description="Jacobians (least squares) or generations (evolution)")
    cost: float | None = Field(description="0.5 sum r^2 of the last evaluation")
    best_cost: float | None
    elapsed_s: float


class FittedParameterPublic(BaseModel):
    key: str
    unit: str
    initial: float
    fitted: float
    std: float | None = Field(description="standard error [unit] (null: not identifiable)")
    ci_low: float | None = Field(description="approximate 95 % interval [unit]")
    ci_high: float | None
    at_bound: bool


class SignalResidual(BaseModel):
    signal: str
    unit: str
    weight: float
    rms_before_pct: float | None = Field(description="RMS of sim - meas in % of its range")
    rms_after_pct: float | None


class CalibrationResult(BaseModel):
    parameters: list[FittedParameterPublic]
    signals: list[SignalResidual]
    cost_before: float
    cost_after: float
    evaluations: int
    delay_s: float = Field(description="the measurement's delay behind the model [s]")
    machine_written: str | None = Field(description="the new machine's name (null: none)")
    correlation: list[list[float | None]]


class CalibrationSummary(BaseModel):
    id: int
    name: str
    machine: str
    cycle: str
    status: CalibrationStatus
    created_by: str | None
    created_at: datetime
    ended_at: datetime | None


class Calibration(BaseModel):
    id: int
    name: str
    machine: str
    cycle: str
    status: CalibrationStatus
    document: dict[str, Any]
    error: str | None
    created_by: str | None
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    progress: CalibrationProgress
    result: CalibrationResult | None


class CalibrationOverlay(BaseModel):
    """The window's signals, min/max-decimated on one time axis (``app/traces/decimate.py``)."""

    time_s: list[float]
    units: dict[str, str]
    measured: dict[str, list[float | None]]
    before: dict[str, list[float | None]]
    after: dict[str, list[float | None]]
