"""Approximate confidence intervals of fitted parameters from the Jacobian at the solution.

Linearized least squares: with ``J`` (m x n) the Jacobian of the residuals with respect to the
parameters [1/unit] and ``r`` (m) the residuals at the solution::

    s^2 = SSR / (m - n),   SSR = sum r^2          (the residual variance)
    cov = s^2 (J^T J)^-1                          [unit^2]
    std_j = sqrt(cov_jj),  CI_95 = x_j -/+ t_{0.975, m-n} std_j,
    corr_jk = cov_jk / (std_j std_k)

These are exact for a linear model with independent Gaussian errors of equal variance. For a
simulation they are a linearization, and the residuals of neighbouring samples of a measured
log are correlated (the model error and filtered sensor noise are smooth in time): the
effective number of independent samples is smaller than m, so these intervals are
*optimistic* (too narrow) there. A ``J^T J`` that is singular (a parameter the signals do not
see, two that act alike) gives no intervals (None): the parameters are not identifiable from
these signals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_CONDITION = 1e14  # J^T J more ill-conditioned than this: not identifiable


@dataclass(frozen=True)
class ParameterStatistics:
    """std (n), the 95 % half-widths (n), the correlation (n x n); None where undefined."""

    std: list[float | None]
    half_width_95: list[float | None]
    correlation: list[list[float | None]]
    residual_variance: float
    degrees_of_freedom: int


def parameter_statistics(jacobian: np.ndarray, residuals: np.ndarray) -> ParameterStatistics:
    """The statistics of the fit whose Jacobian [1/unit] and residuals are given."""
    from scipy.stats import t as student_t

    j = np.asarray(jacobian, dtype=np.float64)
    r = np.asarray(residuals, dtype=np.float64)
    m, n = j.shape
    dof = m - n
    s2 = float(r @ r) / dof if dof > 0 else float("nan")
    none_corr: list[list[float | None]] = [[None] * n for _ in range(n)]
    jtj = j.T @ j
    if dof <= 0 or not np.all(np.isfinite(jtj)) or np.linalg.cond(jtj) > MAX_CONDITION:
        return ParameterStatistics([None] * n, [None] * n, none_corr, s2, dof)
    cov = s2 * np.linalg.inv(jtj)
    var = np.diag(cov)
    if np.any(var <= 0.0):
        return ParameterStatistics([None] * n, [None] * n, none_corr, s2, dof)
    std = np.sqrt(var)
    t95 = float(student_t.ppf(0.975, dof))
    corr = cov / np.outer(std, std)
    return ParameterStatistics(
        std=[float(x) for x in std],
        half_width_95=[float(t95 * x) for x in std],
        correlation=[[float(x) for x in row] for row in corr],
        residual_variance=s2,
        degrees_of_freedom=dof,
    )
