"""The virtual bench: inverter, motor, dynamometer, resolver and torque meter in one process.

It speaks the bench protocol (``models/benches/<name>.dbc``) on a python-can bus exactly as the
real bench's control PC would. ``hils bench virtual`` runs it with a socketcand-protocol hub on
127.0.0.1 (``socketcand_server.SocketcandHub``) that the HILS worker reaches with python-can's
``socketcand`` interface, across processes and loopback only.

Timing: the bench answers each ``HilsDynoCmd`` (the second command of a period) at once with
``InverterFeedback`` and ``DynoFeedback``, after advancing its physics to the present in fixed
sub-steps (``PHYSICS_STEP_S``); with no commands it publishes on its own every
``FREE_RUN_PERIODS`` command periods. Each feedback echoes the alive counter of the last
command it saw (``CommandEcho``), so the worker can measure the true round trip.

Drive behaviour (both drives): Ready = 1 while not faulted. ``Enable`` = 1 switches the drive
on after ``enable_delay_s`` (Enabled = 1); ``Enable`` = 0 switches it off at once: the
dynamometer's torque goes to zero and the inverter performs a quick stop (speed target 0).
Bench-side watchdog: no valid command for ``command_timeout_s`` while a drive is enabled faults
both drives (FaultCode ``FAULT_COMMAND_TIMEOUT``). A fault disables the drive at once and
latches; it clears when the HILS sends ``Enable`` = 0 and the cause is gone (fault reset by
disabling).

Stop bounds (the bench file's ``[safety]``, enforced here as a real bench controller must,
independently of the worker): from the first ``HilsHeartbeat`` reporting STOPPING, STOPPED or
FAULTED, the dynamometer's torque is forced to zero after ``stop_torque_off_time_s`` and both
drives are disabled with FaultCode ``StopTimeout`` if still enabled after
``stop_disable_time_s``.

Activity: the bench is *active* while a drive is enabled or a command came within
``IDLE_AFTER_S``; the optional ``on_activity(active)`` hook (``serve_virtual`` raises the
process to SCHED_FIFO while active and drops it to normal priority while idle) is called on
each change, and an idle bench publishes on its own only every heartbeat period.
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Mapping
from typing import Any, cast

import can
import numpy as np

from .bench_session import SessionGate
from .faults import FAULT_CODE_DYNO_INTERNAL, FAULT_CODE_INVERTER_INTERNAL, FaultInjector
from .motor_stand import DynoParams, MotorStand, sensor_readings
from .protocol import (
    BENCH_HEARTBEAT,
    COMMAND_MESSAGES,
    DYNO_FEEDBACK,
    FRAME_LENGTH_BYTES,
    HILS_DYNO_CMD,
    HILS_HEARTBEAT,
    HILS_INVERTER_CMD,
    INVERTER_FEEDBACK,
    Receiver,
    Transmitter,
    load_database,
)
from .settings import BenchSettings
from .socketcand_client import CANFD_BRS, HilsSocketcandBus, TxRecords

PHYSICS_STEP_S = 0.00025  # E: 4 sub-steps per 1 ms period, well inside the 200 Hz current loop
MAX_CATCH_UP_STEPS = 400  # after a stall longer than 100 ms the bench drops the lost time
PARENT_CHECK_LOOPS = 1000  # ~1 s: the bench exits when the process that started it died
MAX_FRAMES_PER_ANSWER = 64  # frames handled before an answer is forced out
FREE_RUN_PERIODS = 1.5  # publish on its own when no command came for this many periods
PRE_INTEGRATE_GUARD_S = 0.00003  # E: idle-time integration stops this long before the next
# command is due (arrival jitter), so that the answer rarely has a sub-step left to integrate
NS_PER_S = 1_000_000_000
FAULT_COMMAND_TIMEOUT = 1  # DBC FaultCode "CommandTimeout"
FAULT_STOP_TIMEOUT = 9  # DBC FaultCode "StopTimeout"
HILS_STOPPING_STATES = (3, 4, 5)  # HilsHeartbeat.State STOPPING, STOPPED, FAULTED
IDLE_AFTER_S = 1.0  # no command for this long and both drives disabled: the bench is idle
BENCH_STARTING, BENCH_READY, BENCH_RUNNING, BENCH_FAULT = 0, 1, 2, 3
SPEED_FEEDBACK_LIMIT = 327.6  # rad/s, the SpeedMeasured signal's range
TORQUE_FEEDBACK_LIMIT = 1638.0  # N m, the TorqueMeasured signal's range
FEEDBACK_FIELDS = ("SpeedMeasured", "Ready", "Enabled", "Fault", "FaultCode", "CommandEcho")
DYNO_FEEDBACK_FIELDS = ("TorqueMeasured", "Ready", "Enabled", "Fault", "FaultCode", "CommandEcho")
CRC_CORRUPTION_XOR = 0xA5  # injected CRC fault: byte 7 XOR this


class Drive:
    """Enable / enabled / fault of one drive (inverter or dynamometer)."""

    def __init__(self, enable_delay_s: float) -> None:
        self.enable_delay_ns = int(enable_delay_s * NS_PER_S)
        self.enable_cmd = False
        self.enable_since_ns = 0
        self.fault_code = 0

    def command(self, enable: bool, now_ns: int, fault_cause_active: bool) -> None:
        if enable and not self.enable_cmd:
            self.enable_since_ns = now_ns
        self.enable_cmd = enable
        if not enable and self.fault_code and not fault_cause_active:
            self.fault_code = 0

    def enabled(self, now_ns: int) -> bool:
        return (
            self.enable_cmd
            and not self.fault_code
            and now_ns - self.enable_since_ns >= self.enable_delay_ns
        )


class VirtualBench:
    """The bench behind the protocol; ``serve(bus)`` runs it until ``stop()``."""

    def __init__(
        self,
        settings: BenchSettings,
        motor: Mapping[str, float],
        inverter: Mapping[str, float],
        faults: FaultInjector | None = None,
    ) -> None:
        self.settings = settings
        v = settings.virtual
        d = v.dynamometer
        self.stand = MotorStand(
            motor,
            inverter,
            DynoParams(
                d.rotor_inertia_kg_m2,
                d.viscous_coefficient_Nm_s_per_rad,
                max(d.torque_lag_time_constant_s, 1e-9),
            ),
            PHYSICS_STEP_S,
        )
        db = load_database(settings.dbc_path)
        self.rx = Receiver(db, COMMAND_MESSAGES)
        self.tx_inverter = Transmitter(db, INVERTER_FEEDBACK)
        self.tx_dyno = Transmitter(db, DYNO_FEEDBACK)
        self.tx_heartbeat = Transmitter(db, BENCH_HEARTBEAT)
        self.tx_inverter.require_signals(FEEDBACK_FIELDS)  # encoded positionally below
        self.tx_dyno.require_signals(DYNO_FEEDBACK_FIELDS)
        self.tx_heartbeat.require_signals(("BenchState",))
        self.rx.require_signals(HILS_INVERTER_CMD, ("SpeedTarget", "Enable", "Mode"))
        self.rx.require_signals(HILS_DYNO_CMD, ("TorqueCmd", "Enable"))
        self._cmd_inverter: Any = self.rx.record(HILS_INVERTER_CMD)  # decoded in place
        self._cmd_dyno: Any = self.rx.record(HILS_DYNO_CMD)
        self._hils_heartbeat: Any = self.rx.record(HILS_HEARTBEAT)
        self.rx.require_signals(HILS_HEARTBEAT, ("State",))
        self.gate = SessionGate(  # the session rule (bench_session.py)
            self.rx,
            (self.tx_inverter, self.tx_dyno, self.tx_heartbeat),
            self._hils_heartbeat,
            int(settings.command_timeout_s * NS_PER_S),
        )
        brs = settings.bus.is_fd and settings.bus.data_bitrate_bit_per_s > (
            settings.bus.bitrate_bit_per_s
        )
        self._fd_flags = [
            (CANFD_BRS if brs else 0) if tx.is_fd else None
            for tx in (self.tx_inverter, self.tx_dyno, self.tx_heartbeat)
        ]
        self._records: TxRecords | None = None  # send records of the lean path (serve)
        self._answer_rx_ns = 0  # arrival of the dyno command being answered
        self._answer = False  # a frame of the current poll asks for an answer
        self.faults = faults or FaultInjector(
            drop_probability=v.frame_drop_probability,
            corrupt_crc=-1 if v.crc_corruption_probability >= 1.0 else 0,
        )
        self.crc_corruption_probability = v.crc_corruption_probability
        self.rng = np.random.default_rng(v.noise_seed)
        self.inverter = Drive(v.enable_delay_s)
        self.dyno = Drive(v.enable_delay_s)
        self.speed_target = 0.0
        self.torque_cmd = 0.0
        self.echo_inverter = 0
        self.echo_dyno = 0
        self.last_cmd_ns = 0
        self.t_phys_ns = 0
        self.period_ns = int(settings.command_period_s * NS_PER_S)
        self.heartbeat_ns = int(settings.heartbeat_period_s * NS_PER_S)
        self.timeout_ns = int(settings.command_timeout_s * NS_PER_S)
        self.last_publish_ns = 0
        self.next_heartbeat_ns = 0
        self.delayed: deque[tuple[int, can.Message]] = deque()
        self.first_enable_ns = 0
        self.schedule: list[tuple[float, dict[str, Any]]] = []
        self.stats = {
            "published": 0,
            "dropped": 0,
            "corrupted": 0,
            "solver_resets": 0,
            "stop_timeouts": 0,
        }
        self.running = True
        self.torque_meter_Nm = 0.0
        self.speed_reading = 0.0
        self.hils_state = -1  # last HilsHeartbeat.State (-1: none yet)
        self.stop_since_ns = 0  # first heartbeat of the current stop (0: not stopping)
        self.torque_off_ns = int(settings.safety.stop_torque_off_time_s * NS_PER_S)
        self.disable_ns = int(settings.safety.stop_disable_time_s * NS_PER_S)
        self.active = False
        self.on_activity: Any = None  # callable(active: bool), see the module docstring
        self.idle_after_ns = int(IDLE_AFTER_S * NS_PER_S)
        self.free_run_ns = self.heartbeat_ns  # own publishing period: heartbeat while idle
        from hils.timing.latency import Histogram

        self.answer_us = Histogram()  # dyno command received -> feedback sent, in this process

    # ------------------------------------------------------------------ inputs
    def expect_session(self, session: int, now_ns: int | None = None) -> None:
        """Pin the run's session (0: none, back to latching it from the first heartbeat):
        only its frames act, the feedback carries it (``bench_session.SessionGate``)."""
        self.gate.pin(session, time.monotonic_ns() if now_ns is None else now_ns)

    @property
    def session(self) -> int:
        """The session accepted now (pinned or latched), 0 = none."""
        return self.gate.session

    def on_frame(self, msg: can.Message, now_ns: int) -> bool:
        """Handle one received ``can.Message``; True when it asks for an answer."""
        if msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
            self.rx.accept(msg, now_ns)  # counted (unknown_id / bad_length)
            return False
        return self.on_payload(msg.arbitration_id, msg.data, now_ns)

    def on_payload(self, frame_id: int, data: Any, now_ns: int) -> bool:
        """Handle one received frame (SocketCAN id, data bytes, arrival time); True when it
        asks for an answer (a dyno command of the accepted session)."""
        rec = self.rx.accept_payload(frame_id, data, now_ns)
        if rec is None:
            return False
        disabled = not (self.inverter.enable_cmd or self.dyno.enable_cmd)
        if not self.gate.admit(rec, now_ns, disabled):
            return False
        f = self.faults
        if rec is self._cmd_inverter:
            self.advance(now_ns)
            self.speed_target = float(rec.SpeedTarget)
            self.inverter.command(bool(rec.Enable) and rec.Mode == 1, now_ns, f.inverter_fault)
            self.echo_inverter = rec.counter
            self.last_cmd_ns = now_ns
        elif rec is self._cmd_dyno:
            self.advance(now_ns)
            self.torque_cmd = float(rec.TorqueCmd)
            self.dyno.command(bool(rec.Enable), now_ns, f.dyno_fault)
            self.echo_dyno = rec.counter
            self.last_cmd_ns = now_ns
            if self.dyno.enable_cmd and not self.first_enable_ns:
                self.first_enable_ns = now_ns
            self._answer_rx_ns = now_ns
            return True
        elif rec is self._hils_heartbeat:
            self.on_hils_state(int(rec.State), now_ns)
        return False

    def on_hils_state(self, state: int, now_ns: int) -> None:
        """The worker's safety state from its heartbeat: a stop starts the bench's own clock."""
        self.hils_state = state
        if state in HILS_STOPPING_STATES:
            if not self.stop_since_ns:
                self.stop_since_ns = now_ns
        else:
            self.stop_since_ns = 0

    # ------------------------------------------------------------------ physics
    def advance(self, now_ns: int) -> None:
        """Integrate the shaft from the last time to ``now_ns`` in fixed sub-steps."""
        step_ns = int(PHYSICS_STEP_S * NS_PER_S)
        if self.t_phys_ns == 0:
            self.t_phys_ns = now_ns
        n = (now_ns - self.t_phys_ns) // step_ns
        if n > MAX_CATCH_UP_STEPS:
            self.t_phys_ns = now_ns - MAX_CATCH_UP_STEPS * step_ns
            n = MAX_CATCH_UP_STEPS
        inv_on = self.inverter.enabled(now_ns)
        dyno_on = self.dyno.enabled(now_ns)
        target = self.speed_target if inv_on else 0.0
        torque = self.torque_cmd if dyno_on and not self._torque_forced_off(now_ns) else 0.0
        if not self.stand.advance(int(n), target, torque):
            self.stats["solver_resets"] += 1
        self.t_phys_ns += n * step_ns

    def _faults_and_watchdog(self, now_ns: int) -> None:
        f = self.faults
        if f.inverter_fault:
            self.inverter.fault_code = FAULT_CODE_INVERTER_INTERNAL
        if f.dyno_fault:
            self.dyno.fault_code = FAULT_CODE_DYNO_INTERNAL
        active = self.inverter.enable_cmd or self.dyno.enable_cmd
        if active and self.last_cmd_ns and now_ns - self.last_cmd_ns > self.timeout_ns:
            for drive in (self.inverter, self.dyno):
                drive.fault_code = drive.fault_code or FAULT_COMMAND_TIMEOUT
                drive.enable_cmd = False
        if self.stop_since_ns and now_ns - self.stop_since_ns > self.disable_ns:
            for drive in (self.inverter, self.dyno):
                if drive.enable_cmd:
                    if not drive.fault_code:  # latched until Enable = 0: counted once
                        drive.fault_code = FAULT_STOP_TIMEOUT
                        self.stats["stop_timeouts"] += 1
                    drive.enable_cmd = False
        self._activity(now_ns)
        if self.schedule and self.first_enable_ns:
            t = (now_ns - self.first_enable_ns) / NS_PER_S
            while self.schedule and self.schedule[0][0] <= t:
                f.set(self.schedule.pop(0)[1])

    def _torque_forced_off(self, now_ns: int) -> bool:
        """The stop bound on the dyno's torque has passed (the bench zeroes it itself)."""
        return bool(self.stop_since_ns) and now_ns - self.stop_since_ns > self.torque_off_ns

    def _activity(self, now_ns: int) -> None:
        active = (
            self.inverter.enable_cmd
            or self.dyno.enable_cmd
            or (self.last_cmd_ns > 0 and now_ns - self.last_cmd_ns < self.idle_after_ns)
        )
        if active is self.active:
            return
        self.active = active
        self.free_run_ns = int(FREE_RUN_PERIODS * self.period_ns) if active else self.heartbeat_ns
        if self.on_activity is not None:
            self.on_activity(active)

    # ------------------------------------------------------------------ outputs
    def readings(self) -> tuple[float, float]:
        """Resolver speed [rad/s] and torque-meter torque [N m] as the sensors give them
        (``motor_stand.sensor_readings``), clamped to what the feedback frames carry."""
        w_read, t_read = sensor_readings(self.stand, self.settings.virtual, self.rng)
        self.speed_reading = min(max(w_read, -SPEED_FEEDBACK_LIMIT), SPEED_FEEDBACK_LIMIT)
        self.torque_meter_Nm = min(max(t_read, -TORQUE_FEEDBACK_LIMIT), TORQUE_FEEDBACK_LIMIT)
        return self.speed_reading, self.torque_meter_Nm

    def _encode(self, tx: Transmitter, buf: bytearray, *values: Any) -> None:
        """Encode one feedback frame into ``buf`` (values in DBC order), with the injected
        faults: a frozen alive counter, a corrupted CRC."""
        f = self.faults
        if f.freeze_counter:
            tx.counter = 0
        tx.encode_into(buf, 0, *values)
        corrupt = f.corrupt_crc != 0 or (
            self.crc_corruption_probability > 0
            and self.rng.random() < self.crc_corruption_probability
        )
        if corrupt:
            buf[FRAME_LENGTH_BYTES - 1] ^= CRC_CORRUPTION_XOR
            self.stats["corrupted"] += 1
            if f.corrupt_crc > 0:
                f.corrupt_crc -= 1

    def _message(self, tx: Transmitter, data: bytearray) -> can.Message:
        return can.Message(
            arbitration_id=tx.frame_id,
            is_extended_id=False,
            is_fd=tx.is_fd,
            bitrate_switch=bool(self._fd_flags[0]),
            dlc=FRAME_LENGTH_BYTES,
            data=data,
        )

    def _frame(self, tx: Transmitter, values: dict[str, Any]) -> can.Message:
        buf = bytearray(FRAME_LENGTH_BYTES)
        self._encode(tx, buf, *(values[name] for name in tx.signal_names))
        return self._message(tx, buf)

    def _encode_feedback(self, now_ns: int, inverter_buf: bytearray, dyno_buf: bytearray) -> None:
        """InverterFeedback and DynoFeedback of the present state into the two buffers."""
        speed, torque = self.readings()
        inv, dyno = self.inverter, self.dyno
        self._encode(  # FEEDBACK_FIELDS
            self.tx_inverter,
            inverter_buf,
            speed,
            0 if inv.fault_code else 1,
            1 if inv.enabled(now_ns) else 0,
            1 if inv.fault_code else 0,
            inv.fault_code,
            self.echo_inverter,
        )
        self._encode(  # DYNO_FEEDBACK_FIELDS
            self.tx_dyno,
            dyno_buf,
            torque,
            0 if dyno.fault_code else 1,
            1 if dyno.enabled(now_ns) else 0,
            1 if dyno.fault_code else 0,
            dyno.fault_code,
            self.echo_dyno,
        )

    def feedback_frames(self, now_ns: int) -> list[can.Message]:
        inverter_buf, dyno_buf = bytearray(FRAME_LENGTH_BYTES), bytearray(FRAME_LENGTH_BYTES)
        self._encode_feedback(now_ns, inverter_buf, dyno_buf)
        return [
            self._message(self.tx_inverter, inverter_buf),
            self._message(self.tx_dyno, dyno_buf),
        ]

    def bench_state(self, now_ns: int) -> int:
        if self.inverter.fault_code or self.dyno.fault_code:
            return BENCH_FAULT
        if self.inverter.enabled(now_ns) or self.dyno.enabled(now_ns):
            return BENCH_RUNNING
        return BENCH_READY

    def _emit(self, bus: can.BusABC, msg: can.Message, now_ns: int) -> None:
        f = self.faults
        if f.stop_answering:
            return
        if f.drop_probability > 0 and self.rng.random() < f.drop_probability:
            self.stats["dropped"] += 1
            return
        if f.delay_s > 0:
            self.delayed.append((now_ns + int(f.delay_s * NS_PER_S), msg))
            return
        bus.send(msg)
        self.stats["published"] += 1

    def publish(self, bus: can.BusABC, now_ns: int) -> None:
        """Feedback of the present state (and the heartbeat when due). On the lean path (the
        project's socketcand bus, no drop/delay/silence injected) the frames are encoded into
        preallocated send records and leave in one ``send``."""
        self.advance(now_ns)
        self._faults_and_watchdog(now_ns)
        if self.gate.session:
            # after the frames that were waiting have been handled (as the watchdog): a stall
            # of the bench itself is not silence of the session whose frames were queued
            self.gate.release_if_silent(now_ns)  # the feedback carries 0 once released
        heartbeat_due = now_ns >= self.next_heartbeat_ns
        records = self._records
        f = self.faults
        if records is not None and not (f.stop_answering or f.drop_probability > 0 or f.delay_s):
            p = records.payloads
            self._encode_feedback(now_ns, p[0], p[1])
            count = 2
            if heartbeat_due:
                self._encode(self.tx_heartbeat, p[2], self.bench_state(now_ns))
                count = 3
            cast(HilsSocketcandBus, bus).send_records(records, count)
            self.stats["published"] += count
        else:
            for msg in self.feedback_frames(now_ns):
                self._emit(bus, msg, now_ns)
            if heartbeat_due:
                hb = self._frame(self.tx_heartbeat, {"BenchState": self.bench_state(now_ns)})
                self._emit(bus, hb, now_ns)
        self.last_publish_ns = now_ns
        if heartbeat_due:
            self.next_heartbeat_ns = now_ns + self.heartbeat_ns

    def _send_delayed(self, bus: can.BusABC, now_ns: int) -> None:
        while self.delayed and self.delayed[0][0] <= now_ns:
            bus.send(self.delayed.popleft()[1])
            self.stats["published"] += 1

    # ------------------------------------------------------------------ the loop
    def serve(self, bus: can.BusABC) -> None:
        """Answer commands and publish feedback until ``stop()``.

        Every frame waiting on the bus is handled before answering (latest-value semantics, as
        a drive's control board reads its receive mailboxes), so a burst after a stall is
        answered once, with the newest commands, instead of building a backlog. On the
        project's socketcand bus frames go from its receive buffer to ``on_payload`` without
        ``can.Message`` objects; ``answer_us`` is from the arrival of the read that brought the
        dyno command to the feedback's ``send`` returning. Between commands the shaft is
        integrated up to the present once, shortly before the next command is due: the same
        sub-steps with the same held commands as at its arrival (``advance`` keeps a fixed step
        grid), done off the answer path.
        """
        fast = isinstance(bus, HilsSocketcandBus)
        if fast:
            txs = (self.tx_inverter, self.tx_dyno, self.tx_heartbeat)
            self._records = TxRecords(
                [
                    (tx.frame_id, FRAME_LENGTH_BYTES, flags)
                    for tx, flags in zip(txs, self._fd_flags, strict=True)
                ]
            )
        step_ns = int(PHYSICS_STEP_S * NS_PER_S)
        guard_ns = int(PRE_INTEGRATE_GUARD_S * NS_PER_S)
        pre_ns = 0  # idle-time integration due (0: none pending)
        parent = os.getppid()
        loops = 0
        while self.running:
            loops += 1
            if loops % PARENT_CHECK_LOOPS == 0 and os.getppid() != parent:
                break  # whoever started the bench is gone (a crashed console or test)
            now = time.monotonic_ns()
            due = self.last_publish_ns + self.free_run_ns
            if self.delayed:
                due = min(due, self.delayed[0][0])
            wake = min(due, pre_ns) if pre_ns else due
            timeout_s = max(0.0, (wake - now) / NS_PER_S)
            if fast:
                self._answer = False
                cast(HilsSocketcandBus, bus).poll(self._handle, timeout_s, MAX_FRAMES_PER_ANSWER)
                answer, t_rx = self._answer, self._answer_rx_ns
            else:
                answer, t_rx = self._receive(bus, timeout_s)
            now = time.monotonic_ns()
            if answer:
                self.publish(bus, now)
                self.answer_us.add_ns(time.monotonic_ns() - t_rx)
                # integrate in the idle time through the last sub-step boundary before the next
                # command is due: the shaft is then at most a sub-step behind at its arrival
                k = (t_rx + self.period_ns - guard_ns - self.t_phys_ns) // step_ns
                pre_ns = self.t_phys_ns + k * step_ns if k > 0 else 0
            elif now >= self.last_publish_ns + self.free_run_ns:
                self.publish(bus, now)
            elif pre_ns and now >= pre_ns:
                self.advance(now)  # the same sub-steps as at the arrival, earlier
                pre_ns = 0
            if self.delayed:
                self._send_delayed(bus, now)

    def _handle(self, frame_id: int, data: bytes, t_ns: int) -> None:
        if self.on_payload(frame_id, data, t_ns):
            self._answer = True

    def _receive(self, bus: can.BusABC, timeout_s: float) -> tuple[bool, int]:
        """The python-can path: every frame waiting (the first within ``timeout_s``)."""
        msg = bus.recv(timeout=timeout_s)
        t_rx = time.monotonic_ns()
        answer = False
        handled = 0
        while msg is not None:
            answer = self.on_frame(msg, time.monotonic_ns()) or answer
            handled += 1
            if handled >= MAX_FRAMES_PER_ANSWER:
                break
            msg = bus.recv(timeout=0.0)
        return answer, t_rx

    def stop(self) -> None:
        self.running = False

    def status(self) -> dict[str, Any]:
        now = time.monotonic_ns()
        return {
            "state": self.bench_state(now),
            "speed_rad_per_s": self.stand.speed_rad_per_s,
            "dyno_torque_Nm": self.stand.dyno_torque_Nm,
            "inverter_enabled": self.inverter.enabled(now),
            "dyno_enabled": self.dyno.enabled(now),
            "inverter_fault_code": self.inverter.fault_code,
            "dyno_fault_code": self.dyno.fault_code,
            "active": self.active,
            "hils_state": self.hils_state,
            "rx_accepted": self.rx.accepted,
            "rx_rejected": dict(self.rx.counts),
            "answer_us": {
                k: self.answer_us.to_dict()[k] for k in ("count", "p50_us", "p99_us", "max_us")
            },
            **self.stats,
        }
