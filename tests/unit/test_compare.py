"""Run comparison: known offsets give known RMS and maximum differences."""

from __future__ import annotations

import numpy as np
import pytest

from hils.app.traces.compare import CompareError, RunTrace, column_for, columns_needed, compare_runs

DT_S = 1e-3


def _sim(run_id: str = "sim", t_end_s: float = 10.0, offset: float = 0.0) -> RunTrace:
    t = np.arange(0.0, t_end_s + DT_S / 2, DT_S)
    return RunTrace(
        run_id,
        "simulation",
        {
            "time_s": t,
            "motor_speed_rad_per_s": 100.0 * np.sin(t) + offset,
            "shaft_torque_Nm": 50.0 * np.cos(t),
        },
    )


def test_a_constant_offset_gives_that_rms_and_max():
    ref, other = _sim("a"), _sim("b", offset=2.0)
    c = compare_runs([ref, other], ["motor_speed_rad_per_s", "shaft_torque_Nm"])
    speed, torque = c.differences
    assert speed.run_id == "b" and speed.signal == "motor_speed_rad_per_s"
    assert speed.rms_difference == pytest.approx(2.0)
    assert speed.max_abs_difference == pytest.approx(2.0)
    assert speed.mean_difference == pytest.approx(2.0)
    span = speed.reference_range
    assert span == pytest.approx(200.0, rel=1e-6)
    assert speed.rms_pct_of_range == pytest.approx(100 * 2.0 / span)
    assert torque.rms_difference == pytest.approx(0.0, abs=1e-12)
    assert c.samples == 10_001 and c.reference_run_id == "a"


def test_a_sine_difference_has_rms_amplitude_over_root_two():
    ref = _sim("a", t_end_s=30.0)  # whole periods of the 1 Hz difference
    t = ref.columns["time_s"]
    cols = dict(ref.columns)
    cols["shaft_torque_Nm"] = cols["shaft_torque_Nm"] + 3.0 * np.sin(2 * np.pi * t)
    c = compare_runs([ref, RunTrace("b", "simulation", cols)], ["shaft_torque_Nm"])
    (d,) = c.differences
    assert d.rms_difference == pytest.approx(3.0 / np.sqrt(2), rel=1e-3)
    assert d.max_abs_difference == pytest.approx(3.0, rel=1e-4)


def test_other_runs_are_interpolated_onto_the_reference_grid_over_the_common_interval():
    ref = _sim("a", t_end_s=10.0)
    t = np.arange(2.0, 12.0, 0.0037)  # another grid, shifted interval
    other = RunTrace(
        "b", "simulation", {"time_s": t, "motor_speed_rad_per_s": 100.0 * np.sin(t) + 1.0}
    )
    c = compare_runs([ref, other], ["motor_speed_rad_per_s"])
    assert c.t_start_s == pytest.approx(2.0) and c.t_end_s == pytest.approx(10.0)
    (d,) = c.differences
    assert d.mean_difference == pytest.approx(1.0, abs=1e-3)  # linear interpolation error small
    assert d.rms_difference == pytest.approx(1.0, abs=1e-3)


def test_hils_runs_use_the_measured_speed_and_their_running_rows():
    sim = _sim("sim")
    t = sim.columns["time_s"]
    n = len(t)
    run_state = np.full(n + 100, 2.0)
    run_state[-100:] = 3.0  # stop ramp: plant time frozen, must be ignored
    t_h = np.concatenate([t, np.full(100, t[-1])])
    hils = RunTrace(
        "hils",
        "hils",
        {
            "time_s": t_h,
            "speed_measured_rad_per_s": np.concatenate([100 * np.sin(t) - 0.5, np.zeros(100)]),
            "motor_speed_rad_per_s": np.zeros(n + 100),  # the plant input, not compared
            "shaft_torque_Nm": np.concatenate([50 * np.cos(t), np.full(100, 1e6)]),
            "run_state": run_state,
        },
    )
    assert column_for("motor_speed_rad_per_s", "hils") == "speed_measured_rad_per_s"
    assert "run_state" in columns_needed(["shaft_torque_Nm"], "hils")
    c = compare_runs([sim, hils])  # the default signals: the paper's accuracy figure
    speed, torque = c.differences
    assert speed.column == "speed_measured_rad_per_s"
    assert speed.reference_column == "motor_speed_rad_per_s"
    assert speed.rms_difference == pytest.approx(0.5)
    assert torque.max_abs_difference == pytest.approx(0.0, abs=1e-9)


def test_three_runs_give_one_difference_per_other_run_and_signal():
    c = compare_runs([_sim("a"), _sim("b", offset=1.0), _sim("c", offset=-3.0)])
    assert [(d.run_id, d.signal) for d in c.differences] == [
        ("b", "motor_speed_rad_per_s"),
        ("c", "motor_speed_rad_per_s"),
        ("b", "shaft_torque_Nm"),
        ("c", "shaft_torque_Nm"),
    ]
    assert c.differences[1].rms_difference == pytest.approx(3.0)


def test_errors_name_the_parameter():
    with pytest.raises(CompareError) as e:
        compare_runs([_sim("a")])
    assert e.value.field == "ids"
    with pytest.raises(CompareError) as e:
        compare_runs([_sim("a"), _sim("b")], ["nope_Nm"])
    assert e.value.field == "signals" and "nope_Nm" in e.value.reason
    late = _sim("b")
    late = RunTrace("b", "simulation", {**late.columns, "time_s": late.columns["time_s"] + 100})
    with pytest.raises(CompareError, match="share no time"):
        compare_runs([_sim("a"), late])
