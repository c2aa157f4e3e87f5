"""The worker's side of the bench protocol: commands out, feedback in, link health.

Every period the worker sends ``HilsInverterCmd`` (speed target, enable, mode) and
``HilsDynoCmd`` (load torque, enable), and every heartbeat period ``HilsHeartbeat`` (its safety
state), all carrying the run's session value. It accepts ``InverterFeedback``, ``DynoFeedback``
and ``BenchHeartbeat`` of that session only; a frame with a bad CRC, another session, a
repeated or skipped alive counter, a wrong length or an unknown id is counted and dropped by
``protocol.Receiver`` and never updates the values here.

Lean path: on the project's socketcand bus (``HilsSocketcandBus``) the two commands are encoded
by the struct codec straight into preallocated send records and leave in ONE ``send``, and
feedback frames are handed from the receive buffer to the ``Receiver`` without ``can.Message``
objects (``bus.poll``); the decoded values live in the Receiver's records (slotted objects,
updated in place). Any other python-can bus gets preallocated ``can.Message`` objects whose
data the codec overwrites (python-can's ``send`` copies or writes out synchronously).

Link loss: a socket error or a closed hub (``BenchLinkLost``, any ``can.CanError``) never
raises out of these methods: ``lost`` takes the cause text, sending and receiving stop, and the
feedback age grows until the supervisor's watchdog trips (the worker can also trip at once on
``lost``). Every method stays safe to call afterwards.

Feedback age: the time since the *older* of the last accepted inverter and dynamometer
feedbacks (both are needed to close the loop), which the safety supervisor's watchdog compares
with the bench's ``feedback_timeout_s``.

Round trip: each feedback frame echoes the alive counter of the last command it answered
(``CommandEcho``), so the round trip is the time from sending ``HilsDynoCmd`` with counter c to
receiving the ``DynoFeedback`` that echoes c (4-bit counters are unambiguous within 16 periods).
"""

from __future__ import annotations

import math
import time
from typing import Any

import can

from hils.bench.protocol import (
    BENCH_HEARTBEAT,
    COUNTER_MASK,
    COUNTER_MODULUS,
    DYNO_FEEDBACK,
    FEEDBACK_MESSAGES,
    FRAME_LENGTH_BYTES,
    HILS_DYNO_CMD,
    HILS_HEARTBEAT,
    HILS_INVERTER_CMD,
    INVERTER_FEEDBACK,
    Receiver,
    Transmitter,
    load_database,
)
from hils.bench.settings import BenchSettings
from hils.bench.socketcand_client import CANFD_BRS, BenchLinkLost, HilsSocketcandBus, TxRecords
from hils.timing.latency import Histogram

MODE_SPEED_CONTROL = 1  # HilsInverterCmd.Mode: 0 off, 1 speed control
NS_PER_S = 1_000_000_000
NS_PER_US = 1000.0
MAX_FRAMES_PER_POLL = 64  # frames taken from the bus per poll; the rest waits for the next one


