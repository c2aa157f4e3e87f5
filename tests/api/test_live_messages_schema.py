"""The live WebSocket's messages are their models (``hils.app.schemas.live``): every message a
real socket session receives validates against its model with no field the model does not
declare (and dumps back to the same JSON), and the OpenAPI document, from which the frontend's
message types are generated, carries every model."""

from __future__ import annotations

import asyncio
import inspect
import json
import time
from pathlib import Path
from typing import Any, get_args

import numpy as np
from pydantic import BaseModel

from hils.app.live.console import ConsoleLive as LiveHub
from hils.app.main import create_app
from hils.app.runs import run_phase
from hils.app.runs.run_health import RunHealth
from hils.app.schemas import live as schemas
from hils.realtime.safety_config import LIMIT_NAMES

from .runs_support import FAKE_COLUMNS, campaign_ids, use_fake_hils, wait_final

ROOT = Path(__file__).resolve().parents[2]
BY_TYPE: dict[str, type[schemas.LiveModel]] = {
    get_args(m.model_fields["type"].annotation)[0]: m for m in schemas.SERVER_MESSAGES
}


def _public_models() -> list[type[BaseModel]]:
    return [
        obj
        for name, obj in inspect.getmembers(schemas, inspect.isclass)
        if issubclass(obj, BaseModel)
        and obj.__module__ == schemas.__name__
        and not name.startswith("_")
        and obj is not schemas.LiveModel
    ]


def check(msg: dict[str, Any]) -> BaseModel:
    """``msg`` is its model exactly: no extra field at any level, nothing coerced or lost."""
    model = BY_TYPE[msg["type"]]
    assert model.model_config.get("extra") == "forbid"
    parsed = model.model_validate(msg)
    assert parsed.model_dump(mode="json", exclude_unset=True) == msg, msg["type"]
    return parsed


def _token(headers: dict[str, str]) -> str:
    return headers["Authorization"].split()[1]


def test_every_message_of_a_live_session_is_its_model(client, login, monkeypatch):
    use_fake_hils(monkeypatch)
    op, viewer = login(client, "operator"), login(client, "viewer")
    cid = campaign_ids(client, op)["demo-hils"]
    received: list[dict[str, Any]] = []

    def until(ws, pred, timeout_s: float = 15.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = ws.receive_json()
            received.append(m)
            if pred(m):
                return m
        raise TimeoutError

    with client.websocket_connect(f"/api/live?token={_token(viewer)}") as ws:
        until(ws, lambda m: m["type"] == "hello")
        ws.send_text("not json")
        until(ws, lambda m: m["type"] == "error")
        ws.send_json({"type": "subscribe", "signals": [1, 2]})
        bad = until(ws, lambda m: m["type"] == "error")
        assert "signals" in bad["message"]
        run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
        until(ws, lambda m: m["type"] == "run")
        until(ws, lambda m: m["type"] == "batch")
        until(ws, lambda m: m["type"] == "state" and m["health"].get("steps"))  # rows seen
        ws.send_json({"type": "subscribe", "signals": ["*"]})  # every column of the run
        until(ws, lambda m: m["type"] == "batch" and set(m["signals"]) == set(FAKE_COLUMNS))
        assert client.post("/api/estop", headers=op).status_code == 200
        ended = until(ws, lambda m: m["type"] == "run_ended")
        assert ended["status"] == "faulted"
        until(ws, lambda m: m["type"] == "state" and m["latch"] is not None)  # the trip latched
    wait_final(client, run_id, op)
    with client.websocket_connect(f"/api/live?token={_token(viewer)}") as ws:
        hello = until(ws, lambda m: m["type"] == "hello")
    assert hello["run"] is None and hello["latch"]["run_id"] == run_id

    for m in received:
        check(m)
    kinds = {m["type"] for m in received}
    assert kinds == set(BY_TYPE) - {"resync"}, kinds  # resync: below
    states = [m["state"] for m in received if m["type"] == "state"]
    assert any("rows_recorded" in s for s in states)  # an active run's full live_status
    assert any(set(s) == {"run_id", "mode", "status", "phase"} for s in states)  # it ended


LATCHED_ALARM = {
    "id": 7,
    "run_id": "r1",
    "limit_name": "speed_error",
    "text": "speed_error: 37.6 rad/s above warn 30 rad/s for 200 ms",
    "t_s": 2.5,
    "count": 2,
    "cleared": True,
}


def test_a_resync_and_the_alarms_are_their_models():
    async def go() -> list[dict[str, Any]]:
        hub = LiveHub(queue_messages=2, samples_per_s=1000)
        hub.publish_run("r1", "hils", ["time_s", "warning_mask"], 1000.0)
        health = RunHealth(["time_s", "warning_mask"])
        rows = np.array([[0.0, 0.0], [1e-3, 3.0]])  # warning_mask 3: the first two limits
        health.feed(rows)
        alarms = health.alarms([[0.5, "trip", "motor overspeed"], [0.1, "note", "x"]])
        assert [a["level"] for a in alarms] == ["warning", "warning", "trip"]
        hub.set_state({"run_id": "r1", "status": "running"}, health.health(), alarms)
        hub.set_alarm_latch({"active": 3, "latest": [LATCHED_ALARM]})
        slow = hub.connect()
        for _ in range(4):  # never read: reset to a resync
            hub.push_rows(rows)
            hub.tick()
        out = []
        while not slow.queue.empty():
            out.append(json.loads(slow.queue.get_nowait()))
        return out

    msgs = asyncio.run(go())
    assert msgs[0]["type"] == "resync" and msgs[0]["dropped"] >= 1
    for m in msgs:
        check(m)
    assert msgs[0]["alarm_latch"] == {"active": 3, "latest": [LATCHED_ALARM]}
    assert msgs[0]["alarms"][0] == {
        "level": "warning",
        "limit": LIMIT_NAMES[0],
        "text": f"{LIMIT_NAMES[0]} at warning level",
    }


def test_the_phases_literal_is_the_run_phases():
    phases = {v for k, v in vars(run_phase).items() if k.isupper() and isinstance(v, str)}
    assert set(get_args(run_phase.RunPhase)) == phases


def test_the_openapi_document_carries_every_live_model():
    models = {m.__name__ for m in _public_models()}
    assert {m.__name__ for m in (*schemas.SERVER_MESSAGES, *schemas.CLIENT_MESSAGES)} <= models
    served = create_app().openapi()["components"]["schemas"]
    written = json.loads((ROOT / "frontend" / "openapi.json").read_text())["components"]["schemas"]
    expected = schemas.openapi_components()
    assert models <= set(expected)
    for name in models:
        assert served[name] == expected[name], name
        assert written[name] == expected[name], f"{name}: run scripts/dump_openapi.py"
        if name != "LiveSubscribe":  # a server message: no field it does not declare
            assert expected[name]["additionalProperties"] is False, name
