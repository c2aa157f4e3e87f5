"""Run routes: start, list, read, stop, e-stop, notes; roles allowed and refused; audit.

HILS runs here use the stand-in session of ``runs_support`` (no real-time worker, no bench);
simulation runs are real (a spawned simulation process, ~3 s). ``test_runs_e2e.py`` runs the
real HILS loop.
"""

from __future__ import annotations

from datetime import datetime

import pytest
from sqlalchemy import select

from hils.app.core.tables import AuditLog, Run, RunEvent, utc_now

from .runs_support import FakeHilsSession, campaign_ids, use_fake_hils, wait_final, wait_live


@pytest.fixture
def fake_hils(monkeypatch):
    use_fake_hils(monkeypatch)


def _actions(client) -> list[str]:
    with client.app.state.session_factory() as db:
        return list(db.scalars(select(AuditLog.action).order_by(AuditLog.id)))


def _start(client, headers, name):
    ids = campaign_ids(client, headers)
    return client.post(f"/api/campaigns/{ids[name]}/runs", headers=headers)


def test_every_run_route_needs_login(client):
    for method, path in [
        ("post", "/api/campaigns/1/runs"),
        ("get", "/api/runs"),
        ("get", "/api/runs/x"),
        ("post", "/api/runs/x/stop"),
        ("post", "/api/estop"),
        ("post", "/api/runs/x/notes"),
        ("get", "/api/runs/x/signals"),
        ("get", "/api/runs/x/trace"),
        ("get", "/api/runs/x/export"),
        ("get", "/api/runs/compare?ids=a,b"),
        ("get", "/metrics"),
    ]:
        r = getattr(client, method)(path)
        assert r.status_code == 401, (method, path, r.status_code)


def test_simulation_run_by_an_engineer(client, login):
    eng = login(client, "engineer")
    viewer = login(client, "viewer")
    assert _start(client, viewer, "demo-simulation").status_code == 403
    r = _start(client, eng, "demo-simulation")
    assert r.status_code == 201, r.text
    run = r.json()
    assert run["status"] in ("created", "starting", "running") and run["mode"] == "simulation"
    assert run["created_by"] == "engineer-user" and run["campaign_name"] == "demo-simulation"
    rec = wait_final(client, run["id"], viewer)
    assert rec["status"] == "completed", rec["cause"]
    assert rec["statistics"]["rows"] > 10_000 and rec["ended_at"] and rec["started_at"]
    assert rec["document"]["campaign"]["name"] == "demo-simulation"  # frozen at start
    listed = client.get("/api/runs", headers=viewer).json()
    assert [x["id"] for x in listed] == [run["id"]]
    assert client.get("/api/runs?status=completed&mode=simulation", headers=viewer).json()
    assert client.get("/api/runs?mode=hils", headers=viewer).json() == []
    cid = run["campaign_id"]
    assert len(client.get(f"/api/runs?campaign_id={cid}", headers=viewer).json()) == 1
    assert client.get("/api/runs?since=2999-01-01T00:00:00Z", headers=viewer).json() == []
    assert len(client.get("/api/runs?until=2999-01-01T00:00:00Z", headers=viewer).json()) == 1
    r = client.get("/api/runs?since=2020-01-01T00:00:00", headers=viewer)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "since"
    r = client.get("/api/runs?status=nope", headers=viewer)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "status"
    assert client.post(f"/api/runs/{run['id']}/stop", headers=eng).status_code == 409
    acts = _actions(client)
    assert "run.start" in acts and "run.end" in acts


