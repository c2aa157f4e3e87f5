"""End to end over real processes: the HILS loop against the virtual bench (paper Fig. 12).

One full run of the digging cycle: the real-time worker (spawned, 1 kHz) drives the plant with
the speed the virtual bench's resolver measures and commands the bench's dynamometer over CAN
(python-can socketcand <-> the bench's hub on 127.0.0.1, another process). The offline
simulation-mode run of the same cycle, with the motor and inverter simulated, is the reference:
motor speed and shaft torque must agree within 2.5 % RMS of their ranges.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from hils_support import DEMO_HILS, DEMO_SIMULATION, trace

from hils.realtime.campaign import load_campaign
from hils.realtime.session import RunSession

pytestmark = pytest.mark.usefixtures("realtime_lock")

ACCURACY_RMS_PCT = 2.5  # the bound, % of the reference signal's range
CYCLE_S = 16.0
DT_S = 0.001


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("hils")
    sim = RunSession(load_campaign(DEMO_SIMULATION), base / "simulation")
    sim.start()
    sim_record = sim.wait()
    hils_dir = base / "hils"
    hils_record = _hils_run(hils_dir)
    if hils_record["status"] != "completed":
        # make test reruns a failed real-time test once (a host stall of this VM trips a 20 ms
        # watchdog about once in 25 runs: README), but a rerun reuses this module's runs: so the
        # one rerun is a second HILS run here, and the summary says why
        warnings.warn(
            f"the HILS run ended {hils_record['status']} ({hils_record.get('cause')}, "
            f"first trip {hils_record.get('first_trip')}): judged on a second run",
            stacklevel=1,
        )
        hils_dir = base / "hils-rerun"
        hils_record = _hils_run(hils_dir)
    return {"sim": (base / "simulation", sim_record), "hils": (hils_dir, hils_record)}


def _hils_run(run_dir):
    hils = RunSession(load_campaign(DEMO_HILS), run_dir)
    hils.start()
    return hils.wait(timeout_s=180)


def _rms_pct(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((x - ref) ** 2)) / (ref.max() - ref.min()) * 100.0)


def test_runs_complete_with_consistent_records(runs):
    for key in ("sim", "hils"):
        run_dir, rec = runs[key]
        assert rec["status"] == "completed", (key, rec["cause"], rec.get("first_trip"))
        assert json.loads((run_dir / "run.json").read_text())["status"] == "completed"
        assert (run_dir / "trace.parquet").exists()
        assert not (run_dir / "trace.arrow").exists()  # finalized
        assert rec["statistics"]["trace_rows"] == rec["statistics"]["rows"]
    _, rec = runs["hils"]
    stats = rec["statistics"]
    assert stats["plant_steps"] == round(CYCLE_S / DT_S)  # every period of the cycle
    assert stats["rows"] >= stats["plant_steps"]  # + the stop ramp
    assert stats["telemetry_rows_lost"] == 0
    assert stats["can"]["rx_bad_crc"] == 0
    assert stats["lateness_us"]["count"] == stats["periods"]
    states = [e[2] for e in rec["events"] if e[1] == "state"]
    assert states[:2] == ["IDLE -> ARMED", "ARMED -> RUNNING"]
    assert any("STOPPED" in s for s in states)


def test_hils_reproduces_the_simulation(runs):
    """Paper Fig. 12: HILS motor speed and shaft torque vs the simulated motor + inverter."""
    sim = trace(runs["sim"][0])
    full = trace(runs["hils"][0])
    stepped = np.diff(full["time_s"], prepend=0.0) > 0.0  # rows in which the plant advanced
    hils = {n: x[stepped] for n, x in full.items()}
    k = np.round(hils["time_s"] / DT_S).astype(int)
    assert np.array_equal(k, np.arange(1, len(k) + 1))  # one row per plant step from t = dt
    assert len(k) == round(CYCLE_S / DT_S)
    speed_ref = sim["motor_speed_rad_per_s"][k]
    torque_ref = sim["shaft_torque_Nm"][k]
    speed_err = _rms_pct(hils["speed_measured_rad_per_s"], speed_ref)
    torque_err = _rms_pct(hils["shaft_torque_Nm"], torque_ref)
    meter_err = _rms_pct(hils["torque_measured_Nm"], torque_ref)
    print(
        f"\nHILS vs simulation, RMS % of range: speed {speed_err:.3f}, plant torque "
        f"{torque_err:.3f}, torque meter {meter_err:.3f}"
    )
    assert speed_err < ACCURACY_RMS_PCT
    assert torque_err < ACCURACY_RMS_PCT
    assert meter_err < ACCURACY_RMS_PCT
    # the swing really happened: 130 rad/s at the motor, ~500 N m of load
    assert hils["speed_measured_rad_per_s"].max() > 100.0
    assert np.abs(hils["shaft_torque_Nm"]).max() > 400.0


def test_commands_were_the_plant_requests_clamped(runs):
    hils = trace(runs["hils"][0])
    running = hils["run_state"] == 2
    cmd, req = hils["torque_command_Nm"][running], hils["torque_request_Nm"][running]
    assert np.all(np.isfinite(cmd))
    # within the clamp the command follows the request (slew 200 N m per step is never reached)
    assert np.max(np.abs(cmd - req)) < 1e-9
