"""``make bench`` section: the bench link's cost per period and the CAN transports, before and
after the lean path, in one run.

* Link cost per period, against the virtual bench process (normal priority, open hub):
  *before* = the previous code path, replicated here: cantools ``Message.encode(strict=True)``
  + CRC + a ``can.Message`` per frame through python-can's stock socketcand client (two
  ``send`` calls), and ``recv`` + cantools ``decode`` + the range checks per feedback frame;
  *after* = ``BenchLink`` on the project's client: the struct codec into preallocated send
  records, one ``send``, and ``poll`` + ``Receiver.accept_payload`` on the receive buffer.
  Send cost = the command call; receive cost = the call that takes both feedbacks once they
  have arrived (the loop waits for them elsewhere). The bench's own answer time (its
  ``answer_us`` histogram: dyno command received -> feedback sent) is read from its status:
  the *before* bench runs on python-can's stock client, the *after* bench on the lean path.
* Transports alone: a frame ping-pong through the socketcand hub (python-can's client at both
  ends, the project's client at both ends) and python-can's in-process ``virtual`` bus.
"""

from __future__ import annotations

import fcntl
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import can
import numpy as np

from hils.bench import protocol as p
from hils.bench.bench_link import BenchLink
from hils.bench.bench_process import VirtualBenchProcess
from hils.bench.bus import open_bus
from hils.bench.crc import crc8_sae_j1850
from hils.bench.settings import load_bench
from hils.physics.model.machine import default_models_dir

REALTIME_LOCK_PATH = Path(tempfile.gettempdir()) / "hils-realtime-tests.lock"  # conftest's
PERIOD_S = 0.001
SETTLE_S = 0.0007  # after sending: the feedback has arrived (round trip ~0.3-0.5 ms)
WARMUP = 300  # answered periods before measuring
BENCH_READY_TIMEOUT_S = 60.0
PING_FRAMES = 3000
PING_GAP_S = 0.0005