def test_hils_run_needs_an_operator_and_one_at_a_time(client, login, fake_hils):
    eng, op, viewer = (login(client, r) for r in ("engineer", "operator", "viewer"))
    r = _start(client, eng, "demo-hils")
    assert r.status_code == 403 and "operator" in r.json()["detail"]
    r = _start(client, op, "demo-hils")
    assert r.status_code == 201, r.text
    run_id = r.json()["id"]
    second = _start(client, op, "demo-hils")
    assert second.status_code == 409 and run_id in second.json()["detail"]
    live = wait_live(client, run_id, viewer)["live"]
    assert live["run_state_name"] == "running" and live["rows_recorded"] > 0
    assert client.get("/api/runs", headers=viewer).json()[0]["live"]["status"] == "running"
    # notes: engineer and operator, at the live time; viewers may not
    r = client.post(f"/api/runs/{run_id}/notes", json={"text": "boom up"}, headers=eng)
    assert r.status_code == 201, r.text
    assert (
        r.json()["kind"] == "note" and r.json()["t_s"] > 0 and r.json()["user"] == "engineer-user"
    )
    r = client.post(f"/api/runs/{run_id}/notes", json={"text": "at 1 s", "t_s": 1.0}, headers=op)
    assert r.status_code == 201 and r.json()["t_s"] == 1.0
    assert (
        client.post(f"/api/runs/{run_id}/notes", json={"text": "x"}, headers=viewer).status_code
        == 403
    )
    r = client.post(f"/api/runs/{run_id}/notes", json={"text": ""}, headers=eng)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "text"
    # stop: not an engineer's for a HILS run
    assert client.post(f"/api/runs/{run_id}/stop", headers=eng).status_code == 403
    r = client.post(f"/api/runs/{run_id}/stop", headers=op)
    assert r.status_code == 200 and r.json()["status"] == "stopping"
    rec = wait_final(client, run_id, viewer)
    assert rec["status"] == "stopped" and rec["cause"] == "operator stop"
    kinds = [e["kind"] for e in rec["events"]]
    assert kinds.count("note") == 2 and "state" in kinds  # worker events copied at the end
    assert FakeHilsSession.instances[0].commands == ["stop"]
    assert _start(client, op, "demo-hils").status_code == 201  # the bench is free again
    client.post("/api/estop", headers=op)
    acts = _actions(client)
    assert {"run.start", "run.note", "run.stop", "run.end", "run.estop"} <= set(acts)


def test_estop(client, login, fake_hils):
    op, eng, admin = (login(client, r) for r in ("operator", "engineer", "admin"))
    assert client.post("/api/estop", headers=eng).status_code == 403
    r = client.post("/api/estop", headers=op)
    assert r.status_code == 200 and r.json()["stopped"] == []
    assert "nothing" in r.json()["message"]
    run_id = _start(client, op, "demo-hils").json()["id"]
    wait_live(client, run_id, op, 0.05)
    r = client.post("/api/estop", headers=admin)
    assert r.status_code == 200 and r.json()["stopped"] == [run_id]
    rec = wait_final(client, run_id, op)
    assert rec["status"] == "faulted" and rec["first_trip"]["cause"] == "e-stop"
    assert "estop" in FakeHilsSession.instances[0].commands
    with client.app.state.session_factory() as db:
        entries = list(db.scalars(select(AuditLog).where(AuditLog.action == "run.estop")))
        assert [e.username for e in entries] == ["operator-user", "admin"]
        assert entries[1].detail == {"runs": [run_id]}


def test_bad_requests_name_the_field(client, login):
    eng = login(client, "engineer")
    assert client.post("/api/campaigns/9999/runs", headers=eng).status_code == 404
    r = client.post("/api/campaigns/0/runs", headers=eng)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "campaign_id"
    assert client.get("/api/runs/nope", headers=eng).status_code == 404
    r = client.get("/api/runs/..%2F..%2Fetc", headers=eng)
    assert r.status_code in (404, 422)
    r = client.get("/api/runs?limit=0", headers=eng)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "limit"
    r = client.get("/api/runs?since=2020-01-01T00:00:00", headers=eng)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "since"
    # beyond what UTC holds: a 422 naming the field, not a 500 from the database layer
    r = client.get("/api/runs", params={"until": "9999-12-31T23:59:59-05:00"}, headers=eng)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "until"
    assert client.post("/api/runs/nope/stop", headers=eng).status_code == 404
    assert client.post("/api/runs/nope/notes", json={"text": "x"}, headers=eng).status_code == 404


