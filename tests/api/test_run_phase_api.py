"""A HILS start reports where it is, from its first second: the live state's phase (bench coming
up -> compiling/arming/running) with the server's clock, the run's plan, and the same phase in
the run's REST status. The session is the API tests' fake HILS session; the bench start is
held on a gate so the first phase can be seen."""

from __future__ import annotations

import threading
import time

from .runs_support import campaign_ids, use_fake_hils, wait_final


def _token(headers: dict[str, str]) -> str:
    return headers["Authorization"].split()[1]


def _until(ws, pred, timeout_s: float = 10.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = ws.receive_json()
        if pred(m):
            return m
    raise TimeoutError("no such message")


def test_a_hils_start_reports_its_phases_live_and_on_rest(client, login, monkeypatch):
    use_fake_hils(monkeypatch)
    import hils.app.runs.bench_manager as bm

    gate = threading.Event()

    def ensure(self, campaign):
        gate.wait(20)
        return {"host": "127.0.0.1", "can_port": 1}

    monkeypatch.setattr(bm.BenchManager, "ensure", ensure)
    op, viewer = login(client, "operator"), login(client, "viewer")
    cid = campaign_ids(client, op)["demo-hils"]
    with client.websocket_connect(f"/api/live?token={_token(viewer)}") as ws:
        hello = ws.receive_json()
        assert hello["type"] == "hello" and hello["server_time_s"] > 1e9
        before = time.time()
        run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
        st = _until(ws, lambda m: m["type"] == "state" and m["state"].get("run_id") == run_id)
        s = st["state"]
        assert s["status"] == "starting" and s["phase"] == "bench coming up"
        assert before - 1 <= s["created_s"] <= s["phase_since_s"] <= st["server_time_s"]
        assert s["duration_s"] > 0 and s["progress"] is None
        live = client.get(f"/api/runs/{run_id}", headers=op).json()["live"]
        assert live["phase"] == "bench coming up" and live["duration_s"] == s["duration_s"]

        gate.set()  # the bench is up: the session starts, the run streams
        run = _until(ws, lambda m: m["type"] == "run")
        assert run["run_id"] == run_id and run["duration_s"] == s["duration_s"]
        assert run["cycle_duration_s"] > 0 and isinstance(run["phases"], list)
        later = _until(
            ws,
            lambda m: (
                m["type"] == "state" and m["state"].get("phase") not in (None, "bench coming up")
            ),
        )
        assert later["state"]["phase"] in ("compiling", "arming", "running")
        assert later["state"]["phase_since_s"] >= s["phase_since_s"]
        batch = _until(ws, lambda m: m["type"] == "batch")
        assert batch["pushed_time_s"] <= batch["newest_push_s"] <= batch["server_time_s"]
        client.post(f"/api/runs/{run_id}/stop", headers=op)
        ended = _until(
            ws, lambda m: m["type"] == "state" and m["state"].get("phase") == "ended", 30
        )
        assert ended["state"]["run_id"] == run_id
    wait_final(client, run_id, op)
