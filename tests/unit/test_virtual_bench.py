"""The virtual bench's physics and drive behaviour, without CAN (frames handed in directly)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hils.bench.faults import FaultInjector, parse_fault_spec
from hils.bench.motor_stand import DynoParams, MotorStand
from hils.bench.protocol import Receiver, Transmitter, load_database
from hils.bench.settings import load_bench
from hils.bench.virtual_bench import FAULT_COMMAND_TIMEOUT, VirtualBench
from hils.physics.model.machine import load_machine

MS = 1_000_000


@pytest.fixture(scope="module")
def motor():
    m = load_machine("excavator-20t")
    return m.motor, m.inverter


def test_stand_follows_the_speed_target_against_a_dyno_load(motor):
    """Steady state: speed = target, electromagnetic torque = dyno torque + viscous drag."""
    dyno = DynoParams(0.1, 0.01, 0.001)
    st = MotorStand(*motor, dyno, 0.00025)
    for _ in range(int(1.5 / 0.00025)):
        assert st.step(50.0, 200.0, True)
    assert st.speed_rad_per_s == pytest.approx(50.0, abs=0.01)
    drag = (motor[0]["viscous_coefficient"] + dyno.viscous_coefficient_N_m_s_per_rad) * 50.0
    assert st.electromagnetic_torque_Nm == pytest.approx(200.0 + drag, rel=1e-3)


def test_dyno_torque_is_a_first_order_lag(motor):
    tau = 0.002
    st = MotorStand(*motor, DynoParams(0.1, 0.0, tau), 0.00025)
    n = int(tau / 0.00025)
    for _ in range(n):
        st.step(0.0, 100.0, True)
    assert st.dyno_torque_Nm == pytest.approx(100.0 * (1 - math.exp(-1.0)), rel=1e-9)


SESSION = 0x5A17  # the run's session, pinned on the bench as the console does


def _bench(motor):
    s = load_bench("virtual-bench")
    vb = VirtualBench(s, *motor, FaultInjector())
    vb.expect_session(SESSION)
    db = load_database(s.dbc_path)
    tx = [Transmitter(db, name, SESSION) for name in ("HilsInverterCmd", "HilsDynoCmd")]
    return vb, tx[0], tx[1], db


def _commands(vb, ti, td, now, enable=True, speed=0.0, torque=0.0):
    vb.on_frame(ti.frame({"SpeedTarget": speed, "Enable": int(enable), "Mode": int(enable)}), now)
    return vb.on_frame(td.frame({"TorqueCmd": torque, "Enable": int(enable)}), now)


def test_drives_enable_after_the_delay_and_fault_on_command_timeout(motor):
    vb, ti, td, _ = _bench(motor)
    t = 10**12
    assert _commands(vb, ti, td, t)  # a dyno command asks for an answer
    assert not vb.dyno.enabled(t + 10 * MS)
    assert vb.dyno.enabled(t + 20 * MS) and vb.inverter.enabled(t + 20 * MS)
    vb._faults_and_watchdog(t + 21 * MS)  # 21 ms without a command
    assert vb.dyno.fault_code == FAULT_COMMAND_TIMEOUT
    assert not vb.dyno.enabled(t + 21 * MS)
    _commands(vb, ti, td, t + 30 * MS, enable=False)  # fault reset by disabling
    assert vb.dyno.fault_code == 0 and vb.inverter.fault_code == 0


def test_feedback_frames_carry_status_echo_and_valid_crc(motor):
    vb, ti, td, db = _bench(motor)
    t = 10**12
    _commands(vb, ti, td, t, torque=12.5)
    frames = vb.feedback_frames(t)
    rx = Receiver(db, ("InverterFeedback", "DynoFeedback"))
    got = dict(rx.accept(f) for f in frames)
    assert got["DynoFeedback"]["CommandEcho"] == (td.counter - 1) % 16
    assert got["InverterFeedback"]["Ready"] == 1
    vb.faults.set({"inverter_fault": True})
    vb._faults_and_watchdog(t)
    inv = dict(rx.accept(f) for f in vb.feedback_frames(t))["InverterFeedback"]
    assert inv["Fault"] == 1 and inv["FaultCode"] == 8 and inv["Ready"] == 0


def test_injected_corruption_and_frozen_counter_are_rejected(motor):
    vb, ti, td, db = _bench(motor)
    rx = Receiver(db, ("InverterFeedback", "DynoFeedback"))
    t = 10**12
    for f in vb.feedback_frames(t):
        assert rx.accept(f) is not None
    vb.faults.set({"corrupt_crc": 2})
    assert [rx.accept(f) for f in vb.feedback_frames(t)] == [None, None]
    assert rx.counts["bad_crc"] == 2 and vb.faults.corrupt_crc == 0
    vb.faults.set({"freeze_counter": True})
    for _ in range(3):
        for f in vb.feedback_frames(t):
            rx.accept(f)
    assert rx.counts["counter_repeat"] >= 4


def test_fault_specs_and_injector_validation():
    assert parse_fault_spec("stop_answering@3.5") == (3.5, {"stop_answering": True})
    assert parse_fault_spec("delay_s=0.005@2") == (2.0, {"delay_s": 0.005})
    f = FaultInjector()
    with pytest.raises(ValueError, match="unknown fault"):
        f.set({"explode": True})
    with pytest.raises(ValueError, match="drop_probability"):
        f.set({"drop_probability": 2.0})
    f.set({"drop_probability": 0.5, "freeze_counter": True})
    f.clear()
    assert f.as_dict() == FaultInjector().as_dict()
    assert np.isfinite(f.delay_s)


def test_compiled_advance_equals_single_steps(motor):
    dyno = DynoParams(0.1, 0.01, 0.001)
    a, b = MotorStand(*motor, dyno, 0.00025), MotorStand(*motor, dyno, 0.00025)
    for k in range(40):
        target, torque = 30.0 + k, 100.0 - 2 * k
        assert a.advance(4, target, torque)
        for _ in range(4):
            assert b.step(target, torque, True)
    assert a.speed_rad_per_s == pytest.approx(b.speed_rad_per_s, rel=1e-12)
    assert a.dyno_torque_Nm == pytest.approx(b.dyno_torque_Nm, rel=1e-12)
    assert a.t_s == pytest.approx(b.t_s)


_HEARTBEATS: dict[int, Transmitter] = {}


def _heartbeat(vb, db, state, now):
    """A HilsHeartbeat to ``vb`` (one transmitter per bench: its alive counter advances)."""
    tx = _HEARTBEATS.setdefault(id(vb), Transmitter(db, "HilsHeartbeat", SESSION))
    vb.on_frame(tx.frame({"State": state}), now)


def test_the_bench_enforces_the_stop_bounds_itself(motor):
    """A worker that reports STOPPING but keeps commanding torque and enable: the bench zeroes
    the dyno's torque after stop_torque_off_time_s and disables both drives with StopTimeout
    after stop_disable_time_s (models/benches/virtual-bench.toml [safety]: 30 / 150 ms)."""
    from hils.bench.virtual_bench import FAULT_STOP_TIMEOUT

    vb, ti, td, db = _bench(motor)
    t = 10**12
    _heartbeat(vb, db, 2, t)  # RUNNING
    for k in range(30):
        _commands(vb, ti, td, t + k * MS, speed=0.0, torque=300.0)
    assert vb.dyno.enabled(t + 29 * MS)
    t_stop = t + 30 * MS
    _heartbeat(vb, db, 3, t_stop)  # STOPPING
    assert vb.stop_since_ns == t_stop
    for k in range(200):
        now = t_stop + k * MS
        _commands(vb, ti, td, now, speed=0.0, torque=300.0)  # a stop that never ramps
        vb._faults_and_watchdog(now)
        if k == 29:
            assert not vb._torque_forced_off(now) and vb.dyno.enabled(now)
        if k == 31:
            assert vb._torque_forced_off(now)  # the dyno applies 0 N m from here on
    assert vb.dyno.fault_code == FAULT_STOP_TIMEOUT and vb.inverter.fault_code == FAULT_STOP_TIMEOUT
    assert not vb.dyno.enabled(t_stop + 199 * MS) and vb.stats["stop_timeouts"] == 2
    _heartbeat(vb, db, 0, t_stop + 300 * MS)  # the next run: IDLE again
    assert vb.stop_since_ns == 0


def test_an_idle_bench_drops_to_normal_priority_and_publishes_slowly(motor):
    vb, ti, td, _ = _bench(motor)
    changes = []
    vb.on_activity = changes.append
    t = 10**12
    vb._faults_and_watchdog(t)
    assert not vb.active and vb.free_run_ns == vb.heartbeat_ns  # idle from the start
    _commands(vb, ti, td, t, enable=False)
    vb._faults_and_watchdog(t)
    assert vb.active and changes == [True] and vb.free_run_ns < vb.heartbeat_ns
    vb._faults_and_watchdog(t + 900 * MS)  # commands stopped, drives disabled
    assert vb.active
    vb._faults_and_watchdog(t + 1100 * MS)  # 1 s without a command
    assert not vb.active and changes == [True, False] and vb.free_run_ns == vb.heartbeat_ns


def test_the_bench_priority_reaches_every_thread_of_the_hub():
    """The hub forwards frames from a thread it started before the bench raised its priority:
    SCHED_FIFO set on the hub's pid alone left that thread at normal priority (frames then
    waited behind any busy program: the CI's 20 ms feedback timeouts)."""
    import os
    import subprocess
    import sys

    from hils.bench.serve_virtual import BenchPriority
    from hils.timing.clock import set_fifo_priority

    if set_fifo_priority(0, 1):
        pytest.skip("SCHED_FIFO not permitted here")
    set_fifo_priority(0, 0)
    code = (
        "import threading, time; threading.Thread(target=time.sleep, args=(30,)).start(); "
        "print('up', flush=True); time.sleep(30)"
    )
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "up"
        tids = [int(t) for t in os.listdir(f"/proc/{child.pid}/task")]
        assert len(tids) == 2
        prio = BenchPriority(10, [], [child.pid])
        prio.set_active(True)
        assert prio.refused == ""
        assert all(os.sched_getscheduler(t) == os.SCHED_FIFO for t in tids)
        prio.set_active(False)
        assert all(os.sched_getscheduler(t) == os.SCHED_OTHER for t in tids)
    finally:
        child.kill()
        child.wait()


def test_keep_off_cpu_moves_every_thread_and_restores_them():
    import os
    import threading

    from hils.timing.clock import keep_off_cpu, restore_affinity

    cpus = os.sched_getaffinity(0)
    if len(cpus) < 2:
        pytest.skip("one CPU only")
    cpu = max(cpus)
    stop = threading.Event()
    th = threading.Thread(target=stop.wait)
    th.start()
    try:
        moved = keep_off_cpu(cpu)
        tids = [int(t) for t in os.listdir("/proc/self/task")]
        assert th.native_id in moved and len(moved) == len(tids)
        assert all(cpu not in os.sched_getaffinity(t) for t in tids)
        restore_affinity(moved)
        assert all(os.sched_getaffinity(t) == cpus for t in tids)
        assert keep_off_cpu(-1) == {}
    finally:
        stop.set()
        th.join()
