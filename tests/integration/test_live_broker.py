"""The live stream through NATS during a real HILS run of the demo campaign: ``hils serve`` with
``HILS_LIVE_BROKER`` (the test's own ``nats-server`` on a free loopback port), two gateway
processes, viewers on both following the endpoint failover rule of the contract (one endpoint at
random, the next on close or failure, last the console's own ``/api/live``). One gateway is
SIGKILLed mid-run: its viewers go on on the other with increasing ``seq``; the run ends
``completed`` with the missed periods of the same run without viewers."""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tests.api.live_gateway_support import free_port
from tests.api.test_server_killed import Console
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from hils.app.live.frames import decode_frame

pytestmark = [pytest.mark.realtime, pytest.mark.usefixtures("realtime_lock")]
NATS_SERVER = shutil.which("nats-server") or "/usr/sbin/nats-server"
VIEWERS = 20  # 10 on each gateway on average (the 500-viewer figure is the benchmark's)
KILL_AT_S = 6.0  # plant time at which gateway-1 is SIGKILLed [s]


class NatsServer:
    def __init__(self, tmp: Path) -> None:
        if not os.access(NATS_SERVER, os.X_OK):
            pytest.fail(f"{NATS_SERVER} missing: make nats (apt-get install nats-server)")
        self.port = free_port()
        self.url = f"nats://127.0.0.1:{self.port}"
        self.log = open(tmp / "nats.log", "w")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [NATS_SERVER, "-a", "127.0.0.1", "-p", str(self.port)],
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        _wait_port(self.port, self.proc)

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(10)
        self.log.close()


def _wait_port(port: int, proc: subprocess.Popen[Any], timeout_s: float = 30.0) -> None:
    import socket

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                return
        except OSError:
            assert proc.poll() is None, f"process {proc.args[0]} exited"
            time.sleep(0.1)
    raise TimeoutError(f"nothing listens on {port}")


def _gateway(console: Console, broker: str, port: int, name: str, log: Path) -> Any:
    out = open(log, "w")  # noqa: SIM115
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hils.cli",
            "live",
            "gateway",
            "--broker",
            broker,
            "--console",
            f"http://127.0.0.1:{console.port}",
            "--port",
            str(port),
            "--name",
            name,
        ],
        stdout=out,
        stderr=subprocess.STDOUT,
    )
    _wait_port(port, proc)
    return proc


class FailoverViewer(threading.Thread):
    """A viewer following the contract's endpoint rule, batches as binary frames."""

    def __init__(self, console: Console, token: str, rng: random.Random) -> None:
        super().__init__(daemon=True)
        got = console.call("GET", "/api/live/endpoints")
        urls = [e["url"] for e in got["endpoints"]]
        start = rng.randrange(len(urls))
        fallback = f"ws://127.0.0.1:{console.port}{got['fallback']}"
        self.candidates = [*urls[start:], *urls[:start], fallback]
        self.token = token
        self.stop = threading.Event()
        self.batches: list[tuple[float, int, str, float]] = []  # (received, seq, gateway, age)
        self.connections: list[str] = []
        self.ended: dict[str, Any] | None = None

    def run(self) -> None:
        i = 0
        while not self.stop.is_set():
            url = self.candidates[min(i, len(self.candidates) - 1)]
            with contextlib.suppress(ConnectionClosed, OSError, TimeoutError):
                self._watch(url)
            i += 1  # on close or failure: the next; last (and then again) the fallback
            time.sleep(0.05)

    def _watch(self, url: str) -> None:
        with connect(
            f"{url}?format=binary",
            additional_headers={"Authorization": f"Bearer {self.token}"},
            open_timeout=5,
            compression=None,
        ) as ws:
            self.connections.append(url)
            while not self.stop.is_set():
                msg = ws.recv(timeout=5)
                now = time.time()
                if isinstance(msg, bytes):
                    h = decode_frame(msg).header
                    gw = (h.get("gateway") or {}).get("name", "console")
                    self.batches.append((now, h["seq"], gw, now - h["server_time_s"]))
                elif json.loads(msg)["type"] == "run_ended":
                    self.ended = json.loads(msg)