@contextmanager
def realtime_lock() -> Iterator[None]:
    """The lock tests/conftest.py's ``realtime_lock`` takes: no HILS test runs meanwhile."""
    with open(REALTIME_LOCK_PATH, "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def bench_copy(stem: str, interface: str, base: Path) -> Path:
    """A copy of a shipped bench file (and its DBC) whose [bus] interface is ``interface``."""
    src = default_models_dir() / "benches"
    for ext in ("toml", "dbc"):
        shutil.copy(src / f"{stem}.{ext}", base / f"{stem}-{interface}.{ext}")
    path = base / f"{stem}-{interface}.toml"
    text = path.read_text().replace(f'dbc = "{stem}.dbc"', f'dbc = "{stem}-{interface}.dbc"')
    lines = [
        f'interface = "{interface}"' if line.startswith("interface =") else line
        for line in text.splitlines()
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


class _Before:
    """The previous worker link: cantools + python-can's stock socketcand client."""

    def __init__(self, bus: can.BusABC, db, session: int) -> None:
        self.bus, self.session = bus, session
        self.m = {n: db.get_message_by_name(n) for n in p.COMMAND_MESSAGES + p.FEEDBACK_MESSAGES}
        self.counters = dict.fromkeys(p.COMMAND_MESSAGES, 0)
        self.last: dict[int, int | None] = {self.m[n].frame_id: None for n in p.FEEDBACK_MESSAGES}
        self.by_id = {self.m[n].frame_id: self.m[n] for n in p.FEEDBACK_MESSAGES}
        self.limits = {
            m.frame_id: [
                (s.name, s.minimum - abs(s.scale) * 1e-6, s.maximum + abs(s.scale) * 1e-6)
                for s in m.signals
                if s.name not in (p.ALIVE_COUNTER, p.CRC_SIGNAL, p.SESSION)
            ]
            for m in self.by_id.values()
        }
        self.values: dict[str, dict] = {}

    def _frame(self, name: str, values: dict) -> can.Message:
        data = dict(values, AliveCounter=self.counters[name], Session=self.session, CRC8=0)
        payload = bytearray(self.m[name].encode(data, strict=True))
        payload[7] = crc8_sae_j1850(payload[:7])
        self.counters[name] = (self.counters[name] + 1) % 16
        return can.Message(arbitration_id=self.m[name].frame_id, is_extended_id=False, data=payload)

    def send_commands(self, speed: float, torque: float) -> None:
        self.bus.send(
            self._frame(p.HILS_INVERTER_CMD, {"SpeedTarget": speed, "Enable": 0, "Mode": 0})
        )
        self.bus.send(self._frame(p.HILS_DYNO_CMD, {"TorqueCmd": torque, "Enable": 0}))

    def heartbeat(self) -> None:
        self.bus.send(self._frame(p.HILS_HEARTBEAT, {"State": 0}))

    def poll(self) -> int:
        n = 0
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            m = self.by_id.get(msg.arbitration_id)
            n += 1
            data = bytes(msg.data)
            if m is None or len(data) != 8 or crc8_sae_j1850(data[:7]) != data[7]:
                continue
            if data[4] | data[5] << 8 != self.session:
                continue
            counter, previous = data[6] & 15, self.last[msg.arbitration_id]
            self.last[msg.arbitration_id] = counter
            if previous is not None and counter != (previous + 1) % 16:
                continue
            values = m.decode(data, decode_choices=False, scaling=True)
            if all(lo <= values[s] <= hi for s, lo, hi in self.limits[m.frame_id]):
                del values["AliveCounter"], values["CRC8"], values["Session"]
                self.values[m.name] = values
        return n


def _drive(send, heartbeat, poll, n: int) -> dict[str, np.ndarray]:
    """``n`` periods: the wall and CPU time [us] of the send call and of the call that takes
    the (arrived) feedback. CPU time (``thread_time``) leaves out preemption and the
    hypervisor's steal: on a loaded host it is the cost; wall time is what the period sees."""
    pc, tt = time.perf_counter_ns, time.thread_time_ns
    sends, recvs, send_cpu, recv_cpu = [], [], [], []
    next_hb = 0.0
    deadline = time.monotonic() + BENCH_READY_TIMEOUT_S
    answered = 0
    while answered < WARMUP:  # the bench loads its compiled physics at its first answer
        now = time.monotonic()
        if now >= next_hb:
            heartbeat()
            next_hb = now + 0.01
        send(0.0, 0.0)
        time.sleep(PERIOD_S)
        answered += poll() >= 2
        if time.monotonic() > deadline:
            raise RuntimeError("the virtual bench did not answer")
    for k in range(n):
        t_period = time.monotonic()
        if t_period >= next_hb:
            heartbeat()
            next_hb = t_period + 0.01
        c0, t0 = tt(), pc()
        send(10.0 + (k % 100) * 0.5, 50.0)
        t1, c1 = pc(), tt()
        time.sleep(SETTLE_S)
        c2, t2 = tt(), pc()
        got = poll()
        t3, c3 = pc(), tt()
        sends.append(t1 - t0)
        send_cpu.append(c1 - c0)
        if got >= 2:
            recvs.append(t3 - t2)
            recv_cpu.append(c3 - c2)
        time.sleep(max(0.0, PERIOD_S - (time.monotonic() - t_period)))
    out = {"send": sends, "recv": recvs, "send_cpu": send_cpu, "recv_cpu": recv_cpu}
    return {k: np.array(v) / 1e3 for k, v in out.items()}


def _drive_link(link: BenchLink, n: int) -> dict[str, np.ndarray]:
    def send(speed: float, torque: float) -> None:
        link.send_commands(speed, torque, False, 0)

    def heartbeat() -> None:
        link.send_heartbeat_if_due(0, time.monotonic_ns() + 10**12)

    return _drive(send, heartbeat, link.poll, n)


def link_cost(n: int, base: Path) -> list[list[str]]:
    """Rows: path, periods, send p50/p99, receive p50/p99, bench answer p50/p99 (us)."""
    rows = []
    for label, interface in (
        ("before: cantools + python-can socketcand", "socketcand"),
        ("after: struct codec + hils_socketcand (one send)", "hils_socketcand"),
    ):
        path = bench_copy("virtual-bench", interface, base)
        settings = load_bench(path)
        proc = VirtualBenchProcess(str(path), log_path=base / f"bench-{interface}.log")
        proc.args.append("--no-realtime")
        ep = proc.start()
        session = p.new_session()
        bus = open_bus(settings.bus, host=ep["host"], port=int(ep["can_port"]))
        try:
            time.sleep(0.05)
            if interface == "socketcand":
                old = _Before(bus, p.load_database(settings.dbc_path), session)
                got = _drive(old.send_commands, old.heartbeat, old.poll, n)
            else:
                got = _drive_link(BenchLink(bus, settings, session), n)
            with proc.control() as ctl:
                answer = ctl.status()["bench"]["answer_us"]
        finally:
            bus.shutdown()
            proc.stop()
        rows.append(
            [
                label,
                f"{len(got['send'])}",
                _p50_p99(got["send"]),
                _p50_p99(got["send_cpu"]),
                _p50_p99(got["recv"]),
                _p50_p99(got["recv_cpu"]),
                f"{answer['p50_us']:.0f} / {answer['p99_us']:.0f}",
            ]
        )
    return rows


def _p50_p99(x: np.ndarray) -> str:
    return f"{np.median(x):.1f} / {np.percentile(x, 99):.1f}" if len(x) else "-"


# --- transports alone ----------------------------------------------------------------------------
def _echo_peer(port: int, interface: str, extra: dict) -> subprocess.Popen[bytes]:
    code = (
        "import can\n"
        "from hils.bench.bus import open_bus\n"
        "from hils.bench.settings import BusSettings\n"
        f"b = open_bus(BusSettings({interface!r}, 'vcan0', 1000000, '127.0.0.1', {port}),"
        f" **{extra!r})\n"
        "print('ok', flush=True)\n"
        "m = can.Message(arbitration_id=0x202, data=bytes(8), is_extended_id=False)\n"
        "while True:\n"
        "    r = b.recv(1.0)\n"
        "    if r is not None:\n"
        "        m.data[:] = r.data\n"
        "        b.send(m)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    assert proc.stdout is not None
    proc.stdout.readline()
    return proc


def _ping(bus: can.BusABC, n: int) -> np.ndarray:
    out = []
    msg = can.Message(arbitration_id=0x102, data=bytes(8), is_extended_id=False)
    for _ in range(n):
        t0 = time.perf_counter_ns()
        bus.send(msg)
        m = bus.recv(0.1)
        if m is not None:
            out.append((time.perf_counter_ns() - t0) / 1e3)
        time.sleep(PING_GAP_S)
    return np.array(out[100:])


def transports(n: int) -> list[tuple[str, np.ndarray]]:
    from hils.bench.settings import BusSettings
    from hils.bench.socketcand_server import SocketcandHub

    res = []
    unix = Path(tempfile.mkdtemp()) / "hub.sock"
    for label, interface, extra in (
        ("socketcand hub, python-can stock client at both ends", "socketcand", {}),
        ("socketcand hub, hils_socketcand at both ends (TCP)", "hils_socketcand", {}),
        (
            "socketcand hub, hils_socketcand at both ends (Unix socket)",
            "hils_socketcand",
            {"unix_path": str(unix)},
        ),
    ):
        with SocketcandHub("127.0.0.1", 0, unix_path=unix) as hub:
            peer = _echo_peer(hub.port, interface, extra)
            try:
                hub.wait_for_clients(1)
                settings = BusSettings(interface, "vcan0", 1_000_000, "127.0.0.1", hub.port)
                bus = open_bus(settings, **extra)
                hub.wait_for_clients(2)
                res.append((label, _ping(bus, n)))
                bus.shutdown()
            finally:
                peer.kill()
                peer.wait()
    a = can.Bus(interface="virtual", channel="bench-rtt")
    b = can.Bus(interface="virtual", channel="bench-rtt")
    stop = threading.Event()

    def echo() -> None:
        while not stop.is_set():
            m = b.recv(0.1)
            if m is not None:
                b.send(can.Message(arbitration_id=0x202, data=m.data, is_extended_id=False))

    th = threading.Thread(target=echo, daemon=True)
    th.start()
    res.append(("python-can virtual, echo thread (in-process only)", _ping(a, n)))
    stop.set()
    th.join()
    a.shutdown()
    b.shutdown()
    return res


def print_section(table, quick: bool) -> None:
    with tempfile.TemporaryDirectory() as d, realtime_lock():
        rows = link_cost(1000 if quick else 5000, Path(d))
    table(
        "Bench link cost per period against the virtual bench (us; wall and CPU time of the "
        "worker-side calls; bench answer from its own histogram)",
        [
            "path",
            "periods",
            "2 commands wall p50/p99",
            "CPU p50/p99",
            "2 feedbacks wall p50/p99",
            "CPU p50/p99",
            "bench answer p50/p99",
        ],
        rows,
    )
    rows = []
    for name, x in transports(1000 if quick else PING_FRAMES):
        rows.append(
            [
                name,
                f"{len(x)}",
                f"{np.median(x):.0f}",
                f"{np.percentile(x, 99):.0f}",
                f"{x.max():.0f}",
            ]
        )
    table(
        "CAN transports alone: frame ping-pong round trip (us)",
        ["transport", "frames", "p50", "p99", "max"],
        rows,
    )
