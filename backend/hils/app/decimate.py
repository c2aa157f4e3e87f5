"""Min/max decimation of a trace for plotting: at most ``max_points`` per signal, peaks kept.

The samples of the window ``t0 <= time_s <= t1`` are cut into buckets of ``k`` consecutive
samples (``k`` = ceil(n / (max_points // 2)); the last bucket may be shorter). Each bucket gives
two points on a time axis shared by all signals: the time of its first sample and the time of its
last sample. At those two points each signal carries its bucket's minimum and maximum, in the
order they occur (the minimum first if it came first). So every sample's value lies inside the
drawn envelope, every peak is drawn at its exact value, and its time is off by at most one
bucket (``bucket_s``). A window with at most ``max_points`` samples is returned as is.

NaN samples are ignored for the choice of the extremes; a bucket that is all NaN draws NaN.
Vectorized: per signal one reshape to (buckets, k) and an argmin/argmax along the rows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

MIN_POINTS = 4  # two buckets: anything less draws no envelope
MAX_POINTS = 100_000  # a browser plot has no use for more


@dataclass(frozen=True)
class Decimated:
    """The decimated window: ``time_s`` and each signal, all of the same length."""

    time_s: np.ndarray
    signals: dict[str, np.ndarray]
    samples_in_window: int  # samples of the trace between t0 and t1
    bucket_samples: int  # k; 1 when the window was returned as is
    decimated: bool


def window_slice(time_s: np.ndarray, t0: float | None, t1: float | None) -> slice:
    """Index range of the samples with ``t0 <= time_s <= t1`` (time_s ascending; None: open)."""
    i0 = 0 if t0 is None else int(np.searchsorted(time_s, t0, side="left"))
    i1 = len(time_s) if t1 is None else int(np.searchsorted(time_s, t1, side="right"))
    return slice(i0, max(i0, i1))


def minmax_positions(x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """For buckets of ``k`` consecutive samples of ``x``: the index of each bucket's first
    extreme and of its second one (min and max in order of occurrence)."""
    n = len(x)
    n_full = n // k
    starts = np.arange(0, n, k)
    lo = np.empty(len(starts), dtype=np.int64)
    hi = np.empty(len(starts), dtype=np.int64)
    if n_full:
        block = x[: n_full * k].reshape(n_full, k)
        lo[:n_full], hi[:n_full] = _arg_extremes(block)
    if n_full < len(starts):
        tail = x[n_full * k :].reshape(1, -1)
        lo[n_full:], hi[n_full:] = _arg_extremes(tail)
    lo += starts
    hi += starts
    return np.minimum(lo, hi), np.maximum(lo, hi)


def _arg_extremes(block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nan = np.isnan(block)
    if nan.any():
        i_min = np.where(nan, np.inf, block).argmin(axis=1)
        i_max = np.where(nan, -np.inf, block).argmax(axis=1)
    else:
        i_min = block.argmin(axis=1)
        i_max = block.argmax(axis=1)
    return i_min, i_max


def decimate_minmax(
    time_s: np.ndarray,
    signals: Mapping[str, np.ndarray],
    max_points: int,
    t0: float | None = None,
    t1: float | None = None,
) -> Decimated:
    """Decimate ``signals`` (each aligned with ``time_s``) over ``t0..t1`` to <= max_points."""
    if not MIN_POINTS <= max_points <= MAX_POINTS:
        raise ValueError(f"max_points must be between {MIN_POINTS} and {MAX_POINTS}")
    if t0 is not None and t1 is not None and t1 < t0:
        raise ValueError("t1 must not be before t0")
    time_s = np.asarray(time_s, dtype=np.float64)
    w = window_slice(time_s, t0, t1)
    t = time_s[w]
    n = len(t)
    if n <= max_points:
        cut = {name: np.asarray(x, dtype=np.float64)[w] for name, x in signals.items()}
        return Decimated(t.copy(), cut, n, 1, False)
    n_buckets = max_points // 2
    k = -(-n // n_buckets)
    starts = np.arange(0, n, k)
    ends = np.minimum(starts + k, n) - 1
    t_out = np.empty(2 * len(starts))
    t_out[0::2] = t[starts]
    t_out[1::2] = t[ends]
    out: dict[str, np.ndarray] = {}
    for name, x in signals.items():
        xw = np.asarray(x, dtype=np.float64)[w]
        first, second = minmax_positions(xw, k)
        y = np.empty(2 * len(starts))
        y[0::2] = xw[first]
        y[1::2] = xw[second]
        out[name] = y
    return Decimated(t_out, out, n, k, True)
