"""The delay of a measurement behind a computed signal, by cross-correlation.

Both series are on one uniform grid (step ``dt``). For each lag ``k`` in ``-K..K`` (``K =
round(max_lag_s / dt)``, ±2 s by default) the Pearson correlation of ``run[i]`` with
``measured[i + k]`` over the samples both have (finite in both) is computed; the lag of the
largest correlation is refined to a fraction of a sample by the parabola through it and its two
neighbours, ``k* = k + (c[k-1] - c[k+1]) / (2 (c[k-1] - 2 c[k] + c[k+1]))``, and
``delay_s = k* dt``: the measurement lags the run by ``delay_s`` (``measured(t) ~ run(t -
delay_s)``; negative: it leads). A peak at the edge of the search is not refined.
"""

from __future__ import annotations

import numpy as np

DEFAULT_MAX_LAG_S = 2.0
MIN_OVERLAP = 8  # samples both series must share at a lag


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of ``a`` and ``b`` over the samples finite in both (-inf: fewer than
    ``MIN_OVERLAP`` of them, or one of them constant)."""
    ok = np.isfinite(a) & np.isfinite(b)
    if np.count_nonzero(ok) < MIN_OVERLAP:
        return -np.inf
    x, y = a[ok] - a[ok].mean(), b[ok] - b[ok].mean()
    den = float(np.sqrt(np.dot(x, x) * np.dot(y, y)))
    return float(np.dot(x, y) / den) if den > 0 else -np.inf


def correlation_by_lag(run: np.ndarray, measured: np.ndarray, max_lag: int) -> np.ndarray:
    """``c[j]`` for lag ``k = j - max_lag`` (module docstring)."""
    n = len(run)
    out = np.full(2 * max_lag + 1, -np.inf)
    for j, k in enumerate(range(-max_lag, max_lag + 1)):
        if k >= 0:
            out[j] = correlation(run[: n - k], measured[k:])
        else:
            out[j] = correlation(run[-k:], measured[: n + k])
    return out


def estimate_delay(
    run: np.ndarray, measured: np.ndarray, dt_s: float, max_lag_s: float = DEFAULT_MAX_LAG_S
) -> tuple[float, float]:
    """(delay [s], peak correlation) of ``measured`` behind ``run`` (same grid, step ``dt_s``)."""
    run = np.asarray(run, dtype=np.float64)
    measured = np.asarray(measured, dtype=np.float64)
    max_lag = max(1, min(int(round(max_lag_s / dt_s)), len(run) - MIN_OVERLAP))
    c = correlation_by_lag(run, measured, max_lag)
    j = int(np.argmax(c))
    if not np.isfinite(c[j]):
        return 0.0, float("nan")
    frac = 0.0
    if 0 < j < len(c) - 1 and np.isfinite(c[j - 1]) and np.isfinite(c[j + 1]):
        den = c[j - 1] - 2.0 * c[j] + c[j + 1]
        if den < 0:
            frac = 0.5 * (c[j - 1] - c[j + 1]) / den
    return (j - max_lag + frac) * dt_s, float(c[j])
