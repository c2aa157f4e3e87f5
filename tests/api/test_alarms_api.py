"""Alarms latch on the server until an operator acknowledges them (hils.app.runs.alarm_latch,
routes/alarms.py): a worker "warning" event raises one alarm per (run, limit), repeats count,
"warning_cleared" marks it cleared but it stays latched, an acknowledgement is named, timed,
audited and an event of the run, and every live viewer sees the same latched alarms."""

from __future__ import annotations

import time

from sqlalchemy import select

from hils.app.core.tables import Alarm, AuditLog, Run, RunEvent, User, utc_now
from hils.app.runs import alarm_latch

from .runs_support import FakeHilsSession, campaign_ids, use_fake_hils, wait_final, wait_live

WARN = "speed_error: 37.6 rad/s above warn 30 rad/s for 200 ms"
WARN2 = "speed_error: 41.2 rad/s above warn 30 rad/s for 200 ms"
CLEARED = "speed_error: back at or below 30 rad/s"
TORQUE = "shaft_torque: 5210 N m above warn 5000 N m for 50 ms"


def _seed_run(client, run_id="r-warn"):
    with client.app.state.session_factory() as db:
        db.add(
            Run(
                id=run_id,
                campaign_name="demo-hils",
                document={},
                mode="hils",
                status="running",
                cause="",
                created_at=utc_now(),
                run_dir="/nonexistent",
            )
        )
        db.commit()


def _alarms(client, headers, **params):
    r = client.get("/api/alarms", headers=headers, params=params)
    assert r.status_code == 200, r.text
    return r.json()


def test_the_manager_path_raises_counts_clears_and_keeps_alarms_latched(client, login):
    viewer = login(client, "viewer")
    _seed_run(client)
    manager = client.app.state.run_manager
    events = [
        [1.0, "state", "ARMED -> RUNNING"],
        [2.5, "warning", WARN],
        [2.6, "note", "not an alarm"],
    ]
    assert manager.record_alarms("r-warn", events) == 1
    (a,) = _alarms(client, viewer)
    assert a["limit_name"] == "speed_error" and a["count"] == 1 and a["t_s"] == 2.5
    assert a["level"] == "warning" and a["text"] == WARN and a["cleared_at"] is None
    assert a["acknowledged_at"] is None and a["run_id"] == "r-warn"

    # the flooding guard: a repeat while unacknowledged counts, no new row
    manager.record_alarms("r-warn", [[3.0, "warning_cleared", CLEARED], [4.0, "warning", WARN2]])
    (a,) = _alarms(client, viewer)
    assert a["count"] == 2 and a["text"] == WARN2 and a["t_s"] == 4.0
    assert a["cleared_at"] is None  # raised again: active again
    manager.record_alarms("r-warn", [[5.0, "warning_cleared", CLEARED], [5.1, "warning", TORQUE]])
    rows = _alarms(client, viewer)
    assert [r["limit_name"] for r in rows] == ["shaft_torque", "speed_error"]  # newest first
    speed = rows[1]
    assert speed["cleared_at"] is not None and speed["acknowledged_at"] is None  # still latched
    assert manager.record_alarms("r-warn", [[6.0, "state", "x"]]) == 0

    live = client.app.state.run_manager.hub.state["alarm_latch"]
    assert live.active == 2 and [x.limit_name for x in live.latest] == [
        "shaft_torque",
        "speed_error",
    ]
    assert live.latest[1].cleared is True and live.latest[1].count == 2
    with client.websocket_connect("/api/live", headers=viewer) as ws:
        hello = ws.receive_json()
    assert hello["alarm_latch"]["active"] == 2
    assert hello["alarm_latch"]["latest"][0] == {
        "id": rows[0]["id"],
        "run_id": "r-warn",
        "limit_name": "shaft_torque",
        "text": TORQUE,
        "t_s": 5.1,
        "count": 1,
        "cleared": False,
    }


def test_db_functions_one_unacknowledged_alarm_per_run_and_limit(client):
    _seed_run(client, "r-a")
    _seed_run(client, "r-b")
    with client.app.state.session_factory() as db:
        user = db.scalars(select(User)).first()
        assert user is not None
        a1 = alarm_latch.record_warning(db, "r-a", 1.0, WARN)
        assert alarm_latch.record_warning(db, "r-a", 2.0, WARN2).id == a1.id
        b1 = alarm_latch.record_warning(db, "r-b", 1.5, WARN)  # another run: its own alarm
        assert b1.id != a1.id
        db.commit()
        assert alarm_latch.record_cleared(db, "r-a", 3.0, CLEARED) is not None
        assert alarm_latch.record_cleared(db, "r-a", 3.1, "shaft_torque: back") is None
        db.commit()
        assert [a.id for a in alarm_latch.active(db, "r-a")] == [a1.id]
        assert alarm_latch.summary(db)["active"] == 2
        alarm_latch.acknowledge(db, a1, user, "")
        # acknowledged: the next raise of the limit is a new alarm
        a2 = alarm_latch.record_warning(db, "r-a", 9.0, WARN)
        db.commit()
        assert a2.id != a1.id and a2.count == 1
        assert {a.id for a in alarm_latch.listing(db, "all", "r-a")} == {a1.id, a2.id}
        assert alarm_latch.limit_of("no colon here") == "no colon here"
        assert alarm_latch.limit_of(": x") == "unknown"


