"""``make bench`` section: the HILS loop against the virtual bench at 1 and 2 kHz, then the
bench link and the CAN transports (``can_bench.py``).

Real HILS runs (``RunSession``: spawned worker, virtual bench process, the socketcand hub on
127.0.0.1) of the digging cycle repeated, stopped after ``duration``:

* 1 kHz on the classic CAN bench (``virtual-bench``) with the real-time policy (worker
  SCHED_FIFO 80 on CPU 1 with mlockall, bench and hub SCHED_FIFO 70) and without any;
* 1 kHz with both ends on python-can's stock socketcand client (the transport before the lean
  path; the struct codec is used either way), real-time policy;
* 2 kHz on the CAN FD bench (``virtual-bench-fd``), with and without the real-time policy.

Figures come from the worker's own histograms (1 us bins) in the run record and from the
bench's ``answer_us`` histogram (its status over the control socket, read before it stops);
the bus load is the worst case of ``hils.bench.busload`` for that bench and period. 4 kHz is
reported for information only: its bus load (92 % of CAN FD 1/5 Mbit/s) is above the bench
file's 70 % and the campaign's ``solver.dt_s`` range stops at 0.5 ms.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from tests.benchmarks import can_bench
from tests.benchmarks.can_bench import bench_copy, realtime_lock

from hils.bench.bench_process import VirtualBenchProcess
from hils.bench.busload import bus_load
from hils.bench.protocol import REJECT_REASONS
from hils.bench.settings import load_bench
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign, parse_campaign
from hils.realtime.session import RunSession

LOOPS = (  # label, bench, dt_s, real-time policy, transport
    ("1 kHz classic, SCHED_FIFO", "virtual-bench", 0.001, True, "hils_socketcand"),
    ("1 kHz classic, no real-time policy", "virtual-bench", 0.001, False, "hils_socketcand"),
    ("1 kHz classic, python-can stock client, FIFO", "virtual-bench", 0.001, True, "socketcand"),
    ("2 kHz CAN FD, SCHED_FIFO", "virtual-bench-fd", 0.0005, True, "hils_socketcand"),
    ("2 kHz CAN FD, no real-time policy", "virtual-bench-fd", 0.0005, False, "hils_socketcand"),
)


def _campaign(bench: str, dt_s: float, realtime: bool) -> object:
    doc = load_campaign(default_models_dir() / "campaigns" / "demo-hils.toml").to_dict()
    doc["campaign"]["repetitions"] = 5
    doc["bench"]["start_virtual"] = False
    doc["bench"]["name"] = bench
    doc["solver"]["dt_s"] = dt_s
    if not realtime:
        doc["realtime"] = {"cpu": -1, "fifo_priority": 0, "lock_memory": False}
    return parse_campaign(doc)


def hils_loop(
    label: str,
    bench: str,
    dt_s: float,
    realtime: bool,
    transport: str,
    duration_s: float,
    base: Path,
) -> tuple[dict, dict]:
    """One run; (run record, the bench's answer_us summary)."""
    bench_file = bench
    if transport != "hils_socketcand":
        bench_file = str(bench_copy(bench, transport, base))
    proc = VirtualBenchProcess(bench_file, log_path=base / f"bench-{len(list(base.iterdir()))}.log")
    if not realtime:
        proc.args.append("--no-realtime")
    endpoint = proc.start()
    answer: dict = {}
    try:
        s = RunSession(
            _campaign(bench_file, dt_s, realtime),
            base / f"run-{time.monotonic_ns()}",
            bench_endpoint=endpoint,
        )
        s.start()
        while s.record["status"] == "starting" and not s.done:
            s.poll()
            time.sleep(0.05)
        t0 = time.monotonic()
        rec = s.wait(timeout_s=duration_s)
        with proc.control() as ctl:
            answer = ctl.status()["bench"]["answer_us"]
        print(
            f"  [{label}] run ended after {time.monotonic() - t0:.1f} s: "
            f"{rec['status']}, {rec['cause']}",
            flush=True,
        )
    finally:
        proc.stop()
    return rec, answer


def _row(name: str, bench: str, dt_s: float, rec: dict, answer: dict) -> list[str]:
    st = rec["statistics"]
    lat, stp, rtt = st["lateness_us"], st["step_time_us"], st["can_round_trip_us"]
    can_counts = st["can"]
    rejects = sum(can_counts.get(f"rx_{r}", 0) for r in REJECT_REASONS)
    load = bus_load(load_bench(bench), dt_s)
    return [
        name,
        f"{st['periods']}",
        f"{st['missed_periods']}",
        f"{lat['p50_us']:.0f} / {lat['p99_us']:.0f} / {lat['max_us']:.0f}",
        f"{stp['p50_us']:.0f} / {stp['p99_us']:.0f} / {stp['max_us']:.0f}",
        f"{rtt['p50_us']:.0f} / {rtt['p99_us']:.0f}",
        f"{answer.get('p50_us') or 0:.0f} / {answer.get('p99_us') or 0:.0f}",
        f"{rejects}",
        f"{100 * load.fraction:.0f} %",
        rec["status"],
    ]


def print_section(table, quick: bool) -> None:
    duration = 10.0 if quick else 60.0
    rows = []
    with tempfile.TemporaryDirectory() as d, realtime_lock():
        base = Path(d)
        for label, bench, dt_s, realtime, transport in LOOPS:
            rec, answer = hils_loop(label, bench, dt_s, realtime, transport, duration, base)
            rows.append(_row(label, bench, dt_s, rec, answer))
    fd = load_bench("virtual-bench-fd")
    at_4k = bus_load(fd, 0.00025)
    rows.append(
        [
            "4 kHz CAN FD (information: not run)",
            "-",
            "-",
            "-",
            "-",
            "-",
            "-",
            "-",
            f"{100 * at_4k.fraction:.0f} %",
            at_4k.refusal() or "fits",
        ]
    )
    table(
        f"HILS loop against the virtual bench, {duration:g} s per run (worker's and bench's own "
        "histograms; bus load = worst case of the cyclic frames)",
        [
            "loop",
            "periods",
            "missed",
            "lateness p50/p99/max us",
            "period work p50/p99/max us",
            "CAN round trip p50/p99 us",
            "bench answer p50/p99 us",
            "CRC/session/counter rejects",
            "bus load",
            "status",
        ],
        rows,
    )
    can_bench.print_section(table, quick)
