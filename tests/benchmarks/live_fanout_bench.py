"""The live fan-out benchmark: 20, 100, 500 WebSocket viewers of the live stream, from separate
processes, during a live 1 kHz HILS run of the demo campaign.

One HILS run per mode (the demo HILS campaign created over REST with enough repetitions),
the viewer counts stepped inside it. Per step: the viewers connect (``live_viewers.py``,
``PROCESSES`` processes pinned off the real-time worker's CPU), settle, then for ``window_s``
count batches and their latency (receipt - ``server_time_s``); the step's row gives batches/s
per viewer (median, min), the run's rows per second the slowest viewer's batches covered
(``rows_in_batch`` summed: 1000 at 1 kHz when no rows are lost, merged ticks included), pooled
latency p50/p99/max, resyncs, ``seq`` gaps, batches a gateway marked degraded, disconnects, the
CPU of the console process (beside it the time its threads waited for a CPU, from
``/proc/<pid>/task/*/schedstat``: a starved console shows a high wait at a low CPU share), of
the gateways and nats-server and of the load generator (utime + stime of ``/proc/<pid>/stat``
over the window, % of one core) and the HILS run's missed periods in the window: the worker's
own cumulative ``missed_periods`` column, read from the batches of a monitor connection
(subscribed to that column; a batch's max is the counter at its newest row) and windowed by
the batch's ``newest_push_s`` (when those rows reached the console), so exact up to one poll.

Modes:

- ``json``: the console's own ``/api/live``, ``format=json`` (today's path, the baseline);
- ``binary``: the same socket, ``format=binary`` (binary frames ``HLB1``);
- ``broker``: a ``nats-server`` started here on 127.0.0.1 on a free port, the console with
  ``HILS_LIVE_BROKER=nats://...``, two ``hils live gateway --broker ... --console ...``
  processes, the viewers split between them (``format=binary``).

``binary`` and ``broker`` need the live stream's binary frames, gateways and NATS publisher: a
console without them (no ``GET /api/live/endpoints``, no ``hils live gateway``, text batches to a
binary subscription) makes them fail saying so.

Goals: 100 viewers: >= 29 batches/s for every viewer (30 nominal), p99 <= 100 ms, 0 missed
periods; 500 viewers via the broker: p99 <= 250 ms.

    python -m tests.benchmarks.live_fanout_bench [--quick] [--modes json,binary,broker]
        [--viewers 20,100,500] [--window-s 15] [--viewer-nice 10]
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import shutil
import sys
import tempfile
import time
import urllib.error
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from tests.benchmarks.live_bench_support import (
    CLK_TCK,
    Gateways,
    Monitor,
    NatsServer,
    NotSupported,
    ViewerGroup,
    cpu_s,
    run_campaign,
    run_queue_wait_s,
)
from tests.e2e.support import ApiFailure, ConsoleServer

MODES = ("json", "binary", "broker")
FULL_VIEWERS = (20, 100, 500)
VIEWER_NICE = 0  # the load generator's niceness (--viewer-nice)
QUICK_VIEWERS = (20, 100)
GOAL_RATE_HZ = 29.0  # every viewer of 100: 30 batches/s nominal, one tick of jitter allowed
GOAL_P99_100_MS = 100.0
GOAL_P99_500_BROKER_MS = 250.0
SETTLE_S = 2.0  # after every viewer connected, before the window
RUN_START_TIMEOUT_S = 600.0  # the run's start compiles the kernels when numba's cache is cold


def require_new_protocol(srv: ConsoleServer, token: str) -> dict[str, Any]:
    try:
        return dict(srv.api("GET", "/api/live/endpoints", token=token))
    except ApiFailure as exc:
        raise NotSupported(
            f"the console does not speak the new live protocol: GET /api/live/endpoints "
            f"answered {exc.status} (binary frames, gateways and the NATS publisher are not "
            "merged yet)"
        ) from exc


def steps_duration_s(counts: tuple[int, ...], window_s: float) -> float:
    """Plant time the run must last for every step: connect (~20 viewers/s on a loaded host),
    settle, window, collect and close, plus a margin [s]; the run is stopped after the last."""
    return sum(n / 20.0 + SETTLE_S + window_s + 10.0 for n in counts) + 20.0


def measure_step(
    mode: str,
    n: int,
    urls: list[str],
    token: str,
    window_s: float,
    monitor: Monitor,
    pids: dict[str, list[int]],
    processes: int,
) -> dict[str, Any]:
    fmt = "json" if mode == "json" else "binary"
    group = ViewerGroup(urls, token, n, fmt, processes, cpus=load_cpus(), nice=VIEWER_NICE)
    try:
        ready = group.wait_ready()
        if ready["connected"] < n:
            raise RuntimeError(f"{n - ready['connected']} of {n} viewers did not connect: "
                               f"{ready['errors']}")  # fmt: skip
        time.sleep(SETTLE_S)
        wait0 = run_queue_wait_s(pids["console"])
        before = {k: cpu_s(v) for k, v in {**pids, "load": group.pids}.items()}
        t0 = time.time()
        group.start()
        time.sleep(window_s)
        t1 = time.time()
        after = {k: cpu_s(v) for k, v in {**pids, "load": group.pids}.items()}
        wait1 = run_queue_wait_s(pids["console"])
        results = group.stop()
    finally:
        group.close()
    viewers = [v for r in results for v in r["viewers"]]
    lat = np.array([x for r in results for x in r["latencies_ms"]])
    if fmt == "binary" and sum(v["text_batches"] for v in viewers):
        raise NotSupported(
            "the console sent JSON text batches to a format=binary subscription: it does not "
            "speak the binary live protocol"
        )
    rates = np.array([v["rate_hz"] for v in viewers])
    wall = t1 - t0
    cpu = {k: 100.0 * (after[k] - before[k]) / wall for k in after}
    cpu["console_wait"] = 100.0 * (wait1 - wait0) / wall
    return {
        "mode": mode, "viewers": n, "window_s": wall,
        "rate_median": float(np.median(rates)), "rate_min": float(rates.min()),
        "rows_min": min(v["rows_per_s"] for v in viewers),
        "degraded": sum(v["degraded_batches"] for v in viewers),
        "reasons": sorted({x for v in viewers for x in v["gateway_reasons"]}),
        "p50": float(np.percentile(lat, 50)) if len(lat) else math.nan,
        "p99": float(np.percentile(lat, 99)) if len(lat) else math.nan,
        "max": float(lat.max()) if len(lat) else math.nan,
        "resyncs": sum(v["resyncs"] for v in viewers),
        "gaps": sum(v["seq_gaps"] for v in viewers),
        "disconnects": sum(v["disconnected"] for v in viewers),
        "cpu": cpu, "missed": monitor.missed_between(t0, t1),
        "run_ended": monitor.ended_before(t1), "load_1min": os.getloadavg()[0],
    }  # fmt: skip


def load_cpus() -> str:
    """Every CPU but the real-time worker's (on two cores: CPU 0)."""
    from hils.bench.settings import load_bench

    worker = load_bench("virtual-bench").realtime.worker_cpu
    others = sorted(os.sched_getaffinity(0) - {worker}) or sorted(os.sched_getaffinity(0))
    return ",".join(str(c) for c in others)


