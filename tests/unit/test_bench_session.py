"""The per-run session value: the bench's rule (pin, latch from a heartbeat, release after
silence), forged frames with a valid CRC but another session rejected and counted on both
sides, and the worker's BenchLink over python-can's virtual bus (the generic path)."""

from __future__ import annotations

import uuid

import can
import pytest

from hils.bench import protocol as p
from hils.bench.bench_link import BenchLink
from hils.bench.faults import FaultInjector
from hils.bench.settings import load_bench
from hils.bench.virtual_bench import VirtualBench
from hils.physics.model.machine import load_machine

MS = 1_000_000
T0 = 10**12
S, T = 0x1111, 0x2222  # two runs' sessions
TIMEOUT_MS = 20  # virtual-bench.toml command_timeout_s


@pytest.fixture(scope="module")
def motor():
    m = load_machine("excavator-20t")
    return m.motor, m.inverter


@pytest.fixture(scope="module")
def settings():
    return load_bench("virtual-bench")


class Hils:
    """The three command transmitters of one HILS session."""

    def __init__(self, db, session: int) -> None:
        self.inv = p.Transmitter(db, p.HILS_INVERTER_CMD, session)
        self.dyno = p.Transmitter(db, p.HILS_DYNO_CMD, session)
        self.hb = p.Transmitter(db, p.HILS_HEARTBEAT, session)

    def heartbeat(self, vb: VirtualBench, now: int) -> bool:
        return vb.on_frame(self.hb.frame({"State": 0}), now)

    def commands(self, vb: VirtualBench, now: int, enable: bool = True, torque: float = 0.0):
        vb.on_frame(self.inv.frame({"SpeedTarget": 0.0, "Enable": int(enable), "Mode": 1}), now)
        return vb.on_frame(self.dyno.frame({"TorqueCmd": torque, "Enable": int(enable)}), now)


@pytest.fixture
def bench(motor, settings):
    vb = VirtualBench(settings, *motor, FaultInjector())
    db = p.load_database(settings.dbc_path)
    return vb, db


def _feedback_sessions(vb: VirtualBench, now: int) -> set[int]:
    return {f.data[4] | f.data[5] << 8 for f in vb.feedback_frames(now)}


def test_no_command_acts_before_a_session_is_latched(bench):
    vb, db = bench
    a = Hils(db, S)
    assert not a.commands(vb, T0, torque=300.0)  # no answer asked, nothing enabled
    assert not vb.dyno.enable_cmd and vb.torque_cmd == 0.0
    assert vb.rx.counts[p.BAD_SESSION] == 2 and vb.session == 0
    assert _feedback_sessions(vb, T0) == {0}
    nobody = Hils(db, p.NO_SESSION)
    nobody.heartbeat(vb, T0 + MS)  # a heartbeat of no session latches nothing
    assert vb.session == 0 and vb.rx.counts[p.BAD_SESSION] == 3


def test_first_heartbeat_latches_and_other_sessions_are_refused(bench):
    vb, db = bench
    a, b = Hils(db, S), Hils(db, T)
    a.heartbeat(vb, T0)
    assert vb.session == S and _feedback_sessions(vb, T0) == {S}
    assert a.commands(vb, T0 + MS, torque=120.0)  # the latched session drives
    assert vb.dyno.enable_cmd and vb.torque_cmd == pytest.approx(120.0)
    counts = dict(vb.rx.counts)
    # another session's frames, valid CRC: rejected before the counter rule, counted
    b.heartbeat(vb, T0 + 2 * MS)
    assert not b.commands(vb, T0 + 2 * MS, torque=700.0)
    assert vb.rx.counts[p.BAD_SESSION] == counts[p.BAD_SESSION] + 3
    assert vb.torque_cmd == pytest.approx(120.0) and vb.session == S
    # ... and S's counter sync is undisturbed: its next frames are accepted
    assert a.commands(vb, T0 + 3 * MS, torque=130.0)
    assert vb.rx.counts[p.COUNTER_SKIP] == counts[p.COUNTER_SKIP]
    assert vb.rx.counts[p.COUNTER_REPEAT] == counts[p.COUNTER_REPEAT]


class _Sink:
    """A bus that takes what the bench publishes."""

    def __init__(self) -> None:
        self.sent: list[can.Message] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append(msg)


def test_latch_released_after_silence_then_the_next_run_latches(bench):
    vb, db = bench
    a, b, sink = Hils(db, S), Hils(db, T), _Sink()
    a.heartbeat(vb, T0)
    a.commands(vb, T0, enable=False)
    vb.publish(sink, T0 + (TIMEOUT_MS - 1) * MS)  # S silent 19 ms: still latched
    assert vb.session == S
    b.heartbeat(vb, T0 + (TIMEOUT_MS - 1) * MS)  # refused: S holds the bench
    assert vb.session == S and vb.rx.counts[p.STALE_SESSION] + vb.rx.counts[p.BAD_SESSION] == 1
    vb.publish(sink, T0 + (TIMEOUT_MS + 1) * MS)  # 21 ms: released, the feedback says so
    assert vb.session == 0 and vb.gate.releases == 1
    assert {m.data[4] | m.data[5] << 8 for m in sink.sent[-2:]} == {0}
    b.heartbeat(vb, T0 + (TIMEOUT_MS + 2) * MS)  # the next run's first heartbeat latches T
    assert vb.session == T
    assert b.commands(vb, T0 + (TIMEOUT_MS + 3) * MS, torque=50.0)
    assert _feedback_sessions(vb, T0 + 24 * MS) == {T}


