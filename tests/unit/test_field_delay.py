"""The measurement's delay by cross-correlation (hils.fielddata.delay): sub-sample accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from hils.fielddata.delay import estimate_delay

DT = 0.01


def _signal(t: np.ndarray) -> np.ndarray:
    # a swing-like speed: smooth pulses of both signs, not periodic within the ±2 s search
    return np.tanh(3 * np.sin(0.7 * t)) * 200.0 + 40.0 * np.sin(2.3 * t + 0.4)


@pytest.mark.parametrize("delay_s", [0.12, 0.123, -0.347, 0.0, 1.5])
def test_delay_to_a_tenth_of_a_sample_with_noise(delay_s):
    t = np.arange(0.0, 30.0, DT)
    run = _signal(t)
    rng = np.random.default_rng(7)
    measured = _signal(t - delay_s) + rng.normal(0.0, 2.0, t.shape)  # 1 % of the swing's range
    got, corr = estimate_delay(run, measured, DT)
    assert got == pytest.approx(delay_s, abs=0.1 * DT)
    assert corr > 0.99


def test_missing_samples_are_left_out():
    t = np.arange(0.0, 20.0, DT)
    measured = _signal(t - 0.25)
    measured[500:620] = np.nan
    got, _ = estimate_delay(_signal(t), measured, DT)
    assert got == pytest.approx(0.25, abs=0.1 * DT)