@contextlib.contextmanager
def mode_setup(mode: str, tmp: Path) -> Iterator[tuple[ConsoleServer, list[str], dict]]:
    """The console (and for ``broker``: nats-server and two gateways); yields the console,
    the viewers' URLs and the pids whose CPU is measured."""
    with contextlib.ExitStack() as stack:
        env: dict[str, str] = {}
        nats = None
        if mode == "broker":
            nats = stack.enter_context(NatsServer())
            env["HILS_LIVE_BROKER"] = nats.url
        srv = ConsoleServer(tmp / mode, env).start()
        stack.callback(srv.stop)
        assert srv.proc is not None
        pids: dict[str, list[int]] = {"console": [srv.proc.pid]}
        urls = [f"ws://127.0.0.1:{srv.port}/api/live"]
        if mode != "json":
            require_new_protocol(srv, srv.admin())
        if mode == "broker":
            assert nats is not None
            gws = stack.enter_context(Gateways(srv.base, nats.url, 2, tmp))
            urls = gws.urls
            pids["gateways"] = gws.pids
            pids["nats"] = [nats.pid]
        yield srv, urls, pids


def run_mode(mode: str, counts: tuple[int, ...], window_s: float, processes: int) -> dict[str, Any]:
    """One HILS run; every viewer count stepped inside it."""
    load0 = os.getloadavg()
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="hils-live-bench-") as tmp, \
            mode_setup(mode, Path(tmp)) as (srv, urls, pids):  # fmt: skip
        user, password = srv.add_user("viewer")
        viewer_token = srv.token(user, password)
        with run_campaign(srv, steps_duration_s(counts, window_s)) as run:
            monitor = run.monitor
            monitor.wait_running(RUN_START_TIMEOUT_S)
            for n in counts:
                if monitor.ended_before(time.time()):
                    rows.append({"mode": mode, "viewers": n, "skipped": "the run had ended"})
                    continue
                try:
                    rows.append(
                        measure_step(
                            mode, n, urls, viewer_token, window_s, monitor, pids, processes
                        )
                    )
                except RuntimeError as exc:  # viewers that did not connect, a generator that died
                    if isinstance(exc, NotSupported):
                        raise
                    rows.append({"mode": mode, "viewers": n, "skipped": str(exc)[:300]})
                time.sleep(1.0)  # the closed viewers gone before the next step
        record = run.record
    return {"mode": mode, "rows": rows, "record": record, "load": (load0, os.getloadavg())}


