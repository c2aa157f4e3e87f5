"""``make bench`` section: the 1 kHz HILS loop against the virtual bench, and the CAN transports.

A real HILS run (``RunSession``: spawned worker, virtual bench process, python-can socketcand over
127.0.0.1) of the digging cycle repeated, stopped after ``duration``; once with the real-time
policy (worker SCHED_FIFO 80 on CPU 1 with mlockall, bench SCHED_FIFO 70 on CPU 0) and once
without any (both processes at normal priority, no affinity). Figures come from the worker's own
histograms (1 us bins) in the run record. Then the transports alone: a frame ping-pong through
the socketcand hub with a python-can echo peer in another process, and python-can's in-process
``virtual`` bus with an echo thread, for scale.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import can
import numpy as np

from hils.bench.bench_process import VirtualBenchProcess
from hils.physics.machine import default_models_dir
from hils.realtime.campaign import load_campaign, parse_campaign
from hils.realtime.session import RunSession

PING_FRAMES = 3000
PING_GAP_S = 0.0005


def _campaign(realtime: bool) -> object:
    doc = load_campaign(default_models_dir() / "campaigns" / "demo-hils.toml").to_dict()
    doc["campaign"]["repetitions"] = 5
    doc["bench"]["start_virtual"] = False
    if not realtime:
        doc["realtime"] = {"cpu": -1, "fifo_priority": 0, "lock_memory": False}
    return parse_campaign(doc)


def hils_loop(realtime: bool, duration_s: float, base: Path) -> dict:
    bench = VirtualBenchProcess(log_path=base / f"bench-{realtime}.log")
    if not realtime:
        bench.args.append("--no-realtime")
    endpoint = bench.start()
    try:
        s = RunSession(_campaign(realtime), base / f"run-{realtime}", bench_endpoint=endpoint)
        s.start()
        while s.record["status"] == "starting" and not s.done:
            s.poll()
            time.sleep(0.05)
        t0 = time.monotonic()
        rec = s.wait(timeout_s=duration_s)
        print(
            f"  [{'realtime' if realtime else 'plain'}] run ended after "
            f"{time.monotonic() - t0:.1f} s: "
            f"{rec['status']}, {rec['cause']}",
            flush=True,
        )
    finally:
        bench.stop()
    return rec


def _row(name: str, rec: dict) -> list[str]:
    st = rec["statistics"]
    lat, stp, rtt = st["lateness_us"], st["step_time_us"], st["can_round_trip_us"]
    granted = rec.get("realtime", {}).get("applied", {})
    return [
        name,
        f"{st['periods']}",
        f"{st['missed_periods']}",
        f"{lat['p50_us']:.0f} / {lat['p99_us']:.0f} / {lat['max_us']:.0f}",
        f"{stp['p50_us']:.0f} / {stp['p99_us']:.0f} / {stp['max_us']:.0f}",
        f"{rtt['p50_us']:.0f} / {rtt['p99_us']:.0f}",
        f"{st['can'].get('rx_bad_crc', 0) + st['can'].get('rx_counter_skip', 0)}",
        ", ".join(f"{k}={v}" for k, v in granted.items()) or "none",
        rec["status"],
    ]


def _echo_peer(port: int) -> subprocess.Popen[bytes]:
    code = (
        "import can\n"
        f"b = can.Bus(interface='socketcand', channel='vcan0', host='127.0.0.1', port={port},"
        " tcp_tune=True)\n"
        "print('ok', flush=True)\n"
        "while True:\n"
        "    m = b.recv(1.0)\n"
        "    if m is not None:\n"
        "        b.send(can.Message(arbitration_id=0x202, data=m.data, is_extended_id=False))\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    assert p.stdout is not None
    p.stdout.readline()
    return p


def _ping(bus: can.BusABC, n: int) -> np.ndarray:
    out = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        bus.send(can.Message(arbitration_id=0x102, data=bytes(8), is_extended_id=False))
        m = bus.recv(0.1)
        if m is not None:
            out.append((time.perf_counter_ns() - t0) / 1e3)
        time.sleep(PING_GAP_S)
    return np.array(out[100:])


def transports(n: int) -> list[tuple[str, np.ndarray]]:
    from hils.bench.socketcand_server import SocketcandHub

    res = []
    with SocketcandHub("127.0.0.1", 0) as hub:
        peer = _echo_peer(hub.port)
        try:
            hub.wait_for_clients(1)
            bus = can.Bus(
                interface="socketcand",
                channel="vcan0",
                host="127.0.0.1",
                port=hub.port,
                tcp_tune=True,
            )
            hub.wait_for_clients(2)
            res.append(("socketcand hub, echo peer in another process", _ping(bus, n)))
            bus.shutdown()
        finally:
            peer.kill()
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
    duration = 10.0 if quick else 60.0
    with tempfile.TemporaryDirectory() as d:
        base = Path(d)
        recs = [
            ("SCHED_FIFO + affinity + mlockall", hils_loop(True, duration, base)),
            ("no real-time policy", hils_loop(False, duration, base)),
        ]
    table(
        f"HILS loop at 1 kHz against the virtual bench, {duration:g} s per run (worker's own "
        "histograms)",
        [
            "policy",
            "periods",
            "missed",
            "lateness p50/p99/max us",
            "step p50/p99/max us",
            "CAN round trip p50/p99 us",
            "CRC+counter rejects",
            "granted",
            "status",
        ],
        [_row(n, r) for n, r in recs],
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
