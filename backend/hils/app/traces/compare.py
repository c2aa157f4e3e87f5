"""Comparing runs: aligned in time, per-signal RMS and maximum differences.

The first run is the reference. Every other run is linearly interpolated onto the reference's
time grid (``time_s``) over the interval all runs cover, and for each signal::

    d = other(t_ref) - reference(t_ref)        over the common interval
    rms_difference = sqrt(mean(d^2)), max_abs_difference = max |d|, mean_difference = mean(d)
    reference_range = max(reference) - min(reference)   (same interval)
    *_pct_of_range = 100 * difference / reference_range  (None when the range is 0)

Signals are named as in simulation traces; a HILS run reads some of them from its measured
column (``HILS_SIGNALS``: the speed the bench's resolver measured, as in the paper's accuracy
figure, Fig. 12), the others under the same name. A HILS run is compared over its rows in the
RUNNING state only (``run_state == 2``: the arming and stop-ramp rows have no cycle time).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hils.app.traces.trace_store import TIME_COLUMN

DEFAULT_SIGNALS = ("motor_speed_rad_per_s", "shaft_torque_Nm")  # the paper's accuracy figure
HILS_SIGNALS: dict[str, str] = {"motor_speed_rad_per_s": "speed_measured_rad_per_s"}
RUN_STATE_COLUMN = "run_state"
RUNNING_STATE = 2


class CompareError(ValueError):
    """The runs cannot be compared; ``field`` names the parameter at fault."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


@dataclass(frozen=True)
class RunTrace:
    """One run's columns (``time_s`` included) and its mode ("hils" or "simulation")."""

    run_id: str
    mode: str
    columns: Mapping[str, np.ndarray]


@dataclass
class SignalDifference:
    signal: str
    run_id: str
    column: str  # the column read in that run
    reference_column: str
    rms_difference: float
    max_abs_difference: float
    mean_difference: float
    reference_range: float
    rms_pct_of_range: float | None
    max_abs_pct_of_range: float | None

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class Comparison:
    reference_run_id: str
    run_ids: list[str]
    signals: list[str]
    t_start_s: float
    t_end_s: float
    samples: int
    differences: list[SignalDifference] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["differences"] = [x.as_dict() for x in self.differences]
        return d


def column_for(signal: str, mode: str) -> str:
    """The column of a run of ``mode`` that holds ``signal``."""
    return HILS_SIGNALS.get(signal, signal) if mode == "hils" else signal


def columns_needed(signals: Sequence[str], mode: str) -> list[str]:
    """Columns to read from a run of ``mode`` to compare ``signals``."""
    cols = [TIME_COLUMN] + [column_for(s, mode) for s in signals]
    if mode == "hils":
        cols.append(RUN_STATE_COLUMN)
    return list(dict.fromkeys(cols))


def usable_columns(run: RunTrace) -> dict[str, np.ndarray]:
    """The run's columns limited to running rows (HILS) and finite, ascending times."""
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in run.columns.items()}
    keep = np.isfinite(cols[TIME_COLUMN])
    if run.mode == "hils" and RUN_STATE_COLUMN in cols:
        keep &= cols[RUN_STATE_COLUMN] == RUNNING_STATE
    cols = {k: v[keep] for k, v in cols.items()}
    t = cols[TIME_COLUMN]
    if len(t) > 1 and np.any(np.diff(t) <= 0):  # repeated times: keep the first of each
        _, first = np.unique(t, return_index=True)
        cols = {k: v[first] for k, v in cols.items()}
    return cols


@dataclass(frozen=True)
class DifferenceStats:
    """``y - y_ref`` over one window (the module docstring's formulas; NaN samples left out)."""

    rms_difference: float
    max_abs_difference: float
    mean_difference: float
    reference_range: float
    rms_pct_of_range: float | None
    max_abs_pct_of_range: float | None


def difference_stats(y: np.ndarray, y_ref: np.ndarray) -> DifferenceStats:
    """The differences of ``y`` from ``y_ref`` (same samples) and the reference's range."""
    span = float(np.nanmax(y_ref) - np.nanmin(y_ref)) if len(y_ref) else 0.0
    d = y - y_ref
    rms = float(np.sqrt(np.nanmean(d**2)))
    peak = float(np.nanmax(np.abs(d)))
    return DifferenceStats(
        rms_difference=rms,
        max_abs_difference=peak,
        mean_difference=float(np.nanmean(d)),
        reference_range=span,
        rms_pct_of_range=100.0 * rms / span if span > 0 else None,
        max_abs_pct_of_range=100.0 * peak / span if span > 0 else None,
    )


def compare_runs(runs: Sequence[RunTrace], signals: Sequence[str] = DEFAULT_SIGNALS) -> Comparison:
    """Compare ``runs[1:]`` with ``runs[0]`` (see the module docstring)."""
    if len(runs) < 2:
        raise CompareError("ids", "give at least two runs")
    if not signals:
        raise CompareError("signals", "give at least one signal")
    usable = []
    for run in runs:
        for s in signals:
            if column_for(s, run.mode) not in run.columns:
                raise CompareError("signals", f"run {run.run_id} has no signal {s!r}")
        cols = usable_columns(run)
        if len(cols[TIME_COLUMN]) < 2:
            raise CompareError("ids", f"run {run.run_id} has fewer than two samples to compare")
        usable.append(cols)
    t_start = max(float(c[TIME_COLUMN][0]) for c in usable)
    t_end = min(float(c[TIME_COLUMN][-1]) for c in usable)
    ref_run, ref = runs[0], usable[0]
    t_ref = ref[TIME_COLUMN]
    on = (t_ref >= t_start) & (t_ref <= t_end)
    if t_end <= t_start or not on.any():
        raise CompareError("ids", "the runs share no time interval")
    t = t_ref[on]
    out = Comparison(
        ref_run.run_id, [r.run_id for r in runs], list(signals), t_start, t_end, int(len(t))
    )
    for s in signals:
        ref_col = column_for(s, ref_run.mode)
        y_ref = ref[ref_col][on]
        for run, cols in zip(runs[1:], usable[1:], strict=True):
            col = column_for(s, run.mode)
            y = np.interp(t, cols[TIME_COLUMN], cols[col])
            stats = difference_stats(y, y_ref)
            out.differences.append(
                SignalDifference(
                    signal=s,
                    run_id=run.run_id,
                    column=col,
                    reference_column=ref_col,
                    **stats.__dict__,
                )
            )
    return out