def test_a_stall_of_the_bench_is_not_silence_of_the_session(bench):
    """Frames of S queued while the bench itself stalled 30 ms arrive with one late stamp:
    handled first, they keep S latched (as they keep the command watchdog quiet)."""
    vb, db = bench
    a, sink = Hils(db, S), _Sink()
    a.heartbeat(vb, T0)
    assert a.commands(vb, T0, torque=80.0)
    late = T0 + 30 * MS
    for _ in range(3):  # the backlog, all stamped at the read after the stall
        assert a.commands(vb, late, torque=80.0)
    vb.publish(sink, late + MS // 10)
    assert vb.session == S and vb.gate.releases == 0
    assert vb.dyno.fault_code == 0  # and the watchdog did not trip either


def test_no_latch_while_a_drive_is_enabled(bench):
    vb, db = bench
    a, b, sink = Hils(db, S), Hils(db, T), _Sink()
    a.heartbeat(vb, T0)
    a.commands(vb, T0, enable=True)
    assert vb.gate.release_if_silent(T0 + 30 * MS)  # S silent; the drives still enabled
    b.heartbeat(vb, T0 + 30 * MS)
    assert vb.session == 0
    vb.publish(sink, T0 + 31 * MS)  # the bench's watchdog disables them
    assert not vb.dyno.enable_cmd
    b.heartbeat(vb, T0 + 32 * MS)
    assert vb.session == T


def test_pinned_session_only_and_never_released(bench):
    vb, db = bench
    a, b = Hils(db, S), Hils(db, T)
    vb.expect_session(T, T0)
    a.heartbeat(vb, T0)
    assert not a.commands(vb, T0, torque=300.0) and vb.session == T
    assert b.commands(vb, T0 + 100 * MS, torque=10.0)  # 100 ms after pinning: still T
    assert _feedback_sessions(vb, T0 + 100 * MS) == {T}
    vb.expect_session(0, T0 + 200 * MS)  # unpinned: the latch rule again
    assert vb.session == 0
    with pytest.raises(ValueError, match="session"):
        vb.expect_session(70000)


def test_forged_feedback_with_valid_crc_is_rejected_and_counted(settings):
    """The worker's side: feedback of another session never updates its values."""
    db = p.load_database(settings.dbc_path)
    channel = f"session-{uuid.uuid4().hex}"
    hils = can.Bus(interface="virtual", channel=channel)
    peer = can.Bus(interface="virtual", channel=channel)
    try:
        link = BenchLink(hils, settings, S)
        genuine = p.Transmitter(db, p.INVERTER_FEEDBACK, S)
        forged = p.Transmitter(db, p.INVERTER_FEEDBACK, T)  # right CRC, wrong session
        sessionless = p.Transmitter(db, p.INVERTER_FEEDBACK, p.NO_SESSION)
        fb = {"Ready": 1, "Enabled": 1, "Fault": 0, "FaultCode": 0, "CommandEcho": 0}
        for _ in range(3):  # before the first frame of ours: not yet in session, not an error
            peer.send(sessionless.frame({"SpeedMeasured": 1.0, **fb}))
        peer.send(genuine.frame({"SpeedMeasured": 10.0, **fb}))
        for tx in (forged, sessionless):
            for _ in range(5):
                peer.send(tx.frame({"SpeedMeasured": 300.0, **fb}))
        peer.send(genuine.frame({"SpeedMeasured": 11.0, **fb}))
        assert link.poll() == 15  # python-can's virtual bus: every frame is there at once
        assert link.speed_measured_rad_per_s == pytest.approx(11.0)
        assert link.rx.counts[p.BAD_SESSION] == 10 and link.rx.counts[p.STALE_SESSION] == 3
        assert link.rx.counts[p.COUNTER_SKIP] == link.rx.counts[p.COUNTER_REPEAT] == 0
        assert link.rx_rejected == 10 and link.counters()["rx_bad_session"] == 10
        # what the link sends carries its session
        link.send_commands(5.0, 20.0, True, 0)
        link.send_heartbeat_if_due(1, 0)
        sent = [peer.recv(1.0) for _ in range(3)]
        assert {m.data[4] | m.data[5] << 8 for m in sent} == {S}
        assert [m.arbitration_id for m in sent] == [0x101, 0x102, 0x110]
        rx = p.Receiver(db, p.COMMAND_MESSAGES, session=S)
        assert all(rx.accept(m) is not None for m in sent)
    finally:
        hils.shutdown()
        peer.shutdown()


def test_a_refused_frame_is_a_tx_error_a_dead_socket_a_lost_link(settings):
    """python-can's generic path: a full transmit queue costs frames, an OSError the link."""

    class Flaky(can.BusABC):
        def __init__(self) -> None:
            super().__init__(channel="flaky")
            self.error: BaseException | None = None
            self.sent = 0

        def send(self, msg, timeout=None):
            if self.error is not None:
                raise self.error
            self.sent += 1

        def _recv_internal(self, timeout):
            if isinstance(self.error, OSError):
                raise self.error
            return None, False

    bus = Flaky()
    link = BenchLink(bus, settings, S)
    link.send_commands(1.0, 2.0, True, 0)
    assert bus.sent == 2 and link.tx_errors == 0
    bus.error = can.CanOperationError("Transmit buffer full")
    link.send_commands(1.0, 2.0, True, 0)
    assert link.tx_errors == 2 and link.lost is None  # the bus is fine, the frames were not
    bus.error = ConnectionResetError(104, "Connection reset by peer")
    link.send_commands(1.0, 2.0, True, 0)
    assert link.lost and "reset" in link.lost.lower()
    link.poll()
    link.receive_until(0)
    link.send_heartbeat_if_due(1, 10**12)
    assert link.tx_errors == 3 and link.counters()["link_lost"] == 1
    bus.shutdown()
