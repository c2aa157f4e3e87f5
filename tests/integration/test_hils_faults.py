"""Faults of a HILS run over real processes: link loss, corrupt frames, drive faults, limits,
and a killed worker. Each test starts its own virtual bench and injects the fault through the
bench's control socket during the first swing (the load torque is ~500 N m there)."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from hils_support import (
    SWING_ACCELERATION_T_S,
    bench_control,
    cleanup_sessions,
    hils_campaign,
    run_to,
    start,
    trace,
)

from hils.realtime.recorder import read_ipc_stream

pytestmark = pytest.mark.usefixtures("realtime_lock")


@pytest.fixture(autouse=True)
def _end_sessions():
    yield
    cleanup_sessions()


TIMEOUT_S = 0.020  # models/benches/virtual-bench.toml feedback_timeout_s
BENCH_TIMEOUT_S = 0.020  # ... command_timeout_s (the bench's own watchdog)
DT_S = 0.001
STOP_RAMP_NM_PER_STEP = 50.0  # default stop ramp 50,000 N m/s at 1 ms


def _ramp_end(tr: dict, i_from: int) -> int:
    zero = np.flatnonzero(tr["torque_command_Nm"][i_from:] == 0.0)
    assert len(zero), "the torque command never reached zero"
    return i_from + int(zero[0])


def test_feedback_stops_torque_at_zero_within_timeout_plus_20_ms(tmp_path):
    s = start(hils_campaign(), tmp_path)
    run_to(s, SWING_ACCELERATION_T_S)
    assert not s.done, (s.record["cause"], s.record["events"][:8])
    with bench_control(s) as ctl:
        ctl.inject(stop_answering=True)
    rec = s.wait(timeout_s=60)
    assert rec["status"] == "faulted", (rec["cause"], rec["events"][:8])
    assert rec["first_trip"]["cause"] == "feedback timeout"
    assert rec["cause"] == "feedback timeout"
    tr = trace(tmp_path)
    age = tr["feedback_age_ms"]
    # the last row that saw fresh feedback, then ages grow by 1 ms per step
    i_lost = int(np.flatnonzero(age < 1.5)[-1])
    t_last_feedback = tr["loop_time_s"][i_lost] - age[i_lost] * 1e-3
    assert abs(tr["torque_command_Nm"][i_lost]) > 200.0  # there was load to remove
    i_zero = _ramp_end(tr, i_lost)
    t_zero = tr["loop_time_s"][i_zero]
    delay_s = t_zero - t_last_feedback
    print(f"\nfeedback lost -> torque command 0 after {delay_s * 1e3:.1f} ms")
    assert delay_s <= TIMEOUT_S + 0.020, (delay_s, rec["statistics"]["missed_periods"])
    assert tr["command_enable"][-1] == 0.0
    assert np.all(np.isfinite(tr["torque_command_Nm"]))


def test_corrupt_crc_and_frozen_counters_are_rejected_and_counted(tmp_path):
    s = start(hils_campaign(), tmp_path)
    run_to(s, 1.0)
    with bench_control(s) as ctl:
        ctl.inject(corrupt_crc=6)  # 6 frames, ~2 ms of feedback: rejected, the run goes on
        run_to(s, 2.0)
        ctl.inject(freeze_counter=True)  # every frame repeats its counter: link dead
    rec = s.wait(timeout_s=60)
    can = rec["statistics"]["can"]
    assert can["rx_bad_crc"] == 6
    assert can["rx_counter_skip"] >= 1  # the first good frame after each corrupted run
    assert can["rx_counter_repeat"] > 10
    assert rec["status"] == "faulted"
    assert rec["first_trip"]["cause"] == "feedback timeout"
    tr = trace(tmp_path)
    assert tr["time_s"][-1] > 2.0  # the corrupted frames alone did not stop the run
    assert tr["can_rx_rejected"][-1] >= 6 + 1 + 10


def test_bench_fault_gives_a_controlled_stop(tmp_path):
    s = start(hils_campaign(), tmp_path)
    run_to(s, SWING_ACCELERATION_T_S)
    with bench_control(s) as ctl:
        ctl.inject(inverter_fault=True)
    rec = s.wait(timeout_s=60)
    assert rec["status"] == "faulted"
    assert rec["first_trip"]["cause"] == "inverter fault"
    tr = trace(tmp_path)
    faulted = np.flatnonzero(tr["run_state"] == 5)
    i0 = int(faulted[0])
    torque = tr["torque_command_Nm"]
    i_zero = _ramp_end(tr, i0)
    steps = np.abs(np.diff(torque[i0 - 1 : i_zero + 1]))
    assert abs(torque[i0 - 1]) > 200.0
    # a ramp, not a step: at most the stop-ramp rate per period, down to zero, then disabled
    assert steps.max() <= STOP_RAMP_NM_PER_STEP + 1e-9
    assert np.all(torque[i_zero:] == 0.0)  # stays at zero
    assert tr["command_enable"][-1] == 0.0  # and the drives end disabled


def test_torque_command_limit_trips_after_its_persistence_not_before(tmp_path):
    trip_Nm, persistence_s = 300.0, 0.015
    s = start(
        hils_campaign(
            torque_command={"warn_Nm": 250.0, "trip_Nm": trip_Nm, "persistence_s": persistence_s}
        ),
        tmp_path,
    )
    rec = s.wait(timeout_s=120)
    assert rec["first_trip"]["cause"] == "torque_command limit"
    tr = trace(tmp_path)
    over = np.abs(tr["torque_request_Nm"]) > trip_Nm
    i_trip = int(np.flatnonzero(tr["run_state"] == 5)[0])
    n = round(persistence_s / DT_S)
    # the request was above the trip level for exactly n consecutive steps ending at the trip
    assert over[i_trip - n + 1 : i_trip + 1].all()
    assert not over[i_trip - n]
    assert rec["first_trip"]["value"] > trip_Nm


def test_killed_worker_leaves_a_readable_trace_and_an_aborted_record(tmp_path):
    s = start(hils_campaign(), tmp_path)
    run_to(s, 2.0)
    os.kill(s.proc.pid, signal.SIGKILL)
    # the partial trace is readable at any moment (Arrow IPC stream)
    partial = read_ipc_stream(tmp_path / "trace.arrow")
    assert partial.num_rows > 1500
    ctl = bench_control(s)
    time.sleep(BENCH_TIMEOUT_S + 0.1)
    bench = ctl.status()["bench"]
    # the bench's own watchdog removed the torque: no command for 20 ms faults both drives
    assert not bench["dyno_enabled"] and not bench["inverter_enabled"]
    assert bench["dyno_fault_code"] == 1  # CommandTimeout
    rec = s.wait(timeout_s=60)
    assert rec["status"] == "aborted"
    assert "SIGKILL" in rec["cause"]
    t = pq.read_table(tmp_path / "trace.parquet")
    assert t.num_rows >= partial.num_rows
    assert t.column("time_s").to_numpy()[-1] >= 2.0
    ctl.close()
