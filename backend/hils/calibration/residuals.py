"""The residual vector of a calibration: simulated minus measured over the window.

For each compared signal i (weight ``w_i``) and each reference sample time ``t_k`` of the
window ``[a, b]``::

    r_ik = w_i * (sim_i(t_k) - meas_i(t_k + delay)) / range_i

``meas_i(t + delay)``: the reference interpolated linearly at the shifted time (the measurement
lags the model by ``delay`` [s]); samples where it is NaN (not measured, or shifted outside the
reference) are dropped, once, so every evaluation has the same residuals. ``range_i`` is the
measured range (max - min) of those samples: each signal counts in % of its own swing, whatever
its unit. ``sim_i(t_k)``: the simulation's trace interpolated at ``t_k``. The cost is
``0.5 * sum r^2``; the RMS of signal i in % of its range is ``100 * rms(r_i) / w_i``.

A simulation that failed (diverged, a model error at these values) gets ``FAILED_RESIDUAL``
(in units of the range) at every sample: far worse than any run, so the optimizer steps back.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .calibration_check import CheckedCalibration

FAILED_RESIDUAL = 10.0  # a failed simulation's residual at every sample [range]


@dataclass(frozen=True, eq=False)
class ResidualModel:
    """What each evaluation is compared with.

    Attributes:
        times_s: (m,) the window's reference sample times t_k [s] (the simulation is sampled
            at these).
        signals: the compared signals, in document order.
        measured: signal -> (m,) meas_i(t_k + delay) in SI (NaN: dropped).
        keep: signal -> (m,) bool, the samples that count.
        ranges: signal -> range_i [the signal's unit].
        weights: signal -> w_i.
        units: signal -> unit token.
        delay_s: the delay used [s].
    """

    times_s: np.ndarray
    signals: tuple[str, ...]
    measured: dict[str, np.ndarray]
    keep: dict[str, np.ndarray]
    ranges: dict[str, float]
    weights: dict[str, float]
    units: dict[str, str]
    delay_s: float

    @property
    def size(self) -> int:
        return int(sum(int(self.keep[s].sum()) for s in self.signals))

    def residuals(self, sim: Mapping[str, np.ndarray] | None) -> np.ndarray:
        """r over every signal (concatenated in document order); ``sim``: signal -> (m,) at
        ``times_s``, or None for a failed simulation."""
        if sim is None:
            return np.full(self.size, FAILED_RESIDUAL)
        parts = []
        for s in self.signals:
            k = self.keep[s]
            x = np.asarray(sim[s], dtype=np.float64)[k]
            r = self.weights[s] * (x - self.measured[s][k]) / self.ranges[s]
            parts.append(np.where(np.isfinite(r), r, FAILED_RESIDUAL))
        return np.concatenate(parts)

    def rms_pct(self, r: np.ndarray) -> dict[str, float]:
        """Per signal: RMS of (sim - meas) in % of its measured range."""
        out, i = {}, 0
        for s in self.signals:
            n = int(self.keep[s].sum())
            part = r[i : i + n] / self.weights[s]
            out[s] = float(100.0 * np.sqrt(np.mean(part**2))) if n else float("nan")
            i += n
        return out


def measured_at(t: np.ndarray, ref_t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The reference interpolated at ``t`` (NaN outside it or next to a NaN sample)."""
    y = np.interp(t, ref_t, values, left=np.nan, right=np.nan)
    return np.asarray(y, dtype=np.float64)


def residual_model(checked: CheckedCalibration, delay_s: float) -> ResidualModel:
    """The comparison of ``checked`` with the measurement shifted by ``delay_s``."""
    ref = checked.reference
    a, b = checked.window_s
    t = ref.time_s[(ref.time_s >= a) & (ref.time_s <= b)].astype(np.float64)
    measured, keep, ranges = {}, {}, {}
    for s in checked.spec.signals:
        y = measured_at(t + delay_s, ref.time_s, ref.columns[s.name])
        k = np.isfinite(y)
        span = float(np.ptp(y[k])) if k.sum() > 1 else 0.0
        measured[s.name], keep[s.name] = y, k
        ranges[s.name] = span if span > 0.0 else 1.0
    return ResidualModel(
        times_s=t,
        signals=tuple(s.name for s in checked.spec.signals),
        measured=measured,
        keep=keep,
        ranges=ranges,
        weights={s.name: s.weight for s in checked.spec.signals},
        units={s.name: ref.units.get(s.name, "") for s in checked.spec.signals},
        delay_s=float(delay_s),
    )
