"""The trip latch is the server's: every client sees it, only an operator's acknowledgement
clears it (named, timed, audited, an event of the run), and a HILS start is refused while it
holds, through REST as through the browser (hils.app.runs.trip_latch, routes/trips.py)."""

from __future__ import annotations

from sqlalchemy import select

from hils.app.core.tables import AuditLog, Run, RunEvent, utc_now

from .runs_support import FakeHilsSession, campaign_ids, use_fake_hils, wait_final, wait_live


def _start_hils(client, headers):
    ids = campaign_ids(client, headers)
    return client.post(f"/api/campaigns/{ids['demo-hils']}/runs", headers=headers)


def _seed_faulted(client, run_id="r-trip", status="faulted"):
    with client.app.state.session_factory() as db:
        db.add(
            Run(
                id=run_id,
                campaign_name="demo-hils",
                document={},
                mode="hils",
                status=status,
                cause="inverter fault",
                created_at=utc_now(),
                ended_at=utc_now(),
                run_dir="/nonexistent",
                first_trip={"cause": "inverter fault", "limit_name": "inverter_fault", "t_s": 5.6},
                statistics={
                    "bench_faults": {"inverter": {"code": 8, "name": "InjectedFault"}},
                },
            )
        )
        db.commit()
    client.app.state.run_manager.refresh_latch()


def test_a_tripped_run_latches_blocks_starts_and_only_an_operator_clears_it(
    client, login, monkeypatch
):
    use_fake_hils(monkeypatch)
    op, eng, viewer = (login(client, r) for r in ("operator", "engineer", "viewer"))
    assert client.get("/api/trips/latched", headers=viewer).json() is None
    _seed_faulted(client)
    latch = client.get("/api/trips/latched", headers=viewer).json()
    assert latch["run_id"] == "r-trip" and latch["first_trip"]["cause"] == "inverter fault"
    assert latch["bench_faults"]["inverter"]["name"] == "InjectedFault" and latch["count"] == 1

    r = _start_hils(client, op)
    assert r.status_code == 409, r.text
    assert "r-trip" in r.json()["detail"] and "acknowledge" in r.json()["detail"]
    assert not FakeHilsSession.instances  # nothing was started

    assert client.post("/api/runs/r-trip/acknowledge", json={}, headers=eng).status_code == 403
    r = client.post("/api/runs/r-trip/acknowledge", json={"note": "a\x00b"}, headers=op)
    assert r.status_code == 422
    r = client.post("/api/runs/r-trip/acknowledge", json={"note": "injection cleared"}, headers=op)
    assert r.status_code == 200, r.text
    ev = r.json()
    assert ev["kind"] == "acknowledge" and ev["user"] == "operator-user"
    assert "inverter fault" in ev["text"] and "injection cleared" in ev["text"]
    assert client.get("/api/trips/latched", headers=viewer).json() is None
    run = client.get("/api/runs/r-trip", headers=viewer).json()
    assert run["acknowledged_by"] == "operator-user" and run["acknowledged_at"]
    assert any(e["kind"] == "acknowledge" for e in run["events"])
    again = client.post("/api/runs/r-trip/acknowledge", json={}, headers=op)
    assert again.status_code == 409 and "acknowledged by operator-user" in again.text
    with client.app.state.session_factory() as db:
        actions = list(db.scalars(select(AuditLog.action)))
    assert "run.acknowledge" in actions

    r = _start_hils(client, op)
    assert r.status_code == 201, r.text
    client.post(f"/api/runs/{r.json()['id']}/stop", headers=op)
    wait_final(client, r.json()["id"], viewer)


def test_an_aborted_run_latches_too_and_a_stopped_one_does_not(client, login):
    op = login(client, "operator")
    _seed_faulted(client, "r-ab", status="aborted")
    assert client.get("/api/trips/latched", headers=op).json()["status"] == "aborted"
    client.post("/api/runs/r-ab/acknowledge", json={}, headers=op)
    _seed_faulted(client, "r-st", status="stopped")
    assert client.get("/api/trips/latched", headers=op).json() is None
    r = client.post("/api/runs/r-st/acknowledge", json={}, headers=op)
    assert r.status_code == 409 and "no trip to acknowledge" in r.text


def test_an_estop_names_who_pressed_it_and_latches(client, login, monkeypatch):
    use_fake_hils(monkeypatch)
    op, viewer = login(client, "operator"), login(client, "viewer")
    run_id = _start_hils(client, op).json()["id"]
    wait_live(client, run_id, viewer, 0.05)
    assert client.post("/api/estop", headers=op).json()["stopped"] == [run_id]
    assert FakeHilsSession.instances[0].estop_by == "operator-user"
    final = wait_final(client, run_id, viewer)
    assert final["status"] == "faulted"
    latch = client.get("/api/trips/latched", headers=viewer).json()
    assert latch is not None and latch["run_id"] == run_id


def test_the_latch_reaches_every_live_viewer(client, login):
    _seed_faulted(client)
    with client.websocket_connect("/api/live", headers=login(client, "viewer")) as ws:
        hello = ws.receive_json()
    assert hello["latch"]["run_id"] == "r-trip"


def test_bench_routes_without_a_running_bench(client, login):
    op = login(client, "operator")
    assert client.get("/api/bench/status", headers=op).json()["running"] is False
    r = client.post("/api/bench/faults", json={"inject": {"dyno_fault": True}}, headers=op)
    assert r.status_code == 409 and "no virtual bench" in r.text
    r = client.post("/api/bench/faults", json={"inject": {"delay_s": 5.0}}, headers=op)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "inject.delay_s"
    r = client.post("/api/bench/faults", json={}, headers=op)
    assert r.status_code == 422
    with client.app.state.session_factory() as db:
        assert db.scalar(select(RunEvent).where(RunEvent.kind == "fault")) is None


def test_a_hils_start_waits_for_a_running_host_check(client, login, monkeypatch):
    use_fake_hils(monkeypatch)
    op = login(client, "operator")

    class Busy:
        def busy(self):
            return True

    client.app.state.run_manager.host_check_service = Busy()
    r = _start_hils(client, op)
    assert r.status_code == 409 and "host check" in r.json()["detail"]
