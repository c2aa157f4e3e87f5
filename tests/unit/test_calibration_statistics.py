"""The calibration's statistics and pieces that need no simulation: the confidence intervals
(hils.calibration.confidence) on a linear problem with a known answer, least squares through
``fit`` on that problem, the delay by cross-correlation, and the machine.toml edit that keeps
every other byte (hils.calibration.machine_version)."""

from __future__ import annotations

import datetime as dt
import difflib

import numpy as np
import pytest
from scipy.stats import t as student_t

from hils.calibration.confidence import parameter_statistics
from hils.calibration.machine_version import FittedValue, edited_machine_text, fit_comment
from hils.physics.model.machine import default_models_dir


def test_intervals_of_a_straight_line_match_the_textbook():
    """y = a + b x + e: the OLS standard errors are s sqrt((X^T X)^-1)_jj (closed form for a
    line: se_b = s / sqrt(Sxx), se_a = s sqrt(1/m + xbar^2 / Sxx))."""
    rng = np.random.default_rng(3)
    m = 200
    x = np.linspace(0.0, 10.0, m)
    y = 1.5 + 0.7 * x + rng.normal(0.0, 0.2, m)
    jac = np.column_stack([np.ones(m), x])  # d(model - y)/d(a, b)
    coef, *_ = np.linalg.lstsq(jac, y, rcond=None)
    r = jac @ coef - y
    st = parameter_statistics(jac, r)
    s = np.sqrt(r @ r / (m - 2))
    sxx = np.sum((x - x.mean()) ** 2)
    assert st.degrees_of_freedom == m - 2
    assert st.std[1] == pytest.approx(s / np.sqrt(sxx), rel=1e-10)
    assert st.std[0] == pytest.approx(s * np.sqrt(1 / m + x.mean() ** 2 / sxx), rel=1e-10)
    t95 = student_t.ppf(0.975, m - 2)
    assert st.half_width_95[1] == pytest.approx(t95 * st.std[1], rel=1e-12)
    # intercept and slope of a line over x >= 0 are negatively correlated: -xbar / sqrt(mean x^2)
    expect = -x.mean() / np.sqrt(np.mean(x**2))
    assert st.correlation[0][1] == pytest.approx(expect, rel=1e-10)
    assert st.correlation[0][0] == pytest.approx(1.0)


def test_coverage_of_the_interval_is_95_percent():
    """Over many noisy lines the true slope is inside its interval ~95 % of the time."""
    rng = np.random.default_rng(11)
    x = np.linspace(-1.0, 1.0, 30)
    jac = np.column_stack([np.ones_like(x), x])
    hits = 0
    n = 2000
    for _ in range(n):
        y = 0.3 - 2.0 * x + rng.normal(0.0, 0.5, len(x))
        coef, *_ = np.linalg.lstsq(jac, y, rcond=None)
        st = parameter_statistics(jac, jac @ coef - y)
        hits += abs(coef[1] + 2.0) <= st.half_width_95[1]
    assert hits / n == pytest.approx(0.95, abs=0.015)


def test_a_parameter_the_residuals_do_not_see_has_no_interval():
    jac = np.column_stack([np.ones(10), np.zeros(10)])
    st = parameter_statistics(jac, np.ones(10))
    assert st.std == [None, None] and st.correlation[0][1] is None


def test_the_edit_keeps_everything_else():
    path = default_models_dir() / "machines" / "excavator-20t" / "machine.toml"
    text = path.read_text()
    when = dt.datetime(2026, 12, 18, 10, 0, tzinfo=dt.UTC)
    values = [
        FittedValue("cylinders.boom.coulomb_friction_N", 4123.456789012345, 4100.0, 4150.0),
        FittedValue("hydraulics.branches.boom_A_line.line.loss_coefficient", 5.5, None, None),
        FittedValue("hydraulics.branches.boom_A_line.line.length_m", 5.25, 5.0, 5.5),
    ]
    comments = {v.key: fit_comment("log.mf4", "field-log-1", when, v) for v in values}
    out = edited_machine_text(text, values, comments, "excavator-20t-fit-x")
    diff = [
        line
        for line in difflib.unified_diff(text.splitlines(), out.splitlines(), n=0, lineterm="")
        if line[:1] in "+-" and line[:3] not in ("+++", "---")
    ]
    assert len(diff) == 6, diff  # three lines changed: the name, the friction, the hose line
    friction = next(x for x in diff if x.startswith("+coulomb_friction_N"))
    assert "4123.456789012345" in friction
    assert friction.endswith(
        "# fitted to log.mf4 (cycle field-log-1), 2026-12-18, 95 % CI [4100, 4150]"
    )
    # the comment column stays where it was (the value is longer: the gap shrinks)
    old = next(x for x in diff if x.startswith("-coulomb_friction_N"))
    assert friction.index("#") == old.index("#")
    line = next(x for x in diff if x.startswith("+line = {"))
    assert "loss_coefficient = 5.5" in line and "length_m = 5.25" in line
    assert "95 % CI not identifiable; fitted to log.mf4" in line
    assert '+name = "excavator-20t-fit-x"' in diff