def test_a_campaign_that_no_longer_checks_is_422_naming_the_field(client, login):
    eng = login(client, "engineer")
    cid = campaign_ids(client, eng)["demo-simulation"]
    from hils.app.core.tables import Campaign

    with client.app.state.session_factory() as db:  # e.g. a machine file edited since
        row = db.get(Campaign, cid)
        row.document = {**row.document, "solver": {"dt_s": 5.0, "scheme": "monolithic"}}
        db.commit()
    r = client.post(f"/api/campaigns/{cid}/runs", headers=eng)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "solver.dt_s"
    assert client.get("/api/runs", headers=eng).json() == []  # no row for a run never started


def test_notes_on_a_finished_run_go_at_its_end_unless_given(client, login, fake_hils):
    op = login(client, "operator")
    run_id = _start(client, op, "demo-hils").json()["id"]
    wait_live(client, run_id, op, 0.05)
    client.post(f"/api/runs/{run_id}/stop", headers=op)
    run = wait_final(client, run_id, op)
    end_s = run["statistics"]["plant_time_s"]
    assert end_s > 0.05 and run["simulated_time_s"] == end_s
    r = client.post(f"/api/runs/{run_id}/notes", json={"text": "review"}, headers=op)
    assert r.status_code == 201 and r.json()["t_s"] == end_s
    r = client.post(f"/api/runs/{run_id}/notes", json={"text": "at", "t_s": 0.01}, headers=op)
    assert r.status_code == 201 and r.json()["t_s"] == 0.01  # the cursor's time, when given
    with client.app.state.session_factory() as db:
        notes = list(db.scalars(select(RunEvent).where(RunEvent.kind == "note")))
        assert [(n.text, n.t_s) for n in notes] == [("review", end_s), ("at", 0.01)]


def test_a_note_before_the_first_sample_is_at_t_0(client, login):
    """A run still starting (no telemetry row yet) has no current time: the note goes at t = 0,
    the run's start, and says so by its time (never null)."""
    eng = login(client, "engineer")
    with client.app.state.session_factory() as db:
        db.add(
            Run(
                id="r-starting",
                campaign_name="seeded",
                document={},
                mode="simulation",
                status="starting",
                cause="",
                created_at=utc_now(),
                run_dir=str(client.app.state.settings.runs_dir / "r-starting"),
            )
        )
        db.commit()
    r = client.post("/api/runs/r-starting/notes", json={"text": "waiting"}, headers=eng)
    assert r.status_code == 201 and r.json()["t_s"] == 0.0
    row = client.get("/api/runs/r-starting", headers=eng).json()
    assert row["simulated_time_s"] is None and row["wall_time_s"] is None  # not started


def test_simulated_and_wall_time_of_a_hils_run(client, login, fake_hils):
    """The list shows both times: the plant time reached and the wall time start to end."""
    op = login(client, "operator")
    run_id = _start(client, op, "demo-hils").json()["id"]
    body = wait_live(client, run_id, op, 0.1)
    assert body["simulated_time_s"] == body["live"]["time_s"] and body["wall_time_s"] > 0
    client.post(f"/api/runs/{run_id}/stop", headers=op)
    wait_final(client, run_id, op)
    listed = client.get("/api/runs", headers=op).json()[0]
    assert listed["id"] == run_id
    started = datetime.fromisoformat(listed["started_at"])
    ended = datetime.fromisoformat(listed["ended_at"])
    assert abs(listed["wall_time_s"] - (ended - started).total_seconds()) < 1e-6
    assert listed["simulated_time_s"] == listed["statistics"]["plant_time_s"]


