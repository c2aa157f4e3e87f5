"""Measured logs uploaded for import as duty cycles, their previews, and the comparison of a
run with its cycle's measured reference (``routes/cycle_imports.py``, ``routes/measured.py``)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from .text import SafeText


class LogChannel(BaseModel):
    name: str
    unit: str = Field(description="the unit the log gives ('' when it gives none)")
    samples: int
    rate_hz: float = Field(description="1 / the median sample interval [Hz]")
    start_s: float = Field(description="first sample time on the log's axis [s]")
    end_s: float
    min: float | None = Field(description="smallest finite value (None: no finite sample)")
    max: float | None


class LogUpload(BaseModel):
    id: str = Field(description="32 hex digits, random")
    filename: str
    format: Literal["mf4", "csv", "parquet"]
    size_bytes: int
    sha256: str
    duration_s: float = Field(description="last sample time minus first over all channels [s]")
    time_channel: str | None = Field(
        None,
        description="CSV/Parquet: the column read as the time axis (not among the channels: "
        "the mapping's source.time_channel); null for MF4 (each channel's own master)",
    )
    channels: list[LogChannel]


class PreviewRequest(BaseModel):
    mapping: dict[str, Any] = Field(description="the mapping document (hils.fielddata.mapping)")
    max_points: int = Field(1000, ge=2, le=20000)


class BridgedGapPublic(BaseModel):
    channel: str
    start_s: float = Field(description="cycle time [s]")
    end_s: float


class PreviewSeries(BaseModel):
    time_s: list[float]
    columns: dict[str, list[float]]


class ReferenceSeries(BaseModel):
    time_s: list[float]
    columns: dict[str, list[float | None]]
    units: dict[str, str]


class ImportPreview(BaseModel):
    duration_s: float
    sample_period_s: float
    rows: int
    cycle: PreviewSeries
    reference: ReferenceSeries
    bridged_gaps: list[BridgedGapPublic]
    warnings: list[str]


class SaveRequest(BaseModel):
    name: SafeText = Field(max_length=64, description="the new cycle's name")
    mapping: dict[str, Any]
    title: SafeText | None = Field(None, max_length=200)


class MeasuredReferenceTrace(BaseModel):
    cycle: str
    source_file: str
    time_s: list[float]
    columns: dict[str, list[float | None]]
    units: dict[str, str]


class MeasuredSignal(BaseModel):
    signal: str
    unit: str
    column: str = Field(description="the run's column compared (a HILS run's measured speed)")
    rms_difference: float | None
    max_abs_difference: float | None
    mean_difference: float | None
    reference_range: float | None = Field(description="max - min of the measurement (window)")
    rms_pct_of_range: float | None
    max_pct_of_range: float | None


class MeasuredComparison(BaseModel):
    run_id: str
    cycle: str
    source_file: str
    delay_s: float = Field(description="the measurement's delay behind the run [s]")
    delay_signal: str
    window_s: tuple[float, float] = Field(description="common window, cycle time [s]")
    signals: list[MeasuredSignal]
    time_s: list[float]
    run: dict[str, list[float | None]]
    measured: dict[str, list[float | None]] = Field(description="shifted by delay_s")
