"""WebSocket /api/live: login (cookie, header, ?token=), 4401 without, batches of a live run."""

from __future__ import annotations

import json
import time

import pytest
from starlette.websockets import WebSocketDisconnect

from hils.app.core.deps import COOKIE_NAME

from .runs_support import campaign_ids, use_fake_hils, wait_final


def _token(headers: dict[str, str]) -> str:
    return headers["Authorization"].split()[1]


def _until(ws, kind: str, timeout_s: float = 10.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = ws.receive_json()
        if m["type"] == kind:
            return m
    raise TimeoutError(kind)


@pytest.mark.parametrize("how", ["none", "bad"])
def test_without_a_valid_token_the_socket_closes_with_4401(client, how):
    url = "/api/live" if how == "none" else "/api/live?token=not-a-token"
    with client.websocket_connect(url) as ws, pytest.raises(WebSocketDisconnect) as e:
        ws.receive_json()
    assert e.value.code == 4401


@pytest.mark.parametrize("how", ["query", "cookie", "header"])
def test_any_role_may_watch_by_query_cookie_or_header(client, login, how):
    token = _token(login(client, "viewer"))
    kwargs = {}
    url = "/api/live"
    if how == "query":
        url += f"?token={token}"
    elif how == "cookie":
        client.cookies.set(COOKIE_NAME, token)
    else:
        kwargs["headers"] = {"Authorization": f"Bearer {token}"}
    with client.websocket_connect(url, **kwargs) as ws:
        hello = ws.receive_json()
    client.cookies.clear()
    assert hello["type"] == "hello" and hello["run"] is None
    assert 30 <= hello["batch_hz"] <= 60 and "shaft_torque_Nm" in hello["default_signals"]


def test_live_batches_of_a_hils_run(client, login, monkeypatch):
    use_fake_hils(monkeypatch)
    op, viewer = login(client, "operator"), login(client, "viewer")
    cid = campaign_ids(client, op)["demo-hils"]
    with client.websocket_connect(f"/api/live?token={_token(viewer)}") as ws:
        assert ws.receive_json()["type"] == "hello"
        assert client.app.state.run_manager.hub.clients  # counted as a viewer
        run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
        run = _until(ws, "run")
        assert run["run_id"] == run_id and "shaft_torque_Nm" in run["columns"]
        first = _until(ws, "batch")
        assert first["run_id"] == run_id and first["stride"] == 5  # 1 kHz / 200 samples/s
        assert {"time_s", "shaft_torque_Nm", "speed_measured_rad_per_s"} <= set(first["signals"])
        n = len(first["signals"]["time_s"])
        assert all(len(v) == n for v in first["signals"].values())
        assert first["max"]["shaft_torque_Nm"] >= max(first["signals"]["shaft_torque_Nm"])
        state = _until(ws, "state")
        assert state["state"]["run_id"] == run_id and "lateness_p99_us" in state["health"]
        ws.send_json({"type": "subscribe", "signals": ["torque_command_Nm"]})
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            b = _until(ws, "batch")
            if set(b["signals"]) == {"time_s", "torque_command_Nm"}:
                break
        else:
            raise AssertionError("subscription not applied")
        batches = [_until(ws, "batch") for _ in range(5)]
        assert [b["seq"] for b in batches] == list(range(batches[0]["seq"], batches[0]["seq"] + 5))
        ws.send_text("not json")
        assert _until(ws, "error")["message"]
        client.post(f"/api/runs/{run_id}/stop", headers=op)
        ended = _until(ws, "run_ended")
        assert ended == {"type": "run_ended", "run_id": run_id, "status": "stopped"}
    wait_final(client, run_id, op)
    assert not client.app.state.run_manager.hub.clients  # disconnected


def _until_text(ws, kind: str, timeout_s: float = 10.0) -> dict:
    """The next JSON message of ``kind`` (binary frames skipped)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = ws.receive()
        if msg.get("text") is not None and json.loads(msg["text"])["type"] == kind:
            return json.loads(msg["text"])
    raise TimeoutError(kind)


def test_binary_batches_with_a_viewers_decimation(client, login, monkeypatch):
    from hils.app.live.frames import decode_frame

    use_fake_hils(monkeypatch)
    op, viewer = login(client, "operator"), login(client, "viewer")
    cid = campaign_ids(client, op)["demo-hils"]
    url = f"/api/live?token={_token(viewer)}&format=binary&max_samples_per_s=100"
    with client.websocket_connect(url) as ws:
        assert ws.receive_json()["type"] == "hello"
        run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
        frames = []
        deadline = time.monotonic() + 10
        while len(frames) < 3 and time.monotonic() < deadline:
            msg = ws.receive()
            if msg.get("bytes") is not None:
                frames.append(decode_frame(msg["bytes"]))
        assert len(frames) == 3
        for f in frames:
            assert f.header["run_id"] == run_id and f.header["stride"] == 10  # 1 kHz / 100
            assert f.signals[0] == "time_s" and "shaft_torque_Nm" in f.signals
            assert f.values.shape == (len(f.signals) - 1, f.header["rows"])
        ws.send_json({"type": "subscribe", "signals": ["torque_command_Nm"], "format": "json"})
        b = _until_text(ws, "batch")  # JSON again, the hub's stride (no max_samples_per_s)
        assert set(b["signals"]) == {"time_s", "torque_command_Nm"} and b["stride"] == 5
        ws.send_json({"type": "subscribe", "format": "xml"})
        assert "format" in _until_text(ws, "error")["message"]
        client.post(f"/api/runs/{run_id}/stop", headers=op)
        _until_text(ws, "run_ended")
    wait_final(client, run_id, op)
