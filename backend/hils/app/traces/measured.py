"""A run against its cycle's measured reference: the paper's figure (analysis vs experiment).

The run's trace is read as ``compare.py`` reads it (``usable_columns``: a HILS run's RUNNING
rows, the measured column of ``HILS_SIGNALS``), its time taken modulo the cycle's duration and
only the first repetition kept. The reference (``hils.fielddata.reference``, on the cycle's
grid ``t_k = k dt``) is the grid of the comparison: the run is interpolated onto it.

Then the measurement's delay behind the run is estimated on ``delay_signal``
(``fielddata.delay.estimate_delay``: cross-correlation over ±2 s, sub-sample by a parabola;
default signal: of the signals compared, the first whose measured range, in its SI unit, is the
largest), the measurement is shifted by it (``measured'(t) = measured(t + delay)``, linear
interpolation) and each signal's differences ``run - measured'`` are taken over the window both
cover (``compare.difference_stats``: RMS, max |d|, mean, in % of the measured range).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hils.app.traces.compare import RunTrace, column_for, difference_stats, usable_columns
from hils.app.traces.trace_store import TIME_COLUMN
from hils.fielddata.delay import DEFAULT_MAX_LAG_S, estimate_delay
from hils.fielddata.reference import MeasuredReference


class MeasuredError(ValueError):
    """The comparison cannot be made; ``field`` names the parameter at fault."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


@dataclass
class MeasuredDifference:
    signal: str
    unit: str
    column: str
    rms_difference: float
    max_abs_difference: float
    mean_difference: float
    reference_range: float
    rms_pct_of_range: float | None
    max_pct_of_range: float | None


@dataclass
class MeasuredResult:
    delay_s: float
    delay_signal: str
    window_s: tuple[float, float]
    time_s: np.ndarray
    run: dict[str, np.ndarray]
    measured: dict[str, np.ndarray]
    signals: list[MeasuredDifference] = field(default_factory=list)


def first_repetition(cols: dict[str, np.ndarray], duration_s: float) -> dict[str, np.ndarray]:
    """The rows of the run's first cycle, its time taken modulo the cycle (so a run whose
    time does not start at a cycle boundary is put on the cycle's axis)."""
    t = cols[TIME_COLUMN]
    if not len(t) or duration_s <= 0:
        return cols
    base = np.floor(t[0] / duration_s + 1e-9) * duration_s
    keep = (t - base) <= duration_s + 1e-9
    out = {k: v[keep] for k, v in cols.items()}
    out[TIME_COLUMN] = t[keep] - base
    return out


def default_delay_signal(ref: MeasuredReference, signals: Sequence[str]) -> str:
    """The first of ``signals`` with the largest measured range (in its SI unit)."""
    best, best_range = signals[0], -1.0
    for s in signals:
        y = ref.columns[s]
        r = float(np.nanmax(y) - np.nanmin(y)) if np.isfinite(y).any() else 0.0
        if r > best_range:
            best, best_range = s, r
    return best


def compare_with_measurement(
    run: RunTrace,
    ref: MeasuredReference,
    signals: Sequence[str],
    delay_signal: str | None = None,
    max_lag_s: float = DEFAULT_MAX_LAG_S,
) -> MeasuredResult:
    """``run`` against ``ref`` for ``signals`` (module docstring)."""
    for s in signals:
        if s not in ref.columns:
            raise MeasuredError(
                "signals",
                f"{s!r} is not in the measured reference (it has: {', '.join(ref.columns)})",
            )
        if column_for(s, run.mode) not in run.columns:
            raise MeasuredError("signals", f"run {run.run_id} has no signal {s!r}")
    cols = first_repetition(usable_columns(run), float(ref.time_s[-1]))
    t_run = cols[TIME_COLUMN]
    if len(t_run) < 2:
        raise MeasuredError("run_id", f"run {run.run_id} has fewer than two samples to compare")
    t = ref.time_s
    inside = (t >= t_run[0]) & (t <= t_run[-1])
    on_run = {
        s: np.where(inside, np.interp(t, t_run, cols[column_for(s, run.mode)]), np.nan)
        for s in signals
    }
    dt = float(np.median(np.diff(t)))
    name = delay_signal or default_delay_signal(ref, signals)
    if name not in signals:
        raise MeasuredError("delay_signal", f"{name!r} is not one of the signals compared")
    delay, _corr = estimate_delay(on_run[name], ref.columns[name], dt, max_lag_s)
    shifted = {s: _shift(t, ref.columns[s], delay) for s in signals}
    lo = max(float(t_run[0]), float(t[0]) - delay)
    hi = min(float(t_run[-1]), float(t[-1]) - delay)
    window = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    if hi <= lo or np.count_nonzero(window) < 2:
        raise MeasuredError("run_id", "the run and the measurement share no time window")
    out = MeasuredResult(
        delay_s=delay,
        delay_signal=name,
        window_s=(lo, hi),
        time_s=t[window],
        run={s: v[window] for s, v in on_run.items()},
        measured={s: v[window] for s, v in shifted.items()},
    )
    for s in signals:
        st = difference_stats(out.run[s], out.measured[s])
        out.signals.append(
            MeasuredDifference(
                signal=s,
                unit=ref.units.get(s, ""),
                column=column_for(s, run.mode),
                rms_difference=st.rms_difference,
                max_abs_difference=st.max_abs_difference,
                mean_difference=st.mean_difference,
                reference_range=st.reference_range,
                rms_pct_of_range=st.rms_pct_of_range,
                max_pct_of_range=st.max_abs_pct_of_range,
            )
        )
    return out


def _shift(t: np.ndarray, y: np.ndarray, delay_s: float) -> np.ndarray:
    """``y(t + delay_s)``, linear between samples, NaN outside (and where ``y`` is NaN)."""
    q = t + delay_s
    ok = np.isfinite(y)
    if np.count_nonzero(ok) < 2:
        return np.full(t.shape, np.nan)
    out = np.interp(q, t[ok], y[ok])
    out[(q < t[0] - 1e-9) | (q > t[-1] + 1e-9)] = np.nan
    nan_at = np.interp(q, t, (~ok).astype(float))  # near a missing sample: missing
    out[nan_at > 0] = np.nan
    return out