class BenchLink:
    """Commands and feedback of one bench over one python-can bus, for one session.

    ``session``: the run's session value (``protocol.new_session()``, the value the console
    pinned on the bench); every frame sent carries it and only feedback carrying it is accepted.
    """

    def __init__(self, bus: can.BusABC, settings: BenchSettings, session: int) -> None:
        self.bus = bus
        self.settings = settings
        db = load_database(settings.dbc_path)
        self.db = db
        self.session = session
        self.tx_inverter = Transmitter(db, HILS_INVERTER_CMD, session)
        self.tx_dyno = Transmitter(db, HILS_DYNO_CMD, session)
        self.tx_heartbeat = Transmitter(db, HILS_HEARTBEAT, session)
        self.rx = Receiver(db, FEEDBACK_MESSAGES, session=session)
        # the loop encodes positionally and reads the records by signal name: checked here once
        self.tx_inverter.require_signals(("SpeedTarget", "Enable", "Mode"))
        self.tx_dyno.require_signals(("TorqueCmd", "Enable"))
        self.tx_heartbeat.require_signals(("State",))
        feedback = ("Ready", "Fault", "FaultCode", "CommandEcho")
        self.rx.require_signals(INVERTER_FEEDBACK, ("SpeedMeasured", *feedback))
        self.rx.require_signals(DYNO_FEEDBACK, ("TorqueMeasured", *feedback))
        self.rx.require_signals(BENCH_HEARTBEAT, ("BenchState",))
        # decoded records (slotted, one attribute per DBC signal), updated in place
        self._inv: Any = self.rx.record(INVERTER_FEEDBACK)
        self._dyn: Any = self.rx.record(DYNO_FEEDBACK)
        self._bhb: Any = self.rx.record(BENCH_HEARTBEAT)
        self._bus: Any = bus  # HilsSocketcandBus on the fast path
        self.heartbeat_period_ns = int(settings.heartbeat_period_s * NS_PER_S)
        self.next_heartbeat_ns = 0
        self.speed_measured_rad_per_s = 0.0
        self.torque_measured_Nm = 0.0
        self.bench_state = -1
        self.tx_errors = 0
        self.sent_frames = 0
        self.lost: str | None = None  # cause text once the link is lost
        self.round_trip_us = Histogram()
        self._dyno_sent_ns = [0] * COUNTER_MODULUS
        self._fast = isinstance(bus, HilsSocketcandBus)
        brs = settings.bus.is_fd and settings.bus.data_bitrate_bit_per_s > (
            settings.bus.bitrate_bit_per_s
        )
        txs = (self.tx_inverter, self.tx_dyno, self.tx_heartbeat)
        if self._fast:
            flags = [(CANFD_BRS if brs else 0) if tx.is_fd else None for tx in txs]
            self._cmd_records = TxRecords(
                [
                    (tx.frame_id, FRAME_LENGTH_BYTES, f)
                    for tx, f in zip(txs[:2], flags[:2], strict=True)
                ]
            )
            self._hb_records = TxRecords([(txs[2].frame_id, FRAME_LENGTH_BYTES, flags[2])])
            self._cmd_payloads = self._cmd_records.payloads
            self._hb_payload = self._hb_records.payloads[0]
        else:
            self._messages = [
                can.Message(
                    arbitration_id=tx.frame_id,
                    is_extended_id=False,
                    is_fd=tx.is_fd,
                    bitrate_switch=tx.is_fd and brs,
                    dlc=FRAME_LENGTH_BYTES,
                    data=bytearray(FRAME_LENGTH_BYTES),
                )
                for tx in txs
            ]

    # ------------------------------------------------------------------ receive
    def on_payload(self, frame_id: int, data: Any, now_ns: int) -> None:
        """One received frame (SocketCAN id, data bytes, arrival time)."""
        rec = self.rx.accept_payload(frame_id, data, now_ns)
        if rec is None:
            return
        if rec is self._inv:
            self.speed_measured_rad_per_s = float(rec.SpeedMeasured)
        elif rec is self._dyn:
            self.torque_measured_Nm = float(rec.TorqueMeasured)
            echo = rec.CommandEcho
            sent = self._dyno_sent_ns[echo]
            if sent:
                self.round_trip_us.add((now_ns - sent) / NS_PER_US)
                self._dyno_sent_ns[echo] = 0
        elif rec is self._bhb:
            self.bench_state = int(rec.BenchState)

    def on_frame(self, msg: can.Message, now_ns: int) -> None:
        """One received ``can.Message`` (the generic python-can path)."""
        if msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
            self.rx.accept(msg, now_ns)  # counted as unknown_id / bad_length
            return
        self.on_payload(msg.arbitration_id, msg.data, now_ns)

    def _lose(self, exc: BaseException) -> None:
        if self.lost is None:
            self.lost = str(exc) or type(exc).__name__

    def poll(self) -> int:
        """Take every frame waiting on the bus without blocking; returns how many."""
        if self.lost is not None:
            return 0
        try:
            if self._fast:
                return self._bus.poll(self.on_payload, 0.0, MAX_FRAMES_PER_POLL)
            n = 0
            while n < MAX_FRAMES_PER_POLL:
                msg = self.bus.recv(timeout=0.0)
                if msg is None:
                    break
                self.on_frame(msg, time.monotonic_ns())
                n += 1
            return n
        except (can.CanError, OSError) as exc:
            self._lose(exc)
            return 0

    def receive_until(self, deadline_ns: int) -> None:
        """Wait for frames until ``deadline_ns`` (monotonic), handling each as it arrives.

        The worker's idle time between its step and its next deadline: frames are stamped when
        they arrive (a true round trip), and the loop never waits past the deadline. Returns at
        once when the link is lost (the worker's clock then sleeps to the deadline).
        """
        try:
            while self.lost is None:
                remaining = deadline_ns - time.monotonic_ns()
                if remaining <= 0:
                    return
                if self._fast:
                    self._bus.poll(self.on_payload, remaining / NS_PER_S, MAX_FRAMES_PER_POLL)
                else:
                    msg = self.bus.recv(timeout=remaining / NS_PER_S)
                    if msg is not None:
                        self.on_frame(msg, time.monotonic_ns())
        except (can.CanError, OSError) as exc:
            self._lose(exc)

    # ------------------------------------------------------------------ state
    def feedback_age_s(self, now_ns: int) -> float:
        oldest = min(self._inv.rx_ns, self._dyn.rx_ns)  # arrival stamps of accepted frames
        if oldest == 0:
            return math.inf
        return (now_ns - oldest) / NS_PER_S

    @property
    def inverter_ready(self) -> bool:
        return bool(self._inv.Ready)

    @property
    def dyno_ready(self) -> bool:
        return bool(self._dyn.Ready)

    @property
    def inverter_fault(self) -> bool:
        return bool(self._inv.Fault)

    @property
    def dyno_fault(self) -> bool:
        return bool(self._dyn.Fault)

    @property
    def fault_codes(self) -> tuple[int, int]:
        return int(self._inv.FaultCode), int(self._dyn.FaultCode)

    @property
    def inverter(self) -> dict[str, Any]:
        """The last accepted InverterFeedback as a dict (empty before the first; diagnostics)."""
        return self._inv.as_dict() if self._inv.rx_ns else {}

    @property
    def dyno(self) -> dict[str, Any]:
        """The last accepted DynoFeedback as a dict (empty before the first; diagnostics)."""
        return self._dyn.as_dict() if self._dyn.rx_ns else {}

    def link_alive(self, now_ns: int) -> bool:
        return self.lost is None and self.feedback_age_s(now_ns) <= self.settings.feedback_timeout_s

    # ------------------------------------------------------------------ send
    def _send_failed(self, exc: BaseException, frames: int) -> None:
        """Count the frames not sent; a lost connection (or any OSError) loses the link, a
        refused frame of a healthy bus (e.g. a full transmit queue) does not."""
        self.tx_errors += frames
        if isinstance(exc, BenchLinkLost | OSError):
            self._lose(exc)

    def send_commands(
        self, speed_target_rad_per_s: float, torque_Nm: float, enable: bool, now_ns: int
    ) -> None:
        """The two cyclic commands (values already clamped and finite: the safety's output)."""
        if self.lost is not None:
            return
        en = 1 if enable else 0
        mode = MODE_SPEED_CONTROL if enable else 0
        counter = self.tx_dyno.counter  # the counter this period's HilsDynoCmd carries
        if self._fast:
            p = self._cmd_payloads
            self.tx_inverter.encode_into(p[0], 0, speed_target_rad_per_s, en, mode)
            self.tx_dyno.encode_into(p[1], 0, torque_Nm, en)
            try:
                self._bus.send_records(self._cmd_records, 2)
            except (can.CanError, OSError) as exc:
                self._send_failed(exc, 2)
                return
            self.sent_frames += 2
        else:
            m_inv, m_dyn = self._messages[0], self._messages[1]
            self.tx_inverter.encode_into(m_inv.data, 0, speed_target_rad_per_s, en, mode)
            self.tx_dyno.encode_into(m_dyn.data, 0, torque_Nm, en)
            for m in (m_inv, m_dyn):
                try:
                    self.bus.send(m, timeout=0.0)
                except (can.CanError, OSError) as exc:
                    self._send_failed(exc, 1)
                    if m is m_dyn or self.lost is not None:
                        return
                    continue
                self.sent_frames += 1
        self._dyno_sent_ns[counter & COUNTER_MASK] = time.monotonic_ns()

    def send_heartbeat_if_due(self, state_code: int, now_ns: int) -> None:
        if now_ns < self.next_heartbeat_ns or self.lost is not None:
            return
        self.next_heartbeat_ns = now_ns + self.heartbeat_period_ns
        try:
            if self._fast:
                self.tx_heartbeat.encode_into(self._hb_payload, 0, state_code)
                self._bus.send_records(self._hb_records, 1)
            else:
                m = self._messages[2]
                self.tx_heartbeat.encode_into(m.data, 0, state_code)
                self.bus.send(m, timeout=0.0)
        except (can.CanError, OSError) as exc:
            self._send_failed(exc, 1)
            return
        self.sent_frames += 1

    # ------------------------------------------------------------------ statistics
    def counters(self) -> dict[str, int]:
        out = {f"rx_{k}": int(v) for k, v in self.rx.counts.items()}
        out["rx_accepted"] = int(self.rx.accepted)
        out["tx_frames"] = self.sent_frames
        out["tx_errors"] = self.tx_errors
        out["link_lost"] = int(self.lost is not None)
        return out

    @property
    def rx_rejected(self) -> int:
        """Frames rejected for an error reason (not ``foreign`` nor ``stale_session``)."""
        return self.rx.rejected