def _wait_plant_time(console: Console, run_id: str, t_s: float, timeout_s: float = 240) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        live = console.call("GET", f"/api/runs/{run_id}").get("live") or {}
        if (live.get("time_s") or 0.0) >= t_s:
            return
        assert time.monotonic() < deadline, live
        time.sleep(0.05)


def _run_to_end(console: Console, cid: int, during: Any = None) -> dict[str, Any]:
    run_id = console.call("POST", f"/api/campaigns/{cid}/runs")["id"]
    if during is not None:
        during(run_id)
    deadline = time.monotonic() + 300
    while True:
        rec = console.call("GET", f"/api/runs/{run_id}")
        if rec["live"] is None and rec["status"] not in ("queued", "starting", "running"):
            return rec
        assert time.monotonic() < deadline, rec["status"]
        time.sleep(0.2)


def _missed(rec: dict[str, Any]) -> int:
    stats = rec.get("statistics") or {}
    return int(stats.get("missed_periods", (rec.get("health") or {}).get("missed_periods", 0)))


def test_viewers_through_nats_and_two_gateways_survive_a_gateway_kill(tmp_path, monkeypatch):
    nats = NatsServer(tmp_path)
    ports = [free_port(), free_port()]
    urls = ",".join(f"ws://127.0.0.1:{p}/api/live" for p in ports)
    monkeypatch.setenv("HILS_LIVE_BROKER", nats.url)
    monkeypatch.setenv("HILS_LIVE_GATEWAY_URLS", urls)
    console = Console(tmp_path / "data")
    gateways: list[Any] = []
    viewers: list[FailoverViewer] = []
    try:
        gateways = [
            _gateway(console, nats.url, p, f"gateway-{i + 1}", tmp_path / f"gw{i + 1}.log")
            for i, p in enumerate(ports)
        ]
        cid = {c["name"]: c["id"] for c in console.call("GET", "/api/campaigns")}["demo-hils"]
        baseline = _run_to_end(console, cid)  # the same run without viewers
        assert baseline["status"] == "completed", baseline.get("cause")

        rng = random.Random(4)
        viewers = [FailoverViewer(console, console.token, rng) for _ in range(VIEWERS)]
        for v in viewers:
            v.start()
        killed_at: list[float] = []

        def kill_gateway_1(run_id: str) -> None:
            _wait_plant_time(console, run_id, KILL_AT_S)
            gateways[0].send_signal(signal.SIGKILL)
            gateways[0].wait()
            killed_at.append(time.time())

        rec = _run_to_end(console, cid, during=kill_gateway_1)
        time.sleep(1.0)
    finally:
        for v in viewers:
            v.stop.set()
        for v in viewers:
            v.join(timeout=10)
        for g in gateways:
            if g.poll() is None:
                g.terminate()
                g.wait(10)
        console.stop()
        nats.stop()

    assert rec["status"] == "completed", rec.get("cause")
    missed, missed_alone = _missed(rec), _missed(baseline)
    ages = np.array([b[3] for v in viewers for b in v.batches])
    on_1 = [
        v for v in viewers if v.connections and v.connections[0].endswith(f":{ports[0]}/api/live")
    ]
    print(
        f"\nmissed periods {missed} (without viewers {missed_alone}); {len(ages)} batches, age "
        f"p50 {np.percentile(ages, 50) * 1e3:.0f} ms p99 {np.percentile(ages, 99) * 1e3:.0f} ms; "
        f"{len(on_1)} viewers moved off gateway-1"
    )
    assert missed <= missed_alone + 2  # the viewers cost the loop nothing (host noise: 2)
    assert on_1, "no viewer started on gateway-1"
    t_kill = killed_at[0]
    for v in viewers:
        seqs = [b[1] for b in v.batches]
        assert seqs and all(b > a for a, b in itertools.pairwise(seqs)), seqs[:50]
        after = [b for b in v.batches if b[0] > t_kill + 2.0]
        assert len(after) >= 10, (v.connections, len(after))  # still receiving after the kill
        assert {b[2] for b in after} == {"gateway-2"}
        assert v.ended is not None and v.ended["status"] == "completed"
    for v in on_1:
        assert len(v.connections) >= 2 and v.connections[1].endswith(f":{ports[1]}/api/live")
