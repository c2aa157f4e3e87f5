"""The bench queue (routes/queue.py, hils.app.runs.bench_queue): roles; queued simulation items
run one after another unattended, with their progress, runs and the morning summary; pause and
resume, cancel, move; a refusal (a latched trip) pauses with its reason; a server restart brings
a running queue back paused; a trip pauses the queue, or is recovered automatically (the latch
acknowledged as bench-queue) when the item says so.

Runs are real simulation runs (~3 s each); the trip path is the DB-level end of a run handed to
``BenchQueue.settle_run``, the function the run manager's end-of-run hook leads to (no HILS)."""

from __future__ import annotations

import time
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from hils.app.core.tables import AuditLog, QueueControl, QueueItem, Run, RunEvent, utc_now
from hils.app.main import create_app
from hils.app.runs.bench_queue import QUEUE_USER, RESTART_REASON

from .conftest import ROLES
from .runs_support import campaign_ids, use_fake_hils, wait_final, wait_live

ROUTES = [  # (method, OpenAPI path, url, body, minimum role)
    ("GET", "/api/queue", "/api/queue", None, "viewer"),
    ("GET", "/api/queue/summary", "/api/queue/summary", None, "viewer"),
    ("POST", "/api/queue/items", "/api/queue/items", {"campaign_id": 999999}, "operator"),
    ("DELETE", "/api/queue/items/{item_id}", "/api/queue/items/999999", None, "operator"),
    (
        "POST",
        "/api/queue/items/{item_id}/move",
        "/api/queue/items/999999/move",
        {"position": 1},
        "operator",
    ),
    ("POST", "/api/queue/pause", "/api/queue/pause", None, "operator"),
    ("POST", "/api/queue/start", "/api/queue/start", None, "operator"),
]
RANK = {r: i for i, r in enumerate(ROLES)}
RUN_S = 300.0  # a real simulation run: ~3 s on a quiet machine, a minute on a loaded one


@pytest.fixture
def fake_hils(monkeypatch):
    """HILS runs on the stand-in session of runs_support (no bench, no real-time worker)."""
    use_fake_hils(monkeypatch)


def _call(client, method, url, body=None, headers=None):
    return client.request(method, url, json=body, headers=headers or {})


def _actions(client) -> list[tuple[str | None, str]]:
    with client.app.state.session_factory() as db:
        return [(a.username, a.action) for a in db.scalars(select(AuditLog).order_by(AuditLog.id))]


