"""Live gateway processes (``hils live gateway``) beside a real console: the console's login
rules (4401 without a valid token, 4403 for a foreign Origin, a logged-out token closed), and
the embedded feed (``/api/live/feed``: a wrong feed token is refused) delivering the batches of
a (fake) HILS run to viewers in JSON and binary, the gateway's health in every batch."""

from __future__ import annotations

import json
import time
import urllib.request
from pathlib import Path

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus

from hils.app.live.frames import decode_frame

from .live_gateway_support import GatewayProcess, InProcessConsole, open_viewer, until
from .runs_support import use_fake_hils


@pytest.fixture
def console(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    use_fake_hils(monkeypatch)
    c = InProcessConsole(tmp_path)
    yield c
    c.stop()


@pytest.fixture
def gateway(console: InProcessConsole):
    g = GatewayProcess(
        console.url, "--feed-secret-file", str(console.feed_secret), "--recheck-s", "1"
    )
    g.wait_listening()
    yield g
    g.stop()


def _closed_code(ws) -> int:
    with pytest.raises(ConnectionClosed) as e:
        while True:
            ws.recv(timeout=10)
    assert e.value.rcvd is not None
    return e.value.rcvd.code


def test_the_gateway_refuses_like_the_console(console, gateway):
    with open_viewer(gateway.url) as ws:  # no token
        assert _closed_code(ws) == 4401
    with open_viewer(gateway.url + "?token=not-a-token") as ws:
        assert _closed_code(ws) == 4401
    token = console.user("viewer")
    with open_viewer(gateway.url, headers={"Cookie": f"hils_token={token}"}) as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "hello"  # the cookie, as a browser
        with open_viewer(  # the cookie from a page of another origin
            gateway.url,
            headers={"Cookie": f"hils_token={token}", "Origin": "http://evil.example:8000"},
        ) as foreign:
            assert _closed_code(foreign) == 4403
    with open_viewer(gateway.url, headers={"Origin": console.url, "Cookie": f"hils_token={token}"}):
        pass  # the console's own origin is allowed
    with pytest.raises(InvalidStatus):  # only /api/live is served
        open_viewer(gateway.url.replace("/api/live", "/api/other"), token)


def test_a_logged_out_token_is_closed(console, gateway):
    token = console.user("viewer")
    with open_viewer(gateway.url, token) as ws:
        hello = json.loads(ws.recv(timeout=10))
        assert hello["type"] == "hello" and hello["run"] is None
        console.call("POST", "/api/auth/logout", token=token)
        t0 = time.monotonic()
        assert _closed_code(ws) == 4401  # re-checked every --recheck-s (1 s here)
        assert time.monotonic() - t0 < 5


def test_a_wrong_feed_token_is_refused(console, tmp_path):
    wrong = tmp_path / "wrong.token"
    wrong.write_text("not-the-token")
    g = GatewayProcess(console.url, "--feed-secret-file", str(wrong))
    try:
        assert g.proc.wait(timeout=30) == 1
        out = g.first_line + (g.proc.stdout.read() if g.proc.stdout else "")
        assert "refused the feed token" in out, out
    finally:
        g.stop()


def test_the_embedded_feed_delivers_batches_through_the_gateway(console, gateway):
    op, viewer = console.user("operator"), console.user("viewer")
    cids = {c["name"]: c["id"] for c in console.call("GET", "/api/campaigns", token=op)}
    with (
        open_viewer(gateway.url, viewer) as as_json,
        open_viewer(gateway.url + "?format=binary&max_samples_per_s=50", viewer) as as_binary,
    ):
        assert json.loads(as_json.recv(timeout=10))["type"] == "hello"
        assert json.loads(as_binary.recv(timeout=10))["type"] == "hello"
        run_id = console.call("POST", f"/api/campaigns/{cids['demo-hils']}/runs", token=op)["id"]
        run = until(as_json, "run")
        assert run["run_id"] == run_id and "shaft_torque_Nm" in run["columns"]
        batches = [until(as_json, "batch") for _ in range(10)]
        seqs = [b["seq"] for b in batches]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        b = batches[-1]
        assert b["run_id"] == run_id and b["stride"] == 5  # 1 kHz / 200 samples/s
        assert b["gateway"]["name"] == "gateway-1" and b["gateway"]["nominal_rate_hz"] == 30
        assert set(b["signals"]) >= {"time_s", "shaft_torque_Nm"}
        frame = decode_frame(until(as_binary, "batch"))
        assert frame.header["stride"] == 20  # ceil(1000 / 50), a multiple of 5
        assert frame.header["signals"][0] == "time_s" and frame.header["gateway"]["name"]
        if frame.header["rows"] > 1:
            assert abs(frame.time_s[1] - frame.time_s[0] - 0.020) < 1e-9  # every 20th row
        state = until(as_json, "state")
        assert state["gateway"]["name"] == "gateway-1" and state["state"]["run_id"] == run_id
        console.call("POST", f"/api/runs/{run_id}/stop", token=op)
        ended = until(as_json, "run_ended", timeout_s=30)
        assert ended == {"type": "run_ended", "run_id": run_id, "status": "stopped"}


def test_endpoints_announce_the_configured_gateways(tmp_path, monkeypatch):
    use_fake_hils(monkeypatch)
    c = InProcessConsole(tmp_path, live_gateways=2, live_gateway_port=8201)
    try:
        token = c.user("viewer")
        got = c.call("GET", "/api/live/endpoints", token=token)
        assert got == {
            "endpoints": [
                {"name": "gateway-1", "url": "ws://127.0.0.1:8201/api/live"},
                {"name": "gateway-2", "url": "ws://127.0.0.1:8202/api/live"},
            ],
            "fallback": "/api/live",
        }
        req_csp = c.call_headers("/api/health")["content-security-policy"]
        assert "connect-src 'self' ws://*:8201 wss://*:8201 ws://*:8202 wss://*:8202" in req_csp
    finally:
        c.stop()


def test_hils_serve_starts_its_gateways_and_they_die_with_it(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    from .live_gateway_support import free_port

    port, gw_port = free_port(), free_port()
    env = {
        **os.environ,
        "HILS_DATA_DIR": str(tmp_path / "data"),
        "HILS_VISER_PORT": "0",
        "HILS_FRONTEND_DIR": str(tmp_path / "none"),
        "HILS_ADMIN_PASSWORD": "admin-test-password",
        "HILS_PASSWORD_HASH_TIME_COST": "1",
        "HILS_PASSWORD_HASH_MEMORY_KIB": "1024",
        "HILS_LIVE_GATEWAYS": "1",
        "HILS_LIVE_GATEWAY_PORT": str(gw_port),
    }
    env.pop("HILS_DATABASE_URL", None)
    command = [sys.executable, "-m", "hils.cli", "serve", "--port", str(port)]
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline, token = time.monotonic() + 60, None
        while token is None:
            assert time.monotonic() < deadline and proc.poll() is None
            try:
                req = urllib.request.Request(
                    f"http://127.0.0.1:{port}/api/auth/login",
                    data=json.dumps(
                        {"username": "admin", "password": "admin-test-password"}
                    ).encode(),
                    headers={"Content-Type": "application/json"},
                )
                with urllib.request.urlopen(req, timeout=5) as r:
                    token = json.loads(r.read())["access_token"]
            except OSError:
                time.sleep(0.2)
        req = urllib.request.Request(
            f"http://127.0.0.1:{port}/api/live/endpoints",
            headers={"Authorization": f"Bearer {token}"},
        )
        with urllib.request.urlopen(req, timeout=5) as r:
            (endpoint,) = json.loads(r.read())["endpoints"]
        assert endpoint == {"name": "gateway-1", "url": f"ws://127.0.0.1:{gw_port}/api/live"}
        deadline = time.monotonic() + 30
        while True:
            try:
                with open_viewer(endpoint["url"], token) as ws:
                    hello = json.loads(ws.recv(timeout=10))
                break
            except OSError:
                assert time.monotonic() < deadline
                time.sleep(0.2)
        assert hello["type"] == "hello" and hello["batch_hz"] == 30
        proc.send_signal(signal.SIGKILL)  # the server dies at once: its gateways with it
        proc.wait(10)
        deadline = time.monotonic() + 10
        while True:
            try:
                with open_viewer(endpoint["url"], token, open_timeout=1):
                    pass
            except OSError:
                break  # nothing listens any more
            assert time.monotonic() < deadline, "the gateway outlived its server"
            time.sleep(0.2)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
