"""The calibration that cannot be passed by luck: a "measured" log made from the model itself
with known perturbed parameters, noise and a delay, written with another tool's channel names
and units, imported through a mapping, then calibrated from the nominal machine file on a
2-worker Dask cluster. Each perturbed value must come back inside its 95 % interval, the
interval must be narrow (< 20 % of the perturbation) and the residual after the fit must be
the noise level.

The three parameters, and why these (each seen by a signal the log has):

* ``cylinders.boom.coulomb_friction_N`` 3000 -> 4200 N: the boom's seal friction shifts the
  boom pressures (head and valve port A) by F / A_head whenever the boom moves, and its
  stroke through the open-centre valve's flow split;
* ``hydraulics.branches.boom_A_line.line.loss_coefficient`` 3.0 -> 6.0: the boom hose's
  fittings; its loss ``zeta rho q |q| / (2 A^2)`` is the difference between the valve port's
  pressure (boom_A) and the cylinder head's while oil flows: both pressures are logged;
* ``bearing.coulomb_torque_N_m`` 3300 -> 4300 N m: the slewing bearing's friction, seen in
  the swing motor's torque (shaft_torque_Nm) whenever the upper structure turns.

Tried first: the bucket hose's loss coefficient (too little flow in the digging cycle's
bucket moves to see a factor 2 through the noise) and the soil's cutting resistance (it
correlates with the boom friction during the dig: both raise the boom head pressure).

Noise: Gaussian, sigma = 0.3 % of each signal's range in the window (SNR 50 dB by range),
seeded. Delay: the log lags the model by 0.1 s; it is estimated, not given.
Solver step 5 ms over the 16 s digging cycle (window 0.5 - 15.5 s): about 0.7 s a simulation.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from hils.calibration.calibrate import calibrate
from hils.calibration.calibration_check import check_calibration
from hils.calibration.calibration_spec import parse_calibration
from hils.calibration.evaluation import DaskEvaluator, simulate_window
from hils.fielddata.importer import import_log
from hils.physics.model.cycle import load_cycle
from hils.physics.model.machine import default_models_dir, load_machine
from hils.realtime.campaign import Campaign
from hils.studies.cluster import dask_client

MACHINE, SOURCE_CYCLE, CYCLE = "excavator-20t", "digging-90deg", "field-log-1"
DT_S, DELAY_S, NOISE_OF_RANGE = 0.005, 0.1, 0.003
TRUTH = {
    "cylinders.boom.coulomb_friction_N": 4200.0,
    "hydraulics.branches.boom_A_line.line.loss_coefficient": 6.0,
    "bearing.coulomb_torque_N_m": 4300.0,
}
NOMINAL = {
    "cylinders.boom.coulomb_friction_N": 3000.0,
    "hydraulics.branches.boom_A_line.line.loss_coefficient": 3.0,
    "bearing.coulomb_torque_N_m": 3300.0,
}
BAR_PA, RPM_RAD_PER_S = 1e5, 2.0 * math.pi / 60.0
LOG_CLOCK_S = 1000.0  # the logger's clock at the cycle's start [s]
REDUCER_RATIO = 150.0  # excavator-20t: motor shaft / upper structure
# the log's channel -> (the model's signal, factor from the log's unit to SI)
MAPPING = {
    "BoomStroke[mm]": ("boom_stroke_m", 1e-3),
    "BoomHeadPress[bar]": ("boom_head_pressure_Pa", BAR_PA),
    "BoomPortA[bar]": ("boom_A_pressure_Pa", BAR_PA),
    "SwingMotorTorque[Nm]": ("shaft_torque_Nm", 1.0),
    "UpperSwingSpeed[rpm]": ("swing_speed_rad_per_s", RPM_RAD_PER_S),
    "PilotBoom[bar]": ("boom_pilot_Pa", BAR_PA),
    "PilotArm[bar]": ("arm_pilot_Pa", BAR_PA),
    "PilotBucket[bar]": ("bucket_pilot_Pa", BAR_PA),
    "SwingSpeedCmd[rpm]": ("motor_speed_target_rad_per_s", RPM_RAD_PER_S),  # upper structure
}
INPUTS = ("boom_pilot_Pa", "arm_pilot_Pa", "bucket_pilot_Pa", "motor_speed_target_rad_per_s")
MEASURED = ("boom_stroke_m", "boom_head_pressure_Pa", "boom_A_pressure_Pa", "shaft_torque_Nm")
MEASURED += ("swing_speed_rad_per_s",)


def _mapping_document() -> dict:
    """The mapping an engineer would write for this log (``hils cycle import --map``): the
    logger's channel names and units, the swing speed command at the upper structure."""
    unit_of = {1e-3: "mm", BAR_PA: "bar", RPM_RAD_PER_S: "rpm", 1.0: "Nm"}
    by_signal = {sig: (ch, unit_of[f]) for ch, (sig, f) in MAPPING.items()}
    inputs = {s: {"channel": by_signal[s][0], "unit": by_signal[s][1]} for s in INPUTS}
    inputs["motor_speed_target_rad_per_s"]["at"] = "upper_structure"
    return {
        "source": {"time_channel": "Time[s]", "time_unit": "s", "start_s": LOG_CLOCK_S},
        "resample": {"sample_period_s": 0.01},
        "machine": {"name": MACHINE},
        "inputs": inputs,
        "outputs": {s: {"channel": by_signal[s][0], "unit": by_signal[s][1]} for s in MEASURED},
    }


