"""Statistics of a sampled signal, comparison with a reference, and the pass/fail judgement.

Pure numpy on a time vector ``t`` [s] (1-D, strictly increasing) and samples ``y`` (any unit;
each result is in ``y``'s unit unless said otherwise). The signal between samples is taken as
linear (the trace's own interpolation), so the integrals are trapezoids and level crossings are
located by linear interpolation.

``window(t, y, t0, t1)``: the samples with ``t0 <= t <= t1`` (None: open on that side).

``statistic(name, t, y, ...)`` over all the samples given (window them first):

* ``max``, ``min``, ``max_abs`` (max |y|): over the samples.
* ``mean`` = integral(y dt) / (t[-1] - t[0]), the integral a trapezoid; exact for a piecewise
  linear signal. ``rms`` = sqrt(integral(y^2 dt) / (t[-1] - t[0])), the same trapezoid on y^2.
  A single sample: that sample (``mean``) or its absolute value (``rms``).
* ``final``: the last sample.
* ``time_above`` [s]: total time where ``y > level`` (``|y| > level`` with ``use_abs``) on the
  linear interpolant: an interval between samples with one end above counts from/to the
  crossing ``t_c = t_i + (t_i+1 - t_i) (level - y_i) / (y_i+1 - y_i)``. With ``use_abs`` it is
  the time above ``level`` plus the time below ``-level`` (exact on the interpolant, also when
  y passes zero between two samples); a negative level with ``use_abs``: the whole duration.
  A single sample: 0.
* ``settling_time`` [s]: time from ``t[0]`` after which ``|y - y_final|`` stays within the band
  ``tolerance * |y_final|`` (``tolerance * (max(y) - min(y))`` when
  ``|y_final| < 1e-12 * (max(y) - min(y))``), ``y_final`` the last sample; the entry into the
  band after the last sample outside it is interpolated linearly. 0 when never outside.
* ``overshoot`` [%]: by how much the response passes its final value in the direction of the
  change: ``100 (peak - final) / (final - initial)``, ``initial``/``final`` the first/last
  sample, ``peak`` = max(y) when final > initial, else min(y); 0 when it never passes the final
  value, NaN when final == initial (no change to overshoot).

Any NaN sample among those given makes the result NaN (the caller reports it as an error);
no samples at all raise ``ValueError``.

``compare(t, y, t_ref, y_ref)``: the reference linearly interpolated onto ``t`` over the overlap
``[max(t[0], t_ref[0]), min(t[-1], t_ref[-1])]`` of the two time ranges (no extrapolation);
``rms`` = time-weighted RMS of ``e = y - y_ref_i`` (trapezoid, as ``statistic("rms")``),
``max`` = max |e|, both in ``y``'s unit; ``range`` = max - min of the (piecewise linear)
reference over the overlap; ``rms_pct`` = 100 rms / range, ``max_pct`` = 100 max / range [%];
``overlap_s`` = [t0, t1] [s].

``judge(measured, minimum, maximum)``: "pass" when ``minimum <= measured <= maximum`` (bounds
inclusive, None: no bound), else "fail"; margin = min(measured - minimum, maximum - measured)
over the bounds given, in the measured unit: positive inside, 0 on a bound, negative outside.
NaN measured: ("error", None).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from hils.realtime.assessment_spec import STATISTICS

FLAT_FINAL_FRACTION = 1e-12  # |y_final| below this fraction of the range: the band uses the range

Array = npt.NDArray[np.float64]


def _arrays(t: npt.ArrayLike, y: npt.ArrayLike, what: str = "signal") -> tuple[Array, Array]:
    ta = np.asarray(t, dtype=float)
    ya = np.asarray(y, dtype=float)
    if ta.ndim != 1 or ya.shape != ta.shape:
        raise ValueError(f"{what}: t and y must be 1-D of the same length ({ta.shape}, {ya.shape})")
    if ta.size > 1 and not np.all(np.diff(ta) > 0.0):
        raise ValueError(f"{what}: t must be strictly increasing")
    return ta, ya


def window(
    t: npt.ArrayLike, y: npt.ArrayLike, t0: float | None = None, t1: float | None = None
) -> tuple[Array, Array]:
    """The samples with ``t0 <= t <= t1`` [s] (None: open on that side); may be empty."""
    ta, ya = _arrays(t, y)
    keep = np.ones(ta.shape, dtype=bool)
    if t0 is not None:
        keep &= ta >= t0
    if t1 is not None:
        keep &= ta <= t1
    return ta[keep], ya[keep]


def _trapz(y: Array, t: Array) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _time_weighted_mean(t: Array, y: Array) -> float:
    """integral(y dt) / duration (trapezoid); a single sample: that sample."""
    if t.size == 1:
        return float(y[0])
    return _trapz(y, t) / float(t[-1] - t[0])


def _time_above(t: Array, y: Array, level: float) -> float:
    """Time [s] where the linear interpolant of y is above ``level``."""
    d = y - level
    dt = np.diff(t)
    a, b = d[:-1], d[1:]
    full = (a > 0.0) & (b > 0.0)
    mixed = (a > 0.0) != (b > 0.0)
    # exactly one end above: the part of the interval on that end's side of the crossing
    part = dt[mixed] * (np.maximum(a[mixed], 0.0) + np.maximum(b[mixed], 0.0))
    part /= np.abs(a[mixed] - b[mixed])
    return float(np.sum(dt[full]) + np.sum(part))


def _settling_time(t: Array, y: Array, tolerance: float) -> float:
    final = float(y[-1])
    span = float(np.max(y) - np.min(y))
    scale = abs(final) if abs(final) >= FLAT_FINAL_FRACTION * span else span
    band = tolerance * scale
    outside = np.flatnonzero(np.abs(y - final) > band)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])  # < len - 1: the last sample is the final value, inside the band
    edge = final + band if y[k] > final else final - band
    t_in = t[k] + (t[k + 1] - t[k]) * (y[k] - edge) / (y[k] - y[k + 1])
    return float(t_in - t[0])


def _overshoot(y: Array) -> float:
    initial, final = float(y[0]), float(y[-1])
    if final == initial:
        return math.nan
    peak = float(np.max(y)) if final > initial else float(np.min(y))
    return 100.0 * (peak - final) / (final - initial)


def statistic(
    name: str,
    t: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    level: float | None = None,
    tolerance: float = 0.02,
    use_abs: bool = False,
) -> float:
    """The statistic ``name`` (one of ``STATISTICS``) of the samples given (module docstring).

    ``level`` (time_above only, y's unit), ``tolerance`` (settling_time only, a fraction in
    (0, 1)), ``use_abs`` (time_above only: |y| > level). NaN in y: NaN. No samples: ValueError.
    """
    if name not in STATISTICS:
        raise ValueError(f"unknown statistic {name!r} (one of {', '.join(STATISTICS)})")
    ta, ya = _arrays(t, y)
    if ta.size == 0:
        raise ValueError(f"{name}: empty window, no samples to compute it on")
    if name == "time_above" and (level is None or not math.isfinite(level)):
        raise ValueError("time_above needs a finite level")
    if name == "settling_time" and not 0.0 < tolerance < 1.0:
        raise ValueError(f"settling_time: tolerance must be in (0, 1) (got {tolerance!r})")
    if np.isnan(ya).any():
        return math.nan
    if name == "max":
        return float(np.max(ya))
    if name == "min":
        return float(np.min(ya))
    if name == "max_abs":
        return float(np.max(np.abs(ya)))
    if name == "mean":
        return _time_weighted_mean(ta, ya)
    if name == "rms":
        return math.sqrt(_time_weighted_mean(ta, ya * ya))
    if name == "final":
        return float(ya[-1])
    if name == "time_above":
        assert level is not None
        if not use_abs:
            return _time_above(ta, ya, level)
        if level < 0.0:
            return float(ta[-1] - ta[0])
        return _time_above(ta, ya, level) + _time_above(ta, -ya, level)
    if name == "settling_time":
        return _settling_time(ta, ya, tolerance)
    return _overshoot(ya)


def compare(
    t: npt.ArrayLike, y: npt.ArrayLike, t_ref: npt.ArrayLike, y_ref: npt.ArrayLike
) -> dict[str, float | list[float]]:
    """y against a reference over the overlap of their time ranges (module docstring).

    Returns {"rms_pct", "max_pct" [%], "range", "rms", "max" [y's unit], "overlap_s" [t0, t1]}.
    ValueError when fewer than 2 samples of y are in the overlap or the reference is flat there.
    """
    ta, ya = _arrays(t, y)
    tr, yr = _arrays(t_ref, y_ref, "reference")
    if ta.size == 0 or tr.size == 0:
        raise ValueError("compare: the signal and the reference need samples")
    o0, o1 = max(ta[0], tr[0]), min(ta[-1], tr[-1])
    keep = (ta >= o0) & (ta <= o1)
    if int(np.count_nonzero(keep)) < 2:
        raise ValueError(
            f"compare: fewer than 2 samples in the overlap of the signal "
            f"[{ta[0]:g}, {ta[-1]:g}] s and the reference [{tr[0]:g}, {tr[-1]:g}] s"
        )
    ts, ys = ta[keep], ya[keep]
    yi = np.interp(ts, tr, yr)
    inside = yr[(tr >= o0) & (tr <= o1)]
    ends = np.interp([o0, o1], tr, yr)
    ref_over = np.concatenate([inside, ends])
    span = float(np.max(ref_over) - np.min(ref_over))
    if span == 0.0:
        raise ValueError("compare: the reference is constant over the overlap (range 0)")
    e = ys - yi
    rms = math.sqrt(_time_weighted_mean(ts, e * e))
    worst = float(np.max(np.abs(e)))
    return {
        "rms_pct": 100.0 * rms / span,
        "max_pct": 100.0 * worst / span,
        "range": span,
        "overlap_s": [float(o0), float(o1)],
        "rms": rms,
        "max": worst,
    }


def judge(
    measured: float, minimum: float | None, maximum: float | None
) -> tuple[str, float | None]:
    """("pass" | "fail", margin) against the inclusive bounds given; NaN: ("error", None)."""
    if minimum is None and maximum is None:
        raise ValueError("judge: at least one bound (minimum or maximum) is needed")
    if math.isnan(measured):
        return "error", None
    margins = []
    if minimum is not None:
        margins.append(measured - minimum)
    if maximum is not None:
        margins.append(maximum - measured)
    margin = float(min(margins))
    return ("pass" if margin >= 0.0 else "fail"), margin