def test_a_viewers_refused_stop_names_the_role_the_runs_mode_needs(client, login, fake_hils):
    op, eng, viewer = (login(client, r) for r in ("operator", "engineer", "viewer"))
    run_id = _start(client, op, "demo-hils").json()["id"]
    wait_live(client, run_id, op, 0.05)
    for who, role in ((viewer, "viewer"), (eng, "engineer")):
        r = client.post(f"/api/runs/{run_id}/stop", headers=who)
        assert r.status_code == 403
        assert r.json()["detail"] == (
            f"stopping a HILS run needs role operator or above (you are {role})"
        )
    client.post(f"/api/runs/{run_id}/stop", headers=op)
    wait_final(client, run_id, op)
    r = _start(client, viewer, "demo-simulation")
    assert r.status_code == 403
    assert r.json()["detail"] == (
        "starting a simulation run needs role engineer or above (you are viewer)"
    )


def test_server_shutdown_stops_an_active_hils_run(app_settings, login, fake_hils):
    from fastapi.testclient import TestClient

    from hils.app.core.tables import Run
    from hils.app.main import create_app

    with TestClient(create_app(app_settings)) as client:
        op = login(client, "operator")
        run_id = _start(client, op, "demo-hils").json()["id"]
        wait_live(client, run_id, op, 0.05)
        factory = client.app.state.session_factory
    assert FakeHilsSession.instances[0].commands == ["stop"]  # controlled stop, no e-stop needed
    with factory() as db:
        row = db.get(Run, run_id)
        assert row.status == "stopped" and row.ended_at is not None


def test_one_virtual_bench_started_on_demand_and_restarted_if_it_died(client, monkeypatch):
    import hils.bench.bench_process as bp
    from hils.realtime.campaign import load_campaign

    started = []

    class FakeBench:
        def __init__(self, bench, machine, log_path=None):
            self.code = None
            self.args = (bench, machine)

        def start(self):
            self.code = None
            started.append(self)
            return {"host": "127.0.0.1", "can_port": 5000 + len(started)}

        def alive(self):
            return self.code is None

        def stop(self):
            self.code = 0

    monkeypatch.setattr(bp, "VirtualBenchProcess", FakeBench)
    bench = client.app.state.run_manager.bench
    c = load_campaign(app_models(client) / "campaigns" / "demo-hils.toml")
    assert bench.ensure(c) == {"host": "127.0.0.1", "can_port": 5001}
    assert bench.ensure(c)["can_port"] == 5001 and len(started) == 1  # kept
    started[0].code = -9  # it died
    assert bench.ensure(c)["can_port"] == 5002
    assert started[0].args == ("virtual-bench", "excavator-20t")
    bench.stop()
    assert started[1].code == 0 and bench.proc is None and not bench.running()


def app_models(client):
    return client.app.state.settings.models_dir


def test_a_simulation_run_reports_its_progress(client, login):
    """A simulation streams no rows: its process reports the plant time it has computed, and the
    run's status says how far it is (the console's info line and the run page show it)."""
    import time

    eng = login(client, "engineer")
    demo = next(
        c
        for c in client.get("/api/campaigns", headers=eng).json()
        if c["name"] == "demo-simulation"
    )
    doc = demo["document"]
    doc["campaign"] = {**doc["campaign"], "name": "sim-progress", "repetitions": 20}  # 320 s
    cid = client.post("/api/campaigns", json=doc, headers=eng).json()["id"]
    run = client.post(f"/api/campaigns/{cid}/runs", headers=eng).json()
    seen: list[tuple[float, float]] = []  # (progress, simulated_time_s) while it runs
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        r = client.get(f"/api/runs/{run['id']}", headers=eng).json()
        if r["status"] not in ("created", "starting", "running"):
            break
        live = r.get("live") or {}
        if live.get("progress") is not None:
            assert live["duration_s"] == pytest.approx(320.0)
            seen.append((live["progress"], r["simulated_time_s"]))
        time.sleep(0.1)
    assert r["status"] == "completed", r["cause"]
    assert seen, "no progress while the simulation ran"
    fractions = [p for p, _ in seen]
    assert fractions == sorted(fractions) and fractions[0] > 0.0 and fractions[-1] <= 1.0
    assert len({p for p in fractions if p < 1.0}) >= 2, "seen moving before the end"
    assert all(t == pytest.approx(p * 320.0) for p, t in seen)
    assert r["simulated_time_s"] == pytest.approx(320.0)
