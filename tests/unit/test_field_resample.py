"""Resampling a measured channel (hils.fielddata.resample): the anti-aliasing filter's numbers,
zero phase, gaps refused or bridged, time that goes back."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import freqz

from hils.fielddata.resample import anti_alias_taps, resample_channel, time_problem

RATE_IN, RATE_OUT = 1000.0, 100.0


def _through(freq_hz: float, seconds: float = 20.0) -> float:
    """Largest value on the 100 Hz grid of a unit sine at ``freq_hz`` logged at 1 kHz."""
    return float(np.max(np.abs(_resampled(freq_hz, seconds)[1])))


def _resampled(freq_hz: float, seconds: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, seconds, 1.0 / RATE_IN)
    grid = np.arange(2.0, seconds - 2.0, 1.0 / RATE_OUT)
    got = resample_channel("x", t, np.sin(2 * np.pi * freq_hz * t), grid)
    assert not got.problems and got.filtered_taps > 0
    return grid, got.values


def test_the_filter_design_numbers():
    taps = anti_alias_taps(RATE_IN, RATE_OUT)
    assert len(taps) == 183 and len(taps) % 2 == 1  # kaiserord(60 dB, 20 Hz / 500 Hz), odd
    np.testing.assert_allclose(taps, taps[::-1], atol=0)  # symmetric: linear phase
    f, h = freqz(taps, worN=np.array([10.0, 30.0, 40.0, 50.0, 60.0, 200.0, 499.0]), fs=RATE_IN)
    gain2 = np.abs(h) ** 2  # forward-backward: |H|^2
    assert gain2[0] == pytest.approx(1.0, abs=2e-3)  # 0.1 f_out: pass band
    assert gain2[1] == pytest.approx(1.0, abs=4e-3)  # 0.3 f_out: edge of the pass band
    assert 20 * np.log10(gain2[2]) == pytest.approx(-12.0, abs=0.1)  # cutoff 0.4 f_out
    assert np.all(20 * np.log10(gain2[3:]) < -119.0)  # from the new Nyquist 50 Hz up


@pytest.mark.parametrize("freq_hz", [50.0, 55.0, 70.0, 99.0, 150.0, 333.0])
def test_aliases_are_attenuated_by_at_least_110_dB_above_the_new_nyquist(freq_hz):
    # without the filter a 99 Hz sine sampled at 100 Hz would come out as a 1 Hz full swing
    assert 20 * np.log10(_through(freq_hz)) < -110.0


@pytest.mark.parametrize(("freq_hz", "gain"), [(1.0, 1.0), (10.0, 1.0), (30.0, 1.0), (40.0, 0.25)])
def test_the_pass_band_keeps_amplitude_and_phase(freq_hz, gain):
    grid, y = _resampled(freq_hz)
    w = 2 * np.pi * freq_hz * grid
    (a_sin, a_cos), *_ = np.linalg.lstsq(np.column_stack([np.sin(w), np.cos(w)]), y, rcond=None)
    assert a_sin == pytest.approx(gain, abs=4e-3)  # |H|^2
    assert abs(a_cos) < 1e-6  # no phase shift: zero group delay


def test_zero_phase_a_filtered_ramp_is_not_delayed():
    t = np.arange(0.0, 10.0, 1e-3)
    y = np.clip((t - 3.0) / 2.0, 0.0, 1.0)  # a 2 s ramp from t = 3 s
    grid = np.arange(1.0, 9.0, 0.01)
    got = resample_channel("x", t, y, grid).values
    k = int(np.argmin(np.abs(got - 0.5)))  # the ramp's middle is at t = 4 s
    assert grid[k] == pytest.approx(4.0, abs=1e-9)
    mid = (grid > 3.2) & (grid < 4.8)
    np.testing.assert_allclose(got[mid], np.clip((grid[mid] - 3.0) / 2.0, 0, 1), atol=1e-4)


def test_a_slower_channel_is_interpolated_only():
    t = np.arange(0.0, 5.0, 0.05)  # 20 Hz
    got = resample_channel("x", t, 2.0 * t, np.arange(0.0, 4.9, 0.01))
    assert got.filtered_taps == 0
    np.testing.assert_allclose(got.values, 2.0 * np.arange(0.0, 4.9, 0.01), atol=1e-12)


def test_time_going_back_names_the_channel_time_and_sample():
    t = np.arange(0.0, 20.0, 0.001)
    t[4711] = t[4710] - 0.0005
    assert time_problem("p_boom_up", t) == (
        f"channel 'p_boom_up': time goes back at t = {t[4711]:.3f} s (sample 4711)"
    )
    assert time_problem("ok", np.arange(0.0, 1.0, 0.1)) is None


def _with_dropout() -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, 60.0, 0.01)
    y = np.sin(t)
    y[(t > 30.12) & (t < 30.33)] = np.nan  # a 0.21 s dropout after t = 30.12 s
    return t, y


def test_a_dropout_is_refused_naming_length_channel_and_time():
    t, y = _with_dropout()
    got = resample_channel("p_boom_up", t, y, np.arange(12.0, 50.0, 0.01))
    assert got.problems == [
        "gap of 0.210 s in 'p_boom_up' at t = 30.120 s (20 NaN samples: a dropout)"
    ]


def test_a_dropout_is_bridged_linearly_and_recorded_in_cycle_time():
    t, y = _with_dropout()
    grid = np.arange(12.0, 50.0, 0.01)
    got = resample_channel("p_boom_up", t, y, grid, gaps="bridge", max_bridge_s=0.5)
    assert not got.problems
    ((a, b),) = got.bridged
    assert a == pytest.approx(30.12 - 12.0, abs=1e-9) and b == pytest.approx(30.33 - 12.0, abs=1e-9)
    inside = (grid > 30.13) & (grid < 30.32)
    line = np.interp(grid[inside], [30.12, 30.33], [np.sin(30.12), np.sin(30.33)])
    np.testing.assert_allclose(got.values[inside], line, atol=1e-12)
    longer = resample_channel("p_boom_up", t, y, grid, gaps="bridge", max_bridge_s=0.1)
    assert longer.problems == [
        "gap of 0.210 s in 'p_boom_up' at t = 30.120 s (20 NaN samples: a dropout) is longer "
        "than max_bridge_s (0.1 s)"
    ]


def test_a_gap_in_time_and_an_explicit_max_gap():
    t = np.concatenate([np.arange(0.0, 10.0, 0.01), np.arange(10.3, 20.0, 0.01)])
    got = resample_channel("s_boom", t, t.copy(), np.arange(1.0, 19.0, 0.01))
    assert got.problems == ["gap of 0.310 s in 's_boom' at t = 9.990 s"]
    assert not resample_channel(
        "s_boom", t, t.copy(), np.arange(1.0, 19.0, 0.01), max_gap_s=0.4
    ).problems


def test_an_output_keeps_its_gap_as_nan():
    t, y = _with_dropout()
    grid = np.arange(12.0, 50.0, 0.01)
    got = resample_channel("s", t, y, grid, keep_gaps_as_nan=True)
    assert not got.problems
    nan = np.isnan(got.values)
    assert nan.sum() == 20 and grid[nan].min() > 30.12 and grid[nan].max() < 30.33