def goal(r: dict[str, Any]) -> tuple[str, str]:
    """The goal a row is held to and whether it met it ("" when none applies)."""
    if r["viewers"] == 100:
        ok = r["rate_min"] >= GOAL_RATE_HZ and r["p99"] <= GOAL_P99_100_MS and r["missed"] == 0
        return f">= {GOAL_RATE_HZ:g}/s, p99 <= {GOAL_P99_100_MS:g} ms, 0 missed", _met(ok)
    if r["viewers"] == 500 and r["mode"] == "broker":
        return f"p99 <= {GOAL_P99_500_BROKER_MS:g} ms", _met(r["p99"] <= GOAL_P99_500_BROKER_MS)
    return "", ""


def _met(ok: bool) -> str:
    return "met" if ok else "missed"


def _ms(x: float) -> str:
    return f"{x:.0f}" if x >= 10 else f"{x:.1f}"


HEADER = [
    "mode", "viewers", "batches/s per viewer median / min", "rows/s per viewer min",
    "latency p50 / p99 / max ms", "resyncs", "seq gaps", "degraded batches", "disconnects",
    "console CPU % (waiting for a CPU %)", "gateways CPU % (nats)", "load generator CPU %",
    "missed periods", "host load (1 min)", "goal", "met",
]  # fmt: skip


def table_rows(rows: list[dict[str, Any]]) -> list[list[str]]:
    out = []
    for r in rows:
        if "skipped" in r:
            out.append([r["mode"], str(r["viewers"]), f"not measured: {r['skipped']}",
                        *[""] * (len(HEADER) - 3)])  # fmt: skip
            continue
        cpu = r["cpu"]
        gw = f"{cpu['gateways']:.0f} ({cpu['nats']:.0f})" if "gateways" in cpu else "-"
        ended = " (run ended)" if r["run_ended"] else ""
        out.append([
            r["mode"], str(r["viewers"]), f"{r['rate_median']:.1f} / {r['rate_min']:.1f}",
            f"{r['rows_min']:.0f}", f"{_ms(r['p50'])} / {_ms(r['p99'])} / {_ms(r['max'])}",
            str(r["resyncs"]), str(r["gaps"]), str(r["degraded"]), str(r["disconnects"]),
            f"{cpu['console']:.0f} ({cpu['console_wait']:.0f})", gw,
            f"{cpu['load']:.0f}", f"{r['missed'] if r['missed'] >= 0 else 'unknown'}{ended}",
            f"{r['load_1min']:.1f}", *goal(r),
        ])  # fmt: skip
    return out


