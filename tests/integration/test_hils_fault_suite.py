"""The fault suite over real processes: every fault kind ends in a safe state within its bound,
with its cause recorded. Each test starts the demo HILS run (virtual bench, socketcand hub,
spawned worker), lets it reach the first swing (~500 N m of load torque) and injects one fault.
The measured times are printed as a table row (``FAULT ...``); the README's fault table is
taken from one run of this module (with ``test_hils_faults.py`` and
``tests/api/test_server_killed.py``).

Bounds (models/benches/virtual-bench.toml): feedback timeout 20 ms, stop_torque_off_time 30 ms,
stop_disable_time 150 ms, bench command timeout 20 ms.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import time

import numpy as np
import pytest
from hils_support import (
    SWING_ACCELERATION_T_S,
    bench_control,
    cleanup_sessions,
    hils_campaign,
    run_to,
    start,
)
from hils_support import trace as read_trace

from hils.bench.settings import load_bench

pytestmark = pytest.mark.usefixtures("realtime_lock")
BENCH = load_bench("virtual-bench")
TIMEOUT_S = BENCH.feedback_timeout_s
TORQUE_OFF_S = BENCH.safety.stop_torque_off_time_s
DISABLE_S = BENCH.safety.stop_disable_time_s
PERIOD_S = BENCH.command_period_s


@pytest.fixture(autouse=True)
def _end_sessions():
    yield
    cleanup_sessions()


def _safe_times(tr: dict, i_from: int) -> tuple[float, float]:
    """Loop times [s] from row ``i_from`` to the torque command at zero and to the drives
    disabled (the first rows at which they stay so)."""
    t = tr["loop_time_s"]
    torque, enable = tr["torque_command_Nm"], tr["command_enable"]
    nz = np.flatnonzero(torque[i_from:] != 0.0)
    i_zero = i_from + (int(nz[-1]) + 1 if len(nz) else 0)
    on = np.flatnonzero(enable[i_from:] != 0.0)
    i_off = i_from + (int(on[-1]) + 1 if len(on) else 0)
    assert i_zero < len(t) and i_off < len(t), "never reached zero / disabled in the trace"
    return t[i_zero] - t[i_from], t[i_off] - t[i_from]


def _row_at_first_state(tr: dict, code: int) -> int:
    rows = np.flatnonzero(tr["run_state"] == code)
    assert len(rows), f"state {code} never reached"
    return int(rows[0])


def _report(kind: str, cause: str, detect_ms: float, zero_ms: float, off_ms: float) -> None:
    print(
        f"\nFAULT | {kind} | {cause} | detected {detect_ms:.1f} ms | torque 0 after "
        f"{zero_ms:.1f} ms | disabled after {off_ms:.1f} ms"
    )


@pytest.mark.parametrize(
    ("kind", "inject"),
    [
        ("every feedback dropped", {"drop_probability": 1.0}),
        ("feedback delayed 50 ms", {"delay_s": 0.050}),
        ("every CRC corrupted", {"corrupt_crc": -1}),
        ("alive counter frozen", {"freeze_counter": True}),
        ("bench stops answering", {"stop_answering": True}),
    ],
)
def test_feedback_faults_trip_on_the_watchdog_and_stop_within_the_bounds(tmp_path, kind, inject):
    s = start(hils_campaign(), tmp_path)
    run_to(s, SWING_ACCELERATION_T_S)
    with bench_control(s) as ctl:
        ctl.inject(**inject)
    rec = s.wait(timeout_s=60)
    assert rec["status"] == "faulted", (rec["cause"], rec["events"][-6:])
    assert rec["first_trip"]["cause"] == "feedback timeout"
    tr = read_trace(tmp_path)
    i_trip = _row_at_first_state(tr, 5)
    age = tr["feedback_age_ms"]
    fresh = np.flatnonzero((age[:i_trip] >= 0) & (age[:i_trip] < 1.5))
    t_last = tr["loop_time_s"][fresh[-1]] - age[fresh[-1]] * 1e-3  # the last valid feedback
    detect = tr["loop_time_s"][i_trip] - t_last
    zero, off = _safe_times(tr, i_trip)
    _report(kind, rec["first_trip"]["cause"], detect * 1e3, zero * 1e3, off * 1e3)
    assert abs(tr["torque_command_Nm"][i_trip - 1]) > 100.0  # there was load to remove
    assert detect <= TIMEOUT_S + 2 * PERIOD_S
    assert zero <= TORQUE_OFF_S + 1e-9 and off <= DISABLE_S + 1e-9
    assert tr["command_enable"][-1] == 0.0


@pytest.mark.parametrize(
    ("drive", "cause"), [("inverter_fault", "inverter fault"), ("dyno_fault", "dynamometer fault")]
)
def test_drive_faults_trip_with_their_code_meaning_and_recovery(tmp_path, drive, cause):
    s = start(hils_campaign(), tmp_path)
    run_to(s, SWING_ACCELERATION_T_S)
    with bench_control(s) as ctl:
        ctl.inject(**{drive: True})
    rec = s.wait(timeout_s=60)
    assert rec["status"] == "faulted" and rec["first_trip"]["cause"] == cause
    trip_text = next(e[2] for e in rec["events"] if e[1] == "trip")
    assert "code 8 InjectedFault" in trip_text and "recovery: clear the injection" in trip_text
    key = "inverter" if drive == "inverter_fault" else "dyno"
    assert rec["statistics"]["bench_faults"][key]["name"] == "InjectedFault"
    tr = read_trace(tmp_path)
    i_trip = _row_at_first_state(tr, 5)
    zero, off = _safe_times(tr, i_trip)
    _report(cause, cause, PERIOD_S * 1e3, zero * 1e3, off * 1e3)
    assert zero <= TORQUE_OFF_S + 1e-9 and off <= DISABLE_S + 1e-9


def test_killed_bench_trips_bench_link_lost_and_commands_the_drives_off(tmp_path):
    s = start(hils_campaign(), tmp_path)
    run_to(s, SWING_ACCELERATION_T_S)
    t_kill = time.monotonic()
    os.kill(s.bench_proc.pid, signal.SIGKILL)
    rec = s.wait(timeout_s=60)
    assert rec["status"] == "faulted", (rec["cause"], rec["events"][-6:])
    assert rec["first_trip"]["cause"] in ("bench link lost", "feedback timeout")
    assert "bench link lost" in [t["cause"] for t in rec["statistics"]["trips"]]
    assert rec["statistics"]["link_lost"]
    tr = read_trace(tmp_path)
    i_trip = _row_at_first_state(tr, 5)
    zero, off = _safe_times(tr, i_trip)
    _report("bench process killed", rec["first_trip"]["cause"], 0.0, zero * 1e3, off * 1e3)
    assert tr["command_enable"][-1] == 0.0 and tr["torque_command_Nm"][-1] == 0.0
    assert zero <= TORQUE_OFF_S + 1e-9 and off <= DISABLE_S + 1e-9
    assert time.monotonic() - t_kill < 30


def test_killed_worker_is_made_safe_by_the_benchs_own_watchdog(tmp_path):
    s = start(hils_campaign(), tmp_path)
    run_to(s, SWING_ACCELERATION_T_S)
    ctl = bench_control(s)
    os.kill(s.proc.pid, signal.SIGKILL)
    t_kill = time.monotonic()
    off_after = None
    while time.monotonic() - t_kill < 1.0:
        b = ctl.status()["bench"]
        if not b["dyno_enabled"] and not b["inverter_enabled"]:
            off_after = time.monotonic() - t_kill
            break
    ctl.close()
    assert off_after is not None
    assert b["dyno_fault_code"] == 1  # CommandTimeout
    _report(
        "worker process killed",
        "bench CommandTimeout",
        off_after * 1e3,
        off_after * 1e3,
        off_after * 1e3,
    )
    # polled over the control socket: the bound is the bench's 20 ms timeout + polling
    assert off_after <= BENCH.command_timeout_s + 0.030
    rec = s.wait(timeout_s=60)
    assert rec["status"] == "aborted" and "SIGKILL" in rec["cause"]


def test_forged_frames_with_a_valid_crc_but_another_session_are_rejected_and_counted(tmp_path):
    """A tool that reaches the bus (here: holding the worker's hub token, as a second console's
    worker would) sends perfectly framed commands of another session: the bench refuses every
    one, counts them, and its drives stay off."""
    from hils.bench.bench_link import BenchLink
    from hils.bench.bench_process import VirtualBenchProcess
    from hils.bench.bench_secrets import read_secret_file
    from hils.bench.bus import open_bus
    from hils.bench.protocol import load_database

    bench = VirtualBenchProcess(log_path=tmp_path / "bench.log")
    ep = bench.start()
    try:
        with bench.control() as ctl:
            ctl.pin_session(0x1234)
        bus = open_bus(
            BENCH.bus,
            host=ep["host"],
            port=int(ep["can_port"]),
            secret_file=ep["secret_file"],
            node="worker",
        )
        link = BenchLink(bus, BENCH, 0x4321)  # another session
        assert read_secret_file(ep["secret_file"]).hub_token("worker")
        load_database(BENCH.dbc_path)
        for _ in range(200):
            link.send_commands(100.0, 700.0, True, time.monotonic_ns())
            time.sleep(PERIOD_S)
        bus.shutdown()
        with bench.control() as ctl:
            st = ctl.status()["bench"]
        print(f"\nforged: {st['rx_rejected']}, accepted {st['rx_accepted']}")
        # both commands, every period; before the pinned session's first frame they count as
        # stale (the previous run's frames in flight look the same), afterwards as bad
        refused = st["rx_rejected"]
        assert refused["bad_session"] + refused["stale_session"] >= 400
        assert st["rx_accepted"] == 0
        assert not st["dyno_enabled"] and not st["inverter_enabled"]
        assert abs(st["speed_rad_per_s"]) < 1.0
    finally:
        bench.stop()


def test_an_unauthenticated_node_is_refused_at_the_hub(tmp_path):
    from hils.bench.bench_process import VirtualBenchProcess

    bench = VirtualBenchProcess(log_path=tmp_path / "bench.log")
    ep = bench.start()
    try:
        with socket.create_connection((ep["host"], int(ep["can_port"])), timeout=2.0) as s:
            s.recv(64)  # < hi >
            s.sendall(b"< open vcan0 >")
            reply = s.recv(256)
            assert b"error" in reply, reply
            s.sendall(b"< rawmode >< send 102 8 0 0 0 0 0 0 0 0 >")
            time.sleep(0.2)
        with bench.control() as ctl:
            st = ctl.status()["bench"]
        assert st["rx_accepted"] == 0 and sum(st["rx_rejected"].values()) == 0  # nothing arrived
    finally:
        bench.stop()


def test_a_provoked_miss_is_explained_in_the_run_record(tmp_path):
    """A period stalled on purpose (the worker's test hook sleeps 15 ms in its plant phase,
    below the 20 ms watchdogs) shows up as a miss event with the worker's phases and the
    host's observations, and the run goes on."""
    s = start(hils_campaign(), tmp_path, test_stall=(1.0, 0.015))
    run_to(s, 1.5)
    s.stop("test")
    rec = s.wait(timeout_s=60)
    misses = rec["statistics"]["misses"]
    assert misses, rec["events"][-10:]
    assert rec["status"] == "stopped", (rec["cause"], rec["events"][-6:])
    # the provoked one (the host may add its own misses, explained the same way, before it)
    provoked = [m for m in misses if m["phases_us"]["plant"] >= 14_500]
    assert provoked, [m["phases_us"] for m in misses[:10]]
    m = provoked[0]
    assert m["skipped"] >= 13  # 15 ms of 1 ms periods
    host = m["host"]
    for key in ("steal_ms", "run_delay_ms", "involuntary_switches", "minor_faults", "covered_ms"):
        assert host[key] is not None, (key, host)
    assert m["since_flush_ms"] is not None
    texts = [e[2] for e in rec["events"] if e[1] == "miss"]
    stalled = [
        t for t in texts if re.search(r"longest phase plant 1\d{4} us", t) and "around it" in t
    ]
    assert stalled, texts[:10]
    print("\n" + stalled[0])