def _wait_queue(client, headers, pred, timeout_s=60.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        q = client.get("/api/queue", headers=headers).json()
        if pred(q):
            return q
        time.sleep(0.1)
    raise TimeoutError(f"queue not as expected in {timeout_s} s: {q}")


def _add(client, headers, name="demo-simulation", **kw) -> dict[str, Any]:
    cid = campaign_ids(client, headers)[name]
    r = client.post("/api/queue/items", json={"campaign_id": cid, **kw}, headers=headers)
    assert r.status_code == 201, r.text
    return r.json()


def _seed_tripped(db, run_id: str) -> None:
    db.add(
        Run(
            id=run_id,
            campaign_name="demo-hils",
            document={},
            mode="hils",
            status="faulted",
            cause="inverter fault",
            created_at=utc_now(),
            ended_at=utc_now(),
            run_dir="/nonexistent",
            first_trip={"cause": "inverter fault", "t_s": 5.6},
        )
    )


def test_every_queue_route_with_every_role(client, login):
    paths = client.get("/openapi.json").json()["paths"]
    ours = {(m.upper(), p) for p, ops in paths.items() if p.startswith("/api/queue") for m in ops}
    assert ours == {(m, p) for m, p, *_ in ROUTES}
    for method, _, url, body, minimum in ROUTES:
        assert _call(client, method, url, body).status_code == 401, url
        for role in ROLES:
            r = _call(client, method, url, body, login(client, role))
            if RANK[role] < RANK[minimum]:
                assert r.status_code == 403, (role, url, r.text)
            else:
                assert r.status_code not in (401, 403) and r.status_code < 500, (role, url, r.text)


def test_two_simulation_items_run_one_after_another(client, login):
    op, viewer = login(client, "operator"), login(client, "viewer")
    first = _add(client, op)
    second = _add(client, op, mode="simulation")
    assert first["state"] == "queued" and first["mode"] == "simulation"
    assert second["position"] > first["position"] and second["queued_by"] == "operator-user"
    r = client.post("/api/queue/start", headers=op)
    assert r.status_code == 200 and r.json()["state"] == "running", r.text

    q = _wait_queue(client, viewer, lambda q: q["progress"]["item_id"] is not None, RUN_S)
    assert q["progress"]["text"] == "item 1 of 2, repetition 1 of 1"
    assert q["progress"]["item_id"] == first["id"] and q["progress"]["items_total"] == 2
    live = client.app.state.run_manager.hub.state["queue"]
    assert live.state == "running" and live.text.startswith("item ")

    seen = {q["progress"]["text"]}
    q = _wait_queue(
        client, viewer, lambda q: seen.add(q["progress"]["text"]) or q["state"] == "idle", 2 * RUN_S
    )
    assert "item 2 of 2, repetition 1 of 1" in seen
    assert q["reason"] == "queue finished"
    items = {i["id"]: i for i in q["items"]}
    assert [items[first["id"]]["state"], items[second["id"]]["state"]] == ["done", "done"]
    run_ids = [items[first["id"]]["run_ids"][0], items[second["id"]]["run_ids"][0]]
    assert all(len(items[i]["verdicts"]) == len(items[i]["run_ids"]) == 1 for i in items)
    assert q["progress"]["counts"] == {"queued": 0, "running": 0, "done": 2, "stopped": 0}
    assert client.app.state.run_manager.hub.state["queue"].state == "idle"

    runs = [client.get(f"/api/runs/{rid}", headers=viewer).json() for rid in run_ids]
    assert all(r["created_by"] == "operator-user" and r["mode"] == "simulation" for r in runs)
    assert all(r["campaign_version"] == 1 for r in runs)  # the version a queued run ran
    assert all(r["status"] in ("stopped", "completed") for r in runs), runs
    assert runs[1]["created_at"] >= runs[0]["ended_at"]  # one after another
    assert any(e["kind"] == "queue" and "repetition 1 of 1" in e["text"] for e in runs[0]["events"])

    s = client.get("/api/queue/summary", headers=viewer).json()
    assert [x["run_id"] for x in s["runs"]] == run_ids
    assert s["runs"][0]["campaign_name"] == "demo-simulation" and s["runs"][0]["repetition"] == 1
    assert sum(s["verdicts"].values()) == 2 and sum(s["statuses"].values()) == 2
    future = client.get("/api/queue/summary?since=2999-01-01T00:00:00Z", headers=viewer).json()
    assert future["runs"] == [] and future["verdicts"] == {}
    bad = client.get("/api/queue/summary?since=yesterday", headers=viewer)
    assert bad.status_code == 422 and bad.json()["detail"][0]["field"] == "since"
    acts = _actions(client)
    assert ("operator-user", "queue.add") in acts and ("operator-user", "queue.start") in acts
    assert (None, "queue.idle") in acts and ("operator-user", "run.start") in acts


def _stop_current(client, op, viewer) -> str:
    """Stop the queue's current (stand-in HILS) run as an operator would; returns its id."""
    q = _wait_queue(client, viewer, lambda q: q["progress"]["run_id"] is not None)
    run_id = q["progress"]["run_id"]
    wait_live(client, run_id, viewer, 0.05)
    assert client.post(f"/api/runs/{run_id}/stop", headers=op).status_code == 200
    wait_final(client, run_id, viewer)
    return run_id


def test_cancel_move_pause_and_resume(client, login, fake_hils):
    op, viewer = login(client, "operator"), login(client, "viewer")
    a, b, c = (_add(client, op, name="demo-hils") for _ in range(3))
    r = client.post(f"/api/queue/items/{c['id']}/move", json={"position": 1}, headers=op)
    assert r.status_code == 200, r.text
    q = client.get("/api/queue", headers=viewer).json()
    assert [i["id"] for i in q["items"]] == [c["id"], a["id"], b["id"]]
    assert client.delete(f"/api/queue/items/{a['id']}", headers=op).json()["state"] == "cancelled"
    again = client.delete(f"/api/queue/items/{a['id']}", headers=op)
    assert again.status_code == 409 and again.json()["detail"][0]["field"] == "item_id"
    missing = client.delete("/api/queue/items/424242", headers=op)
    assert missing.status_code == 404 and missing.json()["detail"][0]["field"] == "item_id"
    for body, field in (
        ({"campaign_id": 1, "repetitions": 0}, "repetitions"),
        ({"campaign_id": 1, "mode": "dyno"}, "mode"),
        ({"campaign_id": 424242}, "campaign_id"),
        ({"campaign_id": "1"}, "campaign_id"),
    ):
        r = client.post("/api/queue/items", json=body, headers=op)
        assert r.status_code in (404, 422) and r.json()["detail"][0]["field"] == field, r.text
    bad = client.post(f"/api/queue/items/{b['id']}/move", json={"position": 0}, headers=op)
    assert bad.status_code == 422 and bad.json()["detail"][0]["field"] == "position"

    assert client.post("/api/queue/start", headers=op).status_code == 200
    q = _wait_queue(client, viewer, lambda q: q["progress"]["item_id"] == c["id"])
    assert q["progress"]["text"] == "item 1 of 2, repetition 1 of 1"
    r = client.post("/api/queue/pause", headers=op)
    assert r.json()["state"] == "paused" and r.json()["reason"] == "paused by operator-user"
    first = _stop_current(client, op, viewer)  # the run goes on after a pause, to its end
    q = _wait_queue(client, viewer, lambda q: q["progress"]["counts"]["done"] == 1)
    time.sleep(1.5)  # paused: the next item does not start
    q = client.get("/api/queue", headers=viewer).json()
    assert q["state"] == "paused" and {i["id"]: i["state"] for i in q["items"]}[b["id"]] == "queued"
    assert client.app.state.run_manager.hub.state["queue"].reason == "paused by operator-user"
    assert client.post("/api/queue/start", headers=op).json()["state"] == "running"
    q = _wait_queue(client, viewer, lambda q: q["progress"]["item_id"] == b["id"])
    assert q["progress"]["text"] == "item 2 of 2, repetition 1 of 1"
    second = _stop_current(client, op, viewer)
    q = _wait_queue(client, viewer, lambda q: q["state"] == "idle")
    items = {i["id"]: i for i in q["items"]}
    # the pass began with the start: the item cancelled before it is not in it
    assert {k: i["state"] for k, i in items.items()} == {c["id"]: "done", b["id"]: "done"}
    assert items[c["id"]]["run_ids"] == [first] and items[b["id"]]["run_ids"] == [second]
    assert q["progress"]["items_total"] == 2
    nothing = client.post("/api/queue/start", headers=op)
    assert nothing.status_code == 409 and "nothing is queued" in nothing.text
    acts = [a for _, a in _actions(client)]
    assert {"queue.move", "queue.cancel", "queue.pause"} <= set(acts)


def test_a_refusal_pauses_the_queue_with_its_reason(client, login):
    op, viewer = login(client, "operator"), login(client, "viewer")
    with client.app.state.session_factory() as db:
        _seed_tripped(db, "r-latched")
        db.commit()
    client.app.state.run_manager.refresh_latch()
    item = _add(client, op)
    client.post("/api/queue/start", headers=op)
    q = _wait_queue(client, viewer, lambda q: q["state"] == "paused")
    assert q["reason"].startswith(f"item {item['id']} refused: run r-latched ended faulted")
    assert "acknowledge" in q["reason"]
    (it,) = q["items"]
    assert it["state"] == "queued" and it["run_ids"] == [] and it["note"].startswith("refused:")
    with client.app.state.session_factory() as db:
        assert db.scalars(select(Run.id)).all() == ["r-latched"]  # nothing was started


def test_a_restart_brings_a_running_queue_back_paused(app_settings, login):
    with TestClient(create_app(app_settings)) as client:
        op = login(client, "operator")
        item = _add(client, op, repetitions=2)
    # the server is down now (its queue task stopped): the rows as a stop in the middle of the
    # item's first run leaves them (written while the first server ran, its queue task could
    # settle the item before the "restart": CI saw it once)
    with client.app.state.session_factory() as db:
        db.add(
            Run(
                id="r-cut",
                campaign_name="demo-simulation",
                document={},
                mode="simulation",
                status="aborted",
                cause="the server stopped",
                created_at=utc_now(),
                ended_at=utc_now(),
                run_dir="/nonexistent",
            )
        )
        row = db.get(QueueItem, item["id"])
        row.state, row.run_ids, row.started_at = "running", ["r-cut"], utc_now()
        db.get(QueueControl, 1).state = "running"
        db.commit()
    with TestClient(create_app(app_settings)) as client:
        viewer = login(client, "viewer")
        time.sleep(1.0)  # the queue's task had its chances: it must not start anything
        q = client.get("/api/queue", headers=viewer).json()
        assert q["state"] == "paused" and q["reason"] == RESTART_REASON
        (it,) = [i for i in q["items"] if i["id"] == item["id"]]
        assert it["state"] == "queued" and it["run_ids"] == ["r-cut"] and it["verdicts"] == [None]
        assert "interrupted by a server restart (run r-cut)" in it["note"]
        assert (None, "queue.pause") in _actions(client)
        assert client.app.state.run_manager.hub.state["queue"].reason == RESTART_REASON
        with client.app.state.session_factory() as db:
            assert sorted(db.scalars(select(Run.id))) == ["r-cut"]


def _tripped_item(client, headers, continue_on_trip: bool, control_state: str) -> int:
    """A HILS item whose run r-trip just ended faulted (rows written as the run manager would)."""
    cid = campaign_ids(client, headers)["demo-hils"]
    queue = client.app.state.run_manager.queue
    with queue._lock, client.app.state.session_factory() as db:
        _seed_tripped(db, "r-trip")
        item = QueueItem(
            position=1,
            campaign_id=cid,
            campaign_name="demo-hils",
            mode="hils",
            repetitions=2,
            continue_on_trip=continue_on_trip,
            queued_by="operator-user",
            queued_at=utc_now(),
            state="running",
            run_ids=["r-trip"],
            verdicts=[],
            started_at=utc_now(),
            note="",
        )
        db.add(item)
        control = db.get(QueueControl, 1)
        control.state, control.pass_started_at = control_state, utc_now()
        db.commit()
        return item.id


def test_a_trip_pauses_the_queue_and_leaves_the_latch(client, login, fake_hils):
    op = login(client, "operator")
    item_id = _tripped_item(client, op, continue_on_trip=False, control_state="running")
    client.app.state.run_manager.queue.settle_run("r-trip")  # what the run-end hook leads to
    viewer = login(client, "viewer")
    q = _wait_queue(client, viewer, lambda q: q["state"] == "paused")
    assert q["reason"] == "trip: inverter fault"
    (it,) = [i for i in q["items"] if i["id"] == item_id]
    assert it["state"] == "stopped" and it["verdicts"] == [None]
    assert client.get("/api/trips/latched", headers=viewer).json()["run_id"] == "r-trip"
    with client.app.state.session_factory() as db:
        assert db.scalars(select(Run.id)).all() == ["r-trip"]


def test_a_trip_with_continue_on_trip_is_recovered_automatically(client, login, fake_hils):
    op = login(client, "operator")
    item_id = _tripped_item(client, op, continue_on_trip=True, control_state="paused")
    assert client.app.state.run_manager.queue.settle_run("r-trip")
    viewer = login(client, "viewer")
    assert client.get("/api/trips/latched", headers=viewer).json() is None
    run = client.get("/api/runs/r-trip", headers=viewer).json()
    assert run["acknowledged_by"] == QUEUE_USER
    assert run["acknowledge_note"] == "automatic recovery after inverter fault"
    assert any(e["kind"] == "acknowledge" and e["user"] == QUEUE_USER for e in run["events"])
    assert (QUEUE_USER, "run.acknowledge") in _actions(client)
    with client.app.state.session_factory() as db:
        item = db.get(QueueItem, item_id)
        assert item.state == "running" and item.verdicts == [None]  # repetition 2 comes next
        ack = db.scalars(select(RunEvent).where(RunEvent.kind == "acknowledge")).one()
        assert "inverter fault" in ack.text
    assert not client.app.state.run_manager.queue.settle_run("r-trip")  # settled once
