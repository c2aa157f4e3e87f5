"""Parts of the live fan-out benchmark (``live_fanout_bench.py``): the HILS run it watches,
the monitor connection that reads the run's missed periods, the load generator's processes
(``live_viewers.py``), a private ``nats-server`` and the ``hils live gateway`` processes, and
the CPU time of a process from ``/proc``."""

from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from tests.e2e.support import HILS, ROOT, ApiFailure, ConsoleServer, free_port

CLK_TCK = os.sysconf("SC_CLK_TCK")  # ticks per second of utime/stime in /proc/<pid>/stat
NATS_SERVER = "/usr/sbin/nats-server"
READY_TIMEOUT_S = 180.0
CATCH_UP_TIMEOUT_S = 15.0  # the monitor's batches reach past a window's end


class NotSupported(RuntimeError):
    """The console does not speak the new live protocol a mode needs."""


def cpu_s(pids: list[int]) -> float:
    """utime + stime of the processes [s] (their threads included; a gone one counts 0)."""
    total = 0
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) "
        total += int(fields[11]) + int(fields[12])  # fields 14 and 15 of proc(5)
    return total / CLK_TCK


def run_queue_wait_s(pids: list[int]) -> float:
    """Time the processes' threads were runnable but waiting for a CPU [s]: the second field
    of ``/proc/<pid>/task/<tid>/schedstat`` [ns], summed (threads that ended are not counted).
    High beside a low CPU share: the process is starved by the host, not busy or blocked."""
    total = 0
    for pid in pids:
        for stat in Path(f"/proc/{pid}/task").glob("*/schedstat"):
            with contextlib.suppress(OSError, IndexError, ValueError):
                total += int(stat.read_text().split()[1])
    return total / 1e9


@dataclass
class Monitor:
    """One JSON viewer of ``/api/live`` subscribed to ``missed_periods`` (a thread, the sync
    ``websockets`` client): the worker's cumulative counter by the wall time its rows reached
    the console (the batch's ``newest_push_s``; its max is the counter at its newest row)."""

    url: str
    samples: list[tuple[float, float]] = field(default_factory=list)  # (newest_push_s, missed)
    plant_time_s: float = 0.0
    ended: tuple[float, str] | None = None  # (wall time, status) of run_ended
    error: str | None = None

    def start(self) -> Monitor:
        self.stop_flag = threading.Event()
        self.thread = threading.Thread(target=self._run, name="live-monitor", daemon=True)
        self.thread.start()
        return self

    def _run(self) -> None:
        from websockets.sync.client import connect

        try:
            with connect(self.url, max_size=2**24) as ws:
                ws.send(json.dumps({"type": "subscribe", "signals": ["missed_periods"]}))
                while not self.stop_flag.is_set():
                    with contextlib.suppress(TimeoutError):
                        self._on(ws.recv(timeout=0.5))
        except Exception as exc:
            self.error = f"{type(exc).__name__}: {exc}"

    def _on(self, msg: str | bytes) -> None:
        if isinstance(msg, bytes):
            return
        m = json.loads(msg)
        if m["type"] == "batch" and m.get("newest_push_s") is not None:
            missed = m["max"].get("missed_periods")
            self.plant_time_s = m["max"].get("time_s") or self.plant_time_s
            if missed is not None:
                self.samples.append((float(m["newest_push_s"]), float(missed)))
        elif m["type"] == "run_ended" and self.ended is None:
            self.ended = (time.time(), str(m["status"]))

    def close(self) -> None:
        self.stop_flag.set()
        self.thread.join(timeout=5)

    def wait_running(self, timeout_s: float, plant_time_s: float = 2.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.plant_time_s < plant_time_s:
            if self.error or self.ended or time.monotonic() > deadline:
                raise RuntimeError(f"the HILS run did not reach {plant_time_s} s of plant time "
                                   f"({self.error or self.ended or 'timeout'})")  # fmt: skip
            time.sleep(0.2)

    def ended_before(self, t: float) -> bool:
        return self.ended is not None and self.ended[0] <= t

    def missed_at(self, t: float) -> float:
        """The counter of the newest rows that reached the console by wall time ``t``."""
        before = [m for s, m in self.samples if s <= t]
        return before[-1] if before else (self.samples[0][1] if self.samples else math.nan)

    def missed_between(self, t0: float, t1: float) -> int:
        deadline = time.monotonic() + CATCH_UP_TIMEOUT_S
        while not (self.samples and self.samples[-1][0] >= t1) and self.ended is None:
            if time.monotonic() > deadline:
                return -1  # the monitor's batches never reached past t1
            time.sleep(0.1)
        return int(self.missed_at(t1) - self.missed_at(t0))


@dataclass
class BenchRun:
    monitor: Monitor
    run_id: str = ""
    record: dict[str, Any] | None = None


@contextlib.contextmanager
def run_campaign(srv: ConsoleServer, duration_s: float) -> Iterator[BenchRun]:
    """The demo HILS campaign, repeated to last ``duration_s`` of plant time, created over REST
    and started by an operator; the monitor connected first. Stopped (and its record read) on
    exit."""
    from hils.physics.model.cycle import load_cycle

    doc = next(c for c in srv.api("GET", "/api/campaigns", token=srv.admin())
               if c["name"] == "demo-hils")["document"]  # fmt: skip
    cycle_s = load_cycle(doc["campaign"]["cycle"]).duration_s
    reps = max(1, math.ceil(duration_s / cycle_s))
    doc["campaign"] = {**doc["campaign"], "name": f"bench-live-{os.getpid()}", "repetitions": reps}
    cid = srv.api("POST", "/api/campaigns", doc, srv.admin())["id"]
    user, password = srv.add_user("operator")
    token = srv.token(user, password)
    monitor = Monitor(f"ws://127.0.0.1:{srv.port}/api/live?token={token}").start()
    run = BenchRun(monitor)
    try:
        run.run_id = srv.api("POST", f"/api/campaigns/{cid}/runs", token=token)["id"]
        yield run
    finally:
        monitor.close()
        if run.run_id:
            with contextlib.suppress(ApiFailure):  # 409: it ended by itself (a trip)
                srv.api("POST", f"/api/runs/{run.run_id}/stop", token=token)
            run.record = srv.wait_run_final(run.run_id, 90)


class ViewerGroup:
    """``n`` viewers in ``processes`` processes of ``live_viewers.py`` pinned to ``cpus``."""

    def __init__(
        self,
        urls: list[str],
        token: str,
        n: int,
        fmt: str,
        processes: int,
        cpus: str,
        compression: str = "deflate",
        nice: int = 0,
    ) -> None:
        k = max(1, min(processes, n))
        self.logs: list[IO[str]] = []
        self.procs: list[subprocess.Popen[str]] = []
        for i in range(k):
            share = n // k + (i < n % k)
            # rotate the URLs so that viewers split evenly between gateways over the processes
            mine = urls[i % len(urls) :] + urls[: i % len(urls)]
            log = tempfile.TemporaryFile("w+")  # noqa: SIM115 (closed in close)
            cmd = [sys.executable, "-m", "tests.benchmarks.live_viewers", "--token", token,
                   "--viewers", str(share), "--format", fmt, "--cpus", cpus,
                   "--compression", compression, "--nice", str(nice)]  # fmt: skip
            for u in mine:
                cmd += ["--url", u]
            self.procs.append(subprocess.Popen(cmd, cwd=ROOT, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=log, text=True))  # fmt: skip
            self.logs.append(log)

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self.procs]

    def _line(self, i: int) -> dict[str, Any]:
        p = self.procs[i]
        assert p.stdout is not None
        line = p.stdout.readline()
        if not line:
            self.logs[i].seek(0)
            raise RuntimeError(f"load generator {p.pid} ended: {self.logs[i].read()[-2000:]}")
        return dict(json.loads(line))

    def _send(self, text: str) -> None:
        for p in self.procs:
            assert p.stdin is not None
            p.stdin.write(text + "\n")
            p.stdin.flush()

    def wait_ready(self) -> dict[str, Any]:
        ready = [self._line(i) for i in range(len(self.procs))]
        return {"connected": sum(r["connected"] for r in ready),
                "errors": sorted({e for r in ready for e in r["errors"]})}  # fmt: skip

    def start(self) -> None:
        self._send("start")

    def stop(self) -> list[dict[str, Any]]:
        self._send("stop")
        return [self._line(i) for i in range(len(self.procs))]

    def close(self) -> None:
        for p in self.procs:
            with contextlib.suppress(OSError):
                if p.stdin:
                    p.stdin.close()
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        for log in self.logs:
            log.close()