def test_an_operator_acknowledges_audited_and_once(client, login):
    op, eng, viewer, admin = (login(client, r) for r in ("operator", "engineer", "viewer", "admin"))
    _seed_run(client)
    client.app.state.run_manager.record_alarms("r-warn", [[2.5, "warning", WARN]])
    (a,) = _alarms(client, viewer)
    url = f"/api/alarms/{a['id']}/acknowledge"
    assert client.post(url, json={}).status_code == 401
    for h in (viewer, eng):
        r = client.post(url, json={}, headers=h)
        assert r.status_code == 403 and "operator" in r.json()["detail"]
    assert client.post(url, json={"note": "a\x00b"}, headers=op).status_code == 422
    assert client.post(url, json={"bogus": 1}, headers=op).status_code == 422
    assert client.post("/api/alarms/99999/acknowledge", json={}, headers=op).status_code == 404

    r = client.post(url, json={"note": "encoder cable reseated"}, headers=op)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["acknowledged_by"] == "operator-user" and body["acknowledged_at"]
    assert body["note"] == "encoder cable reseated"
    again = client.post(url, json={}, headers=op)
    assert again.status_code == 409 and "acknowledged by operator-user" in again.text

    assert _alarms(client, viewer) == []
    (done,) = _alarms(client, viewer, state="all")
    assert done["id"] == a["id"] and done["acknowledged_by"] == "operator-user"
    assert client.app.state.run_manager.hub.state["alarm_latch"].active == 0

    audit = client.get("/api/audit", params={"action": "alarm.acknowledge"}, headers=admin).json()
    assert len(audit) == 1 and audit[0]["target"] == f"alarm:{a['id']}"
    assert audit[0]["username"] == "operator-user"
    assert audit[0]["detail"]["limit_name"] == "speed_error"
    assert audit[0]["detail"]["note"] == "encoder cable reseated"
    run = client.get("/api/runs/r-warn", headers=viewer).json()
    (ev,) = [e for e in run["events"] if e["kind"] == "alarm_acknowledge"]
    assert ev["user"] == "operator-user" and WARN in ev["text"] and "reseated" in ev["text"]


def test_acknowledge_all_and_of_one_run(client, login):
    op, viewer, admin = (login(client, r) for r in ("operator", "viewer", "admin"))
    manager = client.app.state.run_manager
    for run_id in ("r-a", "r-b"):
        _seed_run(client, run_id)
        manager.record_alarms(run_id, [[1.0, "warning", WARN], [1.1, "warning", TORQUE]])
    assert len(_alarms(client, viewer)) == 4
    assert len(_alarms(client, viewer, run_id="r-a")) == 2
    assert client.get("/api/alarms", params={"state": "x"}, headers=viewer).status_code == 422
    assert client.post("/api/alarms/acknowledge", json={}).status_code == 401
    r = client.post("/api/alarms/acknowledge", json={}, headers=viewer)
    assert r.status_code == 403

    r = client.post("/api/alarms/acknowledge", json={"run_id": "r-a", "note": "ok"}, headers=op)
    assert r.status_code == 200, r.text
    assert {a["run_id"] for a in r.json()["acknowledged"]} == {"r-a"}
    assert len(r.json()["acknowledged"]) == 2
    assert {a["run_id"] for a in _alarms(client, viewer)} == {"r-b"}
    r = client.post("/api/alarms/acknowledge", json={}, headers=op)
    assert len(r.json()["acknowledged"]) == 2 and _alarms(client, viewer) == []
    r = client.post("/api/alarms/acknowledge", json={}, headers=op)  # nothing left
    assert r.status_code == 200 and r.json()["acknowledged"] == []
    assert manager.hub.state["alarm_latch"].active == 0

    audit = client.get("/api/audit", params={"action": "alarm.acknowledge_all"}, headers=admin)
    entries = audit.json()
    assert [e["target"] for e in entries] == ["alarms", "run:r-a"]  # newest first
    with client.app.state.session_factory() as db:
        texts = list(db.scalars(select(RunEvent.text).where(RunEvent.kind == "alarm_acknowledge")))
    assert len(texts) == 2 and all("2 alarms acknowledged by operator-user" in t for t in texts)


def test_alarms_and_the_trip_latch_are_independent(client, login):
    op = login(client, "operator")
    _seed_run(client)
    client.app.state.run_manager.record_alarms("r-warn", [[2.5, "warning", WARN]])
    with client.app.state.session_factory() as db:
        run = db.get(Run, "r-warn")
        assert run is not None
        run.status, run.ended_at = "faulted", utc_now()
        db.commit()
    client.app.state.run_manager.refresh_latch()
    r = client.post("/api/runs/r-warn/acknowledge", json={}, headers=op)
    assert r.status_code == 200, r.text  # the trip is acknowledged, the alarm stays latched
    assert len(_alarms(client, op)) == 1


def test_a_live_hils_run_turns_its_warning_events_into_alarms(client, login, monkeypatch):
    use_fake_hils(monkeypatch)
    op, viewer = login(client, "operator"), login(client, "viewer")
    cid = campaign_ids(client, op)["demo-hils"]
    run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
    wait_live(client, run_id, viewer, 0.05)
    session = FakeHilsSession.instances[0]
    session.record["events"].extend([[0.1, "warning", WARN], [0.2, "warning", WARN2]])
    deadline = time.monotonic() + 10.0
    while not _alarms(client, viewer) and time.monotonic() < deadline:
        time.sleep(0.05)
    (a,) = _alarms(client, viewer)
    assert a["run_id"] == run_id and a["count"] == 2
    client.post(f"/api/runs/{run_id}/stop", headers=op)
    wait_final(client, run_id, viewer)
    (a,) = _alarms(client, viewer)  # the end of the run leaves it latched
    assert a["acknowledged_at"] is None
    with client.app.state.session_factory() as db:
        assert db.scalar(select(Alarm.count).where(Alarm.run_id == run_id)) == 2
        assert "run.end" in list(db.scalars(select(AuditLog.action)))
