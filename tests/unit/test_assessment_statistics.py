"""assessment.statistics against hand-computed values on synthetic traces (arithmetic in the
comments) and analytic responses (first-order settling, second-order overshoot, sine crossings).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hils.assessment.statistics import STATISTICS, compare, judge, statistic, window


def test_window_is_inclusive_and_open_on_none():
    t = np.arange(6.0)  # 0 1 2 3 4 5
    y = 10.0 * t
    tw, yw = window(t, y, 1.0, 3.0)
    assert tw.tolist() == [1.0, 2.0, 3.0]
    assert yw.tolist() == [10.0, 20.0, 30.0]
    assert window(t, y, None, 1.0)[0].tolist() == [0.0, 1.0]
    assert window(t, y, 4.0, None)[0].tolist() == [4.0, 5.0]
    assert window(t, y)[0].size == 6
    assert window(t, y, 1.2, 1.8)[0].size == 0


def test_empty_window_raises_a_clear_error():
    tw, yw = window(np.arange(5.0), np.arange(5.0), 10.0, 20.0)
    with pytest.raises(ValueError, match="empty window"):
        statistic("max", tw, yw)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="unknown statistic"):
        statistic("median", [0.0, 1.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        statistic("max", [0.0, 1.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="same length"):
        statistic("max", [0.0, 1.0], [0.0])
    with pytest.raises(ValueError, match="level"):
        statistic("time_above", [0.0, 1.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="tolerance"):
        statistic("settling_time", [0.0, 1.0], [0.0, 1.0], tolerance=1.5)


def test_extremes_and_final():
    t = [0.0, 1.0, 2.0, 3.0]
    y = [1.0, -4.0, 3.0, 2.0]
    assert statistic("max", t, y) == 3.0
    assert statistic("min", t, y) == -4.0
    assert statistic("max_abs", t, y) == 4.0  # |-4| > |3|
    assert statistic("final", t, y) == 2.0


def test_mean_of_a_triangle_wave_is_exact():
    # two triangles 0 -> 2 -> 0 of base 2 s: area 2 * (2 * 2 / 2) = 4 over 4 s -> mean 1
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    y = [0.0, 2.0, 0.0, 2.0, 0.0]
    assert statistic("mean", t, y) == pytest.approx(1.0, abs=1e-15)
    # uneven steps: (0 + 2)/2 * 1 + (2 + 2)/2 * 2 = 1 + 4 = 5 over 3 s -> 5/3
    assert statistic("mean", [0.0, 1.0, 3.0], [0.0, 2.0, 2.0]) == pytest.approx(5.0 / 3.0)
    # rms of the same uneven trace: y^2 = 0, 4, 4 -> (0 + 4)/2 * 1 + 4 * 2 = 10 over 3 s
    assert statistic("rms", [0.0, 1.0, 3.0], [0.0, 2.0, 2.0]) == pytest.approx(math.sqrt(10 / 3))


def test_mean_and_rms_of_a_ramp():
    # y = A t / T on [0, T], A = 3, T = 2, 2001 samples (h = 1 ms)
    A, T, n = 3.0, 2.0, 2001
    t = np.linspace(0.0, T, n)
    y = A * t / T
    h = T / (n - 1)
    # mean: the trapezoid is exact on a line -> A / 2
    assert statistic("mean", t, y) == pytest.approx(A / 2, abs=1e-12)
    # rms: the trapezoid of y^2 = A^2 t^2 / T^2 overestimates the integral by
    # T h^2 f'' / 12 = T h^2 (2 A^2 / T^2) / 12, so the mean square is exactly
    # A^2 / 3 + A^2 h^2 / (6 T^2) -> rms = A sqrt(1/3 + h^2 / (6 T^2))
    rms = statistic("rms", t, y)
    assert rms == pytest.approx(A * math.sqrt(1 / 3 + h * h / (6 * T * T)), rel=1e-12)
    # against the analytic A / sqrt(3): relative error h^2 / (4 T^2) = 6.25e-8 < 1e-6
    assert rms == pytest.approx(A / math.sqrt(3.0), rel=1e-6)


def test_single_sample_mean_and_rms_are_that_sample():
    assert statistic("mean", [2.0], [-3.0]) == -3.0
    assert statistic("rms", [2.0], [-3.0]) == 3.0
    assert statistic("time_above", [2.0], [5.0], level=1.0) == 0.0


def test_time_above_hand_trace():
    # 0 -> 2 -> 2 -> 0 at 1 s steps, level 1: crossings at 0.5 s and 2.5 s -> 2.0 s above
    assert statistic("time_above", [0, 1, 2, 3], [0.0, 2.0, 2.0, 0.0], level=1.0) == 2.0
    # level above everything: 0; below everything: the whole 3 s
    assert statistic("time_above", [0, 1, 2, 3], [0.0, 2.0, 2.0, 0.0], level=5.0) == 0.0
    assert statistic("time_above", [0, 1, 2, 3], [0.0, 2.0, 2.0, 0.0], level=-1.0) == 3.0


def test_time_above_abs_through_zero_between_samples():
    # y from -2 to 2 over 1 s: |y| > 1 for t < 0.25 and t > 0.75 -> 0.5 s (interpolating |y|
    # instead, 2 -> 2, would wrongly give 1 s)
    assert statistic("time_above", [0.0, 1.0], [-2.0, 2.0], level=1.0, use_abs=True) == 0.5
    assert statistic("time_above", [0.0, 1.0], [-2.0, 2.0], level=1.0) == 0.25
    # |y| > -1 always: the whole duration
    assert statistic("time_above", [0.0, 1.0], [-2.0, 2.0], level=-1.0, use_abs=True) == 1.0


def test_time_above_of_a_sine():
    # y = sin(2 pi t) on [0, 2] s, dt 1 ms. y > 0.5 for t in (1/12, 5/12) + k: 1/3 s a period,
    # 2/3 s in two; |y| > 0.5 also for (7/12, 11/12) + k: 4/3 s. The linear interpolation's
    # crossing error ~ h^2/8 |y''| / |y'| = 1e-6 / 8 * 19.7 / 5.44 = 5e-7 s per crossing.
    t = np.linspace(0.0, 2.0, 2001)
    y = np.sin(2 * np.pi * t)
    assert statistic("time_above", t, y, level=0.5) == pytest.approx(2 / 3, abs=1e-5)
    assert statistic("time_above", t, y, level=0.5, use_abs=True) == pytest.approx(4 / 3, abs=1e-5)


def test_settling_time_hand_trace():
    # final 1.0, band 0.02: samples outside are 0, 0.5, 1.2 (index 2); 0.99 is inside. The entry
    # is at the upper edge 1.02: t = 2 + (1.2 - 1.02) / (1.2 - 0.99) = 2 + 0.18 / 0.21
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    y = [0.0, 0.5, 1.2, 0.99, 1.0]
    assert statistic("settling_time", t, y) == pytest.approx(2 + 0.18 / 0.21)
    # relative to the window's start: the same trace 10 s later
    assert statistic("settling_time", np.add(t, 10.0), y) == pytest.approx(2 + 0.18 / 0.21)


def test_settling_time_to_zero_uses_the_range():
    # final 0 -> band 0.02 * (2 - 0) = 0.04; last outside 0.5 at t = 2, then 0.0:
    # entry at the upper edge 0.04: t = 2 + (0.5 - 0.04) / (0.5 - 0) = 2.92
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    y = [2.0, 1.0, 0.5, 0.0, 0.0, 0.0]
    assert statistic("settling_time", t, y) == pytest.approx(2.92)
    # a constant: never outside the (zero) band -> 0
    assert statistic("settling_time", [0.0, 1.0, 2.0], [3.0, 3.0, 3.0]) == 0.0


@pytest.mark.parametrize("tol", [0.02, 0.05])
def test_settling_time_of_a_first_order_step(tol):
    # y = 1 - exp(-t / tau), tau = 0.5 s, 10 s at dt 1 ms (final 1 - e^-20 ~ 1): within the band
    # tol once exp(-t / tau) <= tol -> t = tau ln(1 / tol) (0.02: 1.956 s, 0.05: 1.498 s)
    tau, dt = 0.5, 1e-3
    t = np.arange(0.0, 10.0 + dt / 2, dt)
    y = 1.0 - np.exp(-t / tau)
    got = statistic("settling_time", t, y, tolerance=tol)
    assert got == pytest.approx(tau * math.log(1.0 / tol), abs=dt)


def _second_order_step(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    wd = wn * math.sqrt(1 - zeta * zeta)
    phi = math.acos(zeta)
    return 1.0 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta * zeta) * np.sin(wd * t + phi)


@pytest.mark.parametrize("zeta", [0.3, 0.6])
def test_overshoot_of_a_second_order_step(zeta):
    # peak at t = pi / wd: overshoot 100 exp(-zeta pi / sqrt(1 - zeta^2)) (0.3: 37.23 %,
    # 0.6: 9.48 %); wn = 2 pi rad/s, 10 s at 1 ms (the envelope e^(-zeta wn 10) <= 7e-9)
    t = np.arange(0.0, 10.0 + 5e-4, 1e-3)
    y = _second_order_step(zeta, 2 * math.pi, t)
    analytic = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta))
    assert statistic("overshoot", t, y) == pytest.approx(analytic, abs=0.1)
    # a step down (5 -> 3, the same shape scaled by -2): the same percentage
    assert statistic("overshoot", t, 5.0 - 2.0 * y) == pytest.approx(analytic, abs=0.1)


def test_overshoot_hand_values():
    # 0 -> peak 1.5 -> final 1.0: 100 (1.5 - 1) / (1 - 0) = 50 %
    assert statistic("overshoot", [0, 1, 2, 3], [0.0, 1.5, 0.8, 1.0]) == pytest.approx(50.0)
    # down 4 -> 0 with min -1: 100 (-1 - 0) / (0 - 4) = 25 %
    assert statistic("overshoot", [0, 1, 2], [4.0, -1.0, 0.0]) == pytest.approx(25.0)
    # a monotone first-order response never passes its final value: 0
    t = np.linspace(0.0, 5.0, 501)
    assert statistic("overshoot", t, 1.0 - np.exp(-t)) == 0.0
    # no change (final == initial): NaN
    assert math.isnan(statistic("overshoot", [0, 1, 2], [0.0, 1.0, 0.0]))


@pytest.mark.parametrize("name", STATISTICS)
def test_a_nan_sample_makes_every_statistic_nan(name):
    t = [0.0, 1.0, 2.0, 3.0]
    y = [0.0, math.nan, 2.0, 1.0]
    assert math.isnan(statistic(name, t, y, level=0.5))
    # the same trace windowed past the NaN: a number
    tw, yw = window(t, y, 2.0, None)
    assert not math.isnan(statistic("max", tw, yw))


def test_compare_shifted_signal():
    # reference y = t on [0, 10] (1 s samples); signal = reference + 0.5 on [2, 12] (0.5 s):
    # overlap [2, 10], error 0.5 everywhere, range of the reference there 10 - 2 = 8
    # -> rms = max = 0.5, 100 * 0.5 / 8 = 6.25 %
    t_ref = np.arange(0.0, 10.5, 1.0)
    t = np.arange(2.0, 12.25, 0.5)
    r = compare(t, t + 0.5, t_ref, t_ref)
    assert r["overlap_s"] == [2.0, 10.0]
    assert r["range"] == pytest.approx(8.0)
    assert r["rms"] == pytest.approx(0.5)
    assert r["max"] == pytest.approx(0.5)
    assert r["rms_pct"] == pytest.approx(6.25)
    assert r["max_pct"] == pytest.approx(6.25)


def test_compare_scaled_signal():
    # signal 1.1 t against reference t over [2, 10] at 0.5 s: error 0.1 t, max 1.0 at 10 s
    # -> max_pct 100 * 1 / 8 = 12.5 %. Mean square: the exact integral of 0.01 t^2 over [2, 10]
    # is 0.01 (1000 - 8) / 3 = 3.30667, plus the trapezoid's (b - a) h^2 f'' / 12 =
    # 8 * 0.25 * 0.02 / 12 = 0.00333 -> 3.31 / 8 s = 0.41375; rms = sqrt(0.41375) = 0.64323
    t_ref = np.arange(0.0, 10.5, 1.0)
    t = np.arange(2.0, 12.25, 0.5)
    r = compare(t, 1.1 * t, t_ref, t_ref)
    assert r["max"] == pytest.approx(1.0)
    assert r["max_pct"] == pytest.approx(12.5)
    assert r["rms"] == pytest.approx(math.sqrt(0.41375))
    assert r["rms_pct"] == pytest.approx(100 * math.sqrt(0.41375) / 8)


def test_compare_interpolates_the_reference():
    # reference triangle (0, 0) (2, 4) (4, 0); signal 0 at t = 1, 2, 3: the reference there is
    # 2, 4, 2 -> error -2, -4, -2; range of the reference over [1, 3]: 4 - 2 = 2.
    # max 4 -> 200 %; mean square (4 + 16)/2 + (16 + 4)/2 = 20 over 2 s = 10 -> rms sqrt(10)
    r = compare([1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [0.0, 2.0, 4.0], [0.0, 4.0, 0.0])
    assert r["range"] == pytest.approx(2.0)
    assert r["max_pct"] == pytest.approx(200.0)
    assert r["rms"] == pytest.approx(math.sqrt(10.0))
    assert r["rms_pct"] == pytest.approx(100 * math.sqrt(10.0) / 2)


def test_compare_errors_and_nan():
    with pytest.raises(ValueError, match="overlap"):
        compare([0.0, 1.0], [0.0, 1.0], [0.5, 3.0], [0.0, 1.0])  # 1 sample of t in [0.5, 1]
    with pytest.raises(ValueError, match="overlap"):
        compare([0.0, 1.0], [0.0, 1.0], [2.0, 3.0], [0.0, 1.0])  # disjoint
    with pytest.raises(ValueError, match="range 0"):
        compare([0.0, 1.0, 2.0], [0.0, 1.0, 2.0], [0.0, 2.0], [5.0, 5.0])
    r = compare([0.0, 1.0, 2.0], [0.0, math.nan, 2.0], [0.0, 2.0], [0.0, 2.0])
    assert math.isnan(r["rms_pct"]) and math.isnan(r["max_pct"])


@pytest.mark.parametrize(
    ("measured", "lo", "hi", "result", "margin"),
    [
        (5.0, 0.0, 10.0, "pass", 5.0),  # min(5 - 0, 10 - 5)
        (3.0, 1.0, 10.0, "pass", 2.0),  # min(3 - 1, 10 - 3)
        (10.0, 0.0, 10.0, "pass", 0.0),  # on the upper bound: inclusive
        (0.0, 0.0, 10.0, "pass", 0.0),  # on the lower bound: inclusive
        (11.0, None, 10.0, "fail", -1.0),  # 10 - 11
        (-2.0, 0.0, None, "fail", -2.0),  # -2 - 0
        (612.3, None, 700.0, "pass", 700.0 - 612.3),
    ],
)
def test_judge(measured, lo, hi, result, margin):
    got, m = judge(measured, lo, hi)
    assert got == result
    assert m == pytest.approx(margin)


def test_judge_nan_and_no_bound():
    assert judge(math.nan, 0.0, 1.0) == ("error", None)
    with pytest.raises(ValueError, match="bound"):
        judge(1.0, None, None)