def wait_port(port: int, proc: subprocess.Popen[Any], what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"{what} exited ({proc.returncode})")
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 1):
            return
        time.sleep(0.2)
    raise RuntimeError(f"{what} did not listen on port {port} in {timeout_s:g} s")


class NatsServer:
    """``nats-server -a 127.0.0.1 -p <free port>`` for one mode's run (never the machine's
    4222)."""

    def __enter__(self) -> NatsServer:
        self.port = free_port()
        self.url = f"nats://127.0.0.1:{self.port}"
        cmd = [NATS_SERVER, "-a", "127.0.0.1", "-p", str(self.port)]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.pid = self.proc.pid
        wait_port(self.port, self.proc, "nats-server")
        return self

    def __exit__(self, *_: object) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=10)


class Gateways:
    """``count`` processes of ``hils live gateway --broker URL --console BASE`` on free ports."""

    def __init__(self, console: str, broker: str, count: int, log_dir: Path) -> None:
        self.console, self.broker, self.count, self.log_dir = console, broker, count, log_dir
        self.procs: list[subprocess.Popen[str]] = []
        self.urls: list[str] = []

    def __enter__(self) -> Gateways:
        probe = subprocess.run([str(HILS), "live", "gateway", "--help"], capture_output=True,
                               text=True, timeout=60)  # fmt: skip
        if probe.returncode != 0:
            raise NotSupported(f"`hils live gateway` is not there (exit {probe.returncode}: "
                               f"{(probe.stderr or probe.stdout).strip()[-300:]})")  # fmt: skip
        try:
            for k in range(1, self.count + 1):
                port = free_port()
                log = open(self.log_dir / f"gateway-{k}.log", "w")
                cmd = [str(HILS), "live", "gateway", "--console", self.console,
                       "--broker", self.broker, "--host", "127.0.0.1", "--port", str(port),
                       "--name", f"gateway-{k}"]  # fmt: skip
                p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)
                self.procs.append(p)
                wait_port(port, p, f"gateway-{k} (log {log.name})")
                self.urls.append(f"ws://127.0.0.1:{port}/api/live")
        except BaseException:
            self.__exit__()
            raise
        return self

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self.procs]

    def __exit__(self, *_: object) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