def _measured_log(models_dir: Path, out: Path) -> Path:
    """The truth simulated, delayed, noisy, in the log's channels and units (Parquet)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cycle = load_cycle(SOURCE_CYCLE, models_dir)
    t = cycle.time_s
    c = Campaign("truth", MACHINE, SOURCE_CYCLE, mode="simulation", dt_s=DT_S)
    truth = simulate_window(c, TRUTH, t, MEASURED, models_dir)
    assert truth["ok"], truth["error"]
    rng = np.random.default_rng(20261218)
    si = {s: cycle.column(s) for s in INPUTS}
    for s in MEASURED:
        late = np.interp(t - DELAY_S, t, truth["signals"][s])  # the log lags by DELAY_S
        si[s] = late + rng.normal(0.0, NOISE_OF_RANGE * float(np.ptp(late)), len(t))
    # the swing speed command as the logger sees it: the upper structure's, in rpm
    si["motor_speed_target_rad_per_s"] = si["motor_speed_target_rad_per_s"] / REDUCER_RATIO
    cols = {"Time[s]": t + LOG_CLOCK_S}  # the logger's own clock
    cols |= {ch: si[sig] / f for ch, (sig, f) in MAPPING.items()}
    pq.write_table(pa.table(cols), out)
    return out


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("models")
    shipped = default_models_dir()
    shutil.copytree(shipped / "machines" / MACHINE, root / "machines" / MACHINE)
    (root / "cycles").mkdir()
    for suffix in (".csv", ".toml"):
        shutil.copy(shipped / "cycles" / f"{SOURCE_CYCLE}{suffix}", root / "cycles")
    return root


def test_perturbed_parameters_are_recovered(models_dir: Path, tmp_path: Path) -> None:
    log = _measured_log(models_dir, tmp_path / "excavator-log-2026-12-18.parquet")
    import_log(log, _mapping_document(), models_dir, CYCLE, imported_by="test")
    doc = {
        "calibration": {
            "name": "recovery", "machine": MACHINE, "cycle": CYCLE, "window_s": [0.5, 15.5],
            "dt_s": DT_S, "max_evaluations": 80,
        },
        "parameters": [{"key": k, "min": v / 3.0, "max": v * 3.0} for k, v in NOMINAL.items()],
        "signals": [{"name": s} for s in MEASURED],
    }  # fmt: skip
    checked = check_calibration(parse_calibration(doc), models_dir)
    a, b = checked.window_s
    times = checked.reference.time_s[
        (checked.reference.time_s >= a) & (checked.reference.time_s <= b)
    ]
    with dask_client(workers=2) as client:
        ev = DaskEvaluator(client, checked.campaign(), times, MEASURED, models_dir)
        out = calibrate(checked, ev)
    res = out.result
    assert res["delay_s"] == pytest.approx(DELAY_S, abs=0.004)
    for p in res["parameters"]:
        true, start = TRUTH[p["key"]], NOMINAL[p["key"]]
        assert p["ci_low"] is not None, p
        assert p["ci_low"] <= true <= p["ci_high"], p
        assert p["ci_high"] - p["ci_low"] < 0.2 * abs(true - start), p
        assert not p["at_bound"]
    for s in res["signals"]:  # the noise is 0.3 % of the range: what is left after the fit
        assert s["rms_after_pct"] == pytest.approx(100 * NOISE_OF_RANGE, rel=0.15), s
        assert s["rms_after_pct"] < s["rms_before_pct"]
    assert res["evaluations"] <= 80
    # the new machine version loads and reproduces the fitted simulation
    written = models_dir / "machines" / res["machine_written"]
    assert load_machine(res["machine_written"], models_dir, "simulation").name == written.name
    fitted = {p["key"]: p["fitted"] for p in res["parameters"]}
    c = checked.campaign()
    again = simulate_window(
        c.__class__(**{**c.__dict__, "machine": written.name}), {}, times, MEASURED, models_dir
    )
    direct = simulate_window(c, fitted, times, MEASURED, models_dir)
    for s in MEASURED:
        np.testing.assert_array_equal(again["signals"][s], direct["signals"][s])
