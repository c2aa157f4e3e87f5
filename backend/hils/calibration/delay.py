"""The measurement's delay behind the model, by cross-correlation on the initial model.

Over the window's reference sample times ``t_k`` (period ``T``), for each candidate lag
``d = j T`` with ``|d| <= max_lag_s``, each signal's normalized correlation::

    rho_i(d) = sum_k x_ik y_ik(d) / sqrt(sum x_ik^2 sum y_ik(d)^2),
    x = sim_i(t_k) - mean,  y(d) = meas_i(t_k + d) - mean     (only samples where y is finite)

and ``score(d) = sum_i w_i rho_i(d) / sum_i w_i``. The delay is the maximizing lag, to one
reference sample period: no sub-sample refinement, because the initial model is not the
machine, and the peak's shape is skewed by that mismatch (the vertex of a parabola through the
three best scores was 1.4 ms off a 100 ms delay in tests/integration/test_calibration_recovery.py,
enough to bias a hose loss coefficient by a sixth), while a delay on the sample grid also
compares each measured sample itself rather than an interpolation between two noisy ones.
Positive: the measurement shows an event ``d`` seconds after the model does. A delay known
better (a logger's documented latency) is given as a number instead.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hils.fielddata.delay import correlation

from .calibration_check import CheckedCalibration
from .residuals import measured_at

MAX_LAG_S = 1.0  # lags searched: at most this [s], and at most a quarter of the window


def _score(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson correlation (``fielddata.delay.correlation``); -1 where it is undefined."""
    rho = correlation(x, y)
    return rho if np.isfinite(rho) else -1.0


def estimate_delay(
    checked: CheckedCalibration, sim: Mapping[str, np.ndarray], times_s: np.ndarray
) -> float:
    """The delay [s] of the measurement behind ``sim`` (signal -> values at ``times_s``)."""
    ref = checked.reference
    t = np.asarray(times_s, dtype=np.float64)
    period = float(np.median(np.diff(ref.time_s)))
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    n_lags = int(min(MAX_LAG_S, span / 4.0) / period)
    lags = np.arange(-n_lags, n_lags + 1) * period
    weights = {s.name: s.weight for s in checked.spec.signals}
    total = sum(weights.values())
    scores = np.array(
        [
            sum(
                w * _score(np.asarray(sim[name]), measured_at(t + d, ref.time_s, ref.columns[name]))
                for name, w in weights.items()
            )
            / total
            for d in lags
        ]
    )
    return float(lags[int(np.argmax(scores))])
