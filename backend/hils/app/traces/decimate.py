"""Min/max decimation for plotting: at most ``max_points`` per signal, peaks kept. The one
implementation behind the run traces (``GET /api/runs/{id}/trace``) and the cycle preview
(``GET /api/cycles/{name}/preview``, ``catalog.cycle_preview``).

The samples of the window ``t0 <= time_s <= t1`` are cut into buckets of consecutive samples.
Each bucket gives two points on a time axis shared by all signals: the time of its first sample
and the time of its last sample. At those two points each signal carries its bucket's minimum
and maximum, in the order they occur (the minimum first if it came first). So every sample's
value lies inside the drawn envelope, every peak is drawn at its exact value, and its time is
off by at most one bucket (``bucket_s``). A window with at most ``max_points`` samples is
returned as is.

How the window is cut (``decimate_minmax(..., exact_count=)``), the one difference between the
two users:

- ``exact_count=False`` (the run traces): buckets of ``k`` samples, ``k = ceil(n / (max_points
  // 2))``, the last one shorter; so the bucket length is one number (``bucket_samples``, the
  time resolution the trace answer states) and there may be fewer than ``max_points`` points.
  ``max_points`` is at least ``MIN_POINTS``.
- ``exact_count=True`` (the cycle preview): exactly ``max_points // 2`` buckets, edges
  ``linspace(0, n, buckets + 1)`` (lengths differ by at most one sample), so a decimated
  answer has exactly ``2 * (max_points // 2)`` points. ``max_points`` may be 2 (one bucket).

NaN samples are ignored for the choice of the extremes; a bucket that is all NaN draws NaN.
Vectorized: per signal one reshape to (buckets, k) (``minmax_positions``) or, for buckets of
unequal length, one gather padded with NaN (``bucket_positions``), and an argmin/argmax along
the rows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

MIN_POINTS = 4  # two buckets: anything less draws no envelope
MIN_POINTS_EXACT = 2  # exact_count (the cycle preview): one bucket is an answer too
MAX_POINTS = 100_000  # a browser plot has no use for more


@dataclass(frozen=True)
class Decimated:
    """The decimated window: ``time_s`` and each signal, all of the same length."""

    time_s: np.ndarray
    signals: dict[str, np.ndarray]
    samples_in_window: int  # samples of the trace between t0 and t1
    bucket_samples: int  # k (exact_count: the longest bucket); 1 when returned as is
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


def bucket_positions(x: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """As ``minmax_positions`` for buckets of any lengths: bucket ``b`` holds the samples
    ``starts[b]`` to ``starts[b + 1] - 1`` (the last one up to the end of ``x``); ``starts``
    ascending from 0. The buckets are gathered into rows padded with NaN (never an extreme)."""
    n = len(x)
    ends = np.append(starts[1:], n)
    width = int((ends - starts).max())
    idx = starts[:, None] + np.arange(width)
    block = np.where(idx < ends[:, None], x[np.minimum(idx, n - 1)], np.nan)
    lo, hi = _arg_extremes(block)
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
    *,
    exact_count: bool = False,
) -> Decimated:
    """Decimate ``signals`` (each aligned with ``time_s``) over ``t0..t1`` to <= max_points.

    ``exact_count``: exactly ``max_points // 2`` buckets of near-equal length instead of
    buckets of one length ``k`` (see the module's docstring)."""
    low = MIN_POINTS_EXACT if exact_count else MIN_POINTS
    if not low <= max_points <= MAX_POINTS:
        raise ValueError(f"max_points must be between {low} and {MAX_POINTS}")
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
    if exact_count:
        starts = np.linspace(0, n, n_buckets + 1).astype(np.int64)[:-1]
        ends = np.append(starts[1:], n) - 1
        k = int((ends + 1 - starts).max())
    else:
        k = -(-n // n_buckets)
        starts = np.arange(0, n, k)
        ends = np.minimum(starts + k, n) - 1
    t_out = np.empty(2 * len(starts))
    t_out[0::2] = t[starts]
    t_out[1::2] = t[ends]
    out: dict[str, np.ndarray] = {}
    for name, x in signals.items():
        xw = np.asarray(x, dtype=np.float64)[w]
        if exact_count:
            first, second = bucket_positions(xw, starts)
        else:
            first, second = minmax_positions(xw, k)
        y = np.empty(2 * len(starts))
        y[0::2] = xw[first]
        y[1::2] = xw[second]
        out[name] = y
    return Decimated(t_out, out, n, k, True)