def print_mode(table: Callable[..., None], res: dict[str, Any], window_s: float) -> None:
    rec = res["record"] or {}
    stats = rec.get("statistics") or {}
    (a, _, _), (b, _, _) = res["load"]
    table(
        f"Live fan-out, mode {res['mode']}: viewers of a live 1 kHz HILS run (demo-hils), "
        f"{window_s:g} s windows; CPU as % of one core ({os.cpu_count()} CPUs, clock tick "
        f"1/{CLK_TCK} s)",
        HEADER,
        table_rows(res["rows"]),
    )
    for r in res["rows"]:
        if r.get("reasons"):
            print(f"{r['mode']} {r['viewers']}: gateways degraded: {'; '.join(r['reasons'][:3])}")
    print(
        f"run {rec.get('id')}: {rec.get('status')} ({rec.get('cause')}); whole run: "
        f"missed_periods {stats.get('missed_periods')}, overruns {stats.get('overruns')}, "
        f"periods {stats.get('periods')}; load average (1 min) before / after "
        f"{a:.2f} / {b:.2f}; load generator pinned to CPU {load_cpus()}, nice {VIEWER_NICE}"
    )


def print_section(
    table: Callable[..., None],
    quick: bool,
    modes: tuple[str, ...] | None = None,
    counts: tuple[int, ...] | None = None,
    window_s: float | None = None,
    processes: int = 4,
    strict: bool = False,
) -> int:
    """The tables; returns how many modes could not run (strict: raise instead)."""
    if shutil.which("nats-server") is None and not Path("/usr/sbin/nats-server").exists():
        modes = tuple(m for m in (modes or MODES) if m != "broker")
    modes = modes or (("json", "binary") if quick else MODES)
    counts = counts or (QUICK_VIEWERS if quick else FULL_VIEWERS)
    window_s = window_s or (8.0 if quick else 15.0)
    from tests.benchmarks.frontend_bench import realtime_lock  # one HILS run on the machine

    failed = 0
    for mode in modes:
        try:
            with realtime_lock():
                res = run_mode(mode, counts, window_s, processes)
        except (NotSupported, urllib.error.URLError) as exc:
            if strict:
                raise
            failed += 1
            print(f"\nLive fan-out, mode {mode}: not run: {exc}")
            continue
        print_mode(table, res, window_s)
    return failed


def main() -> None:
    from tests.benchmarks.run_all import table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 and 100 viewers, embedded, 8 s")
    ap.add_argument("--modes", help=f"comma-separated of {','.join(MODES)}")
    ap.add_argument("--viewers", help="comma-separated viewer counts, e.g. 20,100,500")
    ap.add_argument("--window-s", type=float, help="measurement window per step [s]")
    ap.add_argument("--processes", type=int, default=4, help="load generator processes")
    ap.add_argument("--viewer-nice", type=int, default=0,
                    help="niceness of the load generator (it stands for other machines: a "
                    "positive value lets the servers on its CPU go first)")  # fmt: skip
    args = ap.parse_args()
    global VIEWER_NICE
    VIEWER_NICE = args.viewer_nice
    modes = tuple(args.modes.split(",")) if args.modes else None
    if modes and set(modes) - set(MODES):
        ap.error(f"--modes: unknown {sorted(set(modes) - set(MODES))}; one of {MODES}")
    counts = tuple(int(x) for x in args.viewers.split(",")) if args.viewers else None
    try:
        failed = print_section(table, args.quick, modes, counts, args.window_s, args.processes,
                               strict=modes is not None)  # fmt: skip
    except NotSupported as exc:
        sys.exit(f"live fan-out: {exc}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
