"""A test campaign run in the console is judged when it ends: its verdict and assessments in
the database (``runs.verdict``, ``run_assessments``), its reports over REST (JSON, HTML with
its own CSP, JUnit XML), its steps on the run, and the campaign's history for trend plots.

The campaign is the demo test (models/campaigns/demo-test.toml) shortened to a 0.5 s hold and
a 1.5 s speed profile in simulation mode, with three assessments of which one fails on purpose;
the run is real (a spawned simulation process, a few seconds). Rows are read back after a
restart of the app (a new app on the same database).
"""

from __future__ import annotations

import copy
import json
import time
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from hils.app.core.settings import Settings
from hils.app.core.tables import AuditLog, Run, RunAssessment, utc_now
from hils.app.main import create_app
from hils.app.routes.run_reports import REPORT_CSP
from hils.app.runs import campaign_store
from hils.app.runs.active_run import ActiveRun
from hils.app.runs.run_judging import judge_finished_run, references
from hils.app.schemas.live import LiveRunState
from hils.app.schemas.runs import RunLive
from hils.realtime.campaign import check_campaign, parse_campaign

from .runs_support import use_fake_hils, wait_final, wait_live

DEMO_TEST = Path(__file__).resolve().parents[2] / "models" / "campaigns" / "demo-test.toml"
ASSESSMENTS = [
    {
        "id": "REQ-SW-02",
        "title": "the speed profile's peak speed",
        "step": "swing",
        "kind": "statistic",
        "signal": "motor_speed_rad_per_s",
        "statistic": "max",
        "min": 50.0,
        "max": 70.0,
    },
    {
        "id": "REQ-NT-01",
        "title": "no trip",
        "step": "swing",
        "kind": "event",
        "expect": "no_trip",
    },
    {
        "id": "REQ-FAIL-01",
        "title": "the hold reaches 1000 rad/s (fails on purpose)",
        "step": "hold",
        "kind": "statistic",
        "signal": "motor_speed_rad_per_s",
        "statistic": "max_abs",
        "min": 1000.0,
    },
]


def short_test_document() -> dict:
    """The demo test, shortened (2 s of plant time) and in simulation mode."""
    doc = copy.deepcopy(tomllib.loads(DEMO_TEST.read_text()))
    doc["campaign"].update(name="short-test", mode="simulation")
    doc["steps"] = [
        {"name": "hold", "kind": "hold", "duration_s": 0.5, "speed_rad_per_s": 0.0},
        {
            "name": "swing",
            "kind": "speed_profile",
            "points": [[0.0, 0.0], [0.7, 60.0], [1.5, 60.0]],
        },
    ]
    doc["assessments"] = copy.deepcopy(ASSESSMENTS)
    doc.pop("sequence", None)
    return doc


def _add_campaign(client: TestClient, doc: dict) -> int:
    """The test campaign's row (the REST campaign body does not take steps yet)."""
    settings = client.app.state.settings
    c = parse_campaign(doc)
    check_campaign(c, settings.models_dir)
    with client.app.state.session_factory() as db:
        row = campaign_store.add(db, c, created_by=None)
        db.commit()
        return row.id


def _add_run_row(client: TestClient, run_id: str, document: dict) -> None:
    with client.app.state.session_factory() as db:
        d = Path(client.app.state.settings.runs_dir) / run_id
        db.add(
            Run(
                id=run_id,
                campaign_name="seeded",
                document=document,
                mode="simulation",
                status="completed",
                cause="end of cycle",
                created_at=utc_now(),
                run_dir=str(d),
            )
        )
        db.commit()


def _check_reports(client: TestClient, run_id: str, viewer: dict) -> None:
    run = client.get(f"/api/runs/{run_id}", headers=viewer).json()
    run_dir = Path(client.app.state.settings.runs_dir) / run_id
    r = client.get(f"/api/runs/{run_id}/report", headers=viewer)
    assert r.status_code == 200, r.text
    assert r.json() == json.loads((run_dir / "test-result.json").read_text())
    assert r.json()["verdict"] == "fail" and r.json()["run"]["id"] == run_id
    assert r.json()["summary"] == run["assessments_summary"]

    r = client.get(f"/api/runs/{run_id}/report.html", headers=viewer)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert r.headers["content-security-policy"] == REPORT_CSP
    assert r.headers["content-disposition"] == f'inline; filename="{run_id}-report.html"'
    assert 'data-testid="verdict"' in r.text and ">FAIL<" in r.text and "<script" not in r.text
    r = client.get(f"/api/runs/{run_id}/report.html?download=1", headers=viewer)
    assert r.headers["content-disposition"] == f'attachment; filename="{run_id}-report.html"'

    r = client.get(f"/api/runs/{run_id}/report.xml", headers=viewer)
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/xml")
    assert r.headers["content-disposition"] == f'attachment; filename="{run_id}-report.xml"'
    cases = ET.fromstring(r.content).findall(".//testcase")
    assert len(cases) == len(ASSESSMENTS)
    assert sum(c.find("failure") is not None for c in cases) == 1


def _check_history(client: TestClient, cid: int, run_id: str, viewer: dict) -> None:
    r = client.get(f"/api/campaigns/{cid}/history", headers=viewer)
    assert r.status_code == 200, r.text
    h = r.json()
    assert h["campaign_id"] == cid and [x["run_id"] for x in h["runs"]] == [run_id]
    run = h["runs"][0]
    assert run["verdict"] == "fail" and run["mode"] == "simulation"
    assert run["campaign_version"] == 1  # the version the run ran
    by_id = {a["id"]: a for a in run["assessments"]}
    assert list(by_id) == [a["id"] for a in ASSESSMENTS]
    peak = by_id["REQ-SW-02"]
    assert peak["result"] == "pass" and 50.0 <= peak["measured"] <= 70.0
    assert (peak["bound_min"], peak["bound_max"], peak["unit"]) == (50.0, 70.0, "rad/s")
    failed = by_id["REQ-FAIL-01"]
    assert failed["result"] == "fail" and failed["measured"] < 1000.0
    assert failed["bound_min"] == 1000.0 and failed["bound_max"] is None
    assert [a["id"] for a in h["assessments"]] == list(by_id)
    assert h["assessments"][0]["bound_max"] == 70.0
    assert client.get(f"/api/campaigns/{cid}/history?limit=0", headers=viewer).status_code == 422
    assert client.get("/api/campaigns/99999/history", headers=viewer).status_code == 404


def test_a_test_run_is_judged_and_its_reports_served(app_settings: Settings, login):
    with TestClient(create_app(app_settings)) as client:
        eng, viewer = login(client, "engineer"), login(client, "viewer")
        cid = _add_campaign(client, short_test_document())
        r = client.post(f"/api/campaigns/{cid}/runs", headers=eng)
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        assert r.json()["verdict"] is None
        rec = wait_final(client, run_id, viewer, timeout_s=60)
        assert rec["status"] == "completed", rec["cause"]
        assert rec["verdict"] == "fail" and rec["verdict_message"] is None
        assert rec["assessments_summary"] == {
            "total": 3,
            "passed": 2,
            "failed": 1,
            "errors": 0,
            "warnings": 0,
        }
        steps = rec["steps"]
        assert [(s["name"], s["kind"], s["status"]) for s in steps] == [
            ("hold", "hold", "completed"),
            ("swing", "speed_profile", "completed"),
        ]
        assert (steps[0]["nominal_start_s"], steps[0]["nominal_s"]) == (0.0, 0.5)
        assert steps[1]["nominal_s"] == pytest.approx(1.5)
        assert steps[1]["start_s"] == pytest.approx(0.5, abs=0.01)
        listed = client.get("/api/runs", headers=viewer).json()
        assert [x["verdict"] for x in listed if x["id"] == run_id] == ["fail"]

        _check_reports(client, run_id, viewer)
        _check_history(client, cid, run_id, viewer)
        for path in ("report", "report.html", "report.xml"):
            assert client.get(f"/api/runs/{run_id}/{path}").status_code == 401
            r = client.get(f"/api/runs/nope/{path}", headers=viewer)
            assert r.status_code == 404 and r.json()["detail"] == "no run nope"
        assert client.get(f"/api/campaigns/{cid}/history").status_code == 401
        with client.app.state.session_factory() as db:
            actions = list(
                db.scalars(select(AuditLog.action).where(AuditLog.target == f"run:{run_id}"))
            )
        assert "run.judge" in actions

    # a restart: the verdict and the assessments come back from the database
    with TestClient(create_app(app_settings)) as client:
        viewer = login(client, "viewer")
        with client.app.state.session_factory() as db:
            rows = db.scalars(
                select(RunAssessment)
                .where(RunAssessment.run_id == run_id)
                .order_by(RunAssessment.position)
            ).all()
            assert [(a.assessment_id, a.result) for a in rows] == [
                ("REQ-SW-02", "pass"),
                ("REQ-NT-01", "pass"),
                ("REQ-FAIL-01", "fail"),
            ]
            assert db.get(Run, run_id).verdict == "fail"
        assert client.get(f"/api/runs/{run_id}", headers=viewer).json()["verdict"] == "fail"
        _check_history(client, cid, run_id, viewer)


def test_a_run_without_a_report_is_404(client, login):
    viewer = login(client, "viewer")
    _add_run_row(client, "plain-run", {"campaign": {"name": "seeded"}})
    _add_run_row(client, "test-run", short_test_document())
    r = client.get("/api/runs/plain-run/report", headers=viewer)
    assert r.status_code == 404 and "not a test" in r.json()["detail"]
    for path in ("report.html", "report.xml"):
        r = client.get(f"/api/runs/test-run/{path}", headers=viewer)
        assert r.status_code == 404 and "not judged yet" in r.json()["detail"], r.text
    body = client.get("/api/runs/plain-run", headers=viewer).json()
    assert body["verdict"] is None and body["steps"] == [] and body["assessments_summary"] is None


def test_judging_a_run_that_left_nothing_is_an_error(tmp_path):
    c = parse_campaign(short_test_document())
    j = judge_finished_run(c, tmp_path / "no-such-run", None, lambda _rid: None)
    assert j.verdict == "error" and j.result is None
    assert j.message.startswith("judging failed: ")


def test_the_references_of_a_console_run(tmp_path):
    """A simulation run is its own "simulation" reference; a run id is that run's directory
    when it has a record, left out when the run is unknown."""
    doc = short_test_document()
    for ref in ("simulation", "stored-run", "unknown-run"):
        doc["assessments"].append(
            {
                "id": f"REQ-AG-{ref}",
                "title": f"agrees with {ref}",
                "step": "swing",
                "kind": "reference",
                "signal": "motor_speed_rad_per_s",
                "reference": ref,
                "max": 5.0,
            }
        )
    stored = tmp_path / "stored-run"
    stored.mkdir()
    (stored / "run.json").write_text("{}")
    dirs = {"stored-run": stored, "unknown-run": None}
    run_dir = tmp_path / "this-run"
    refs = references(parse_campaign(doc), run_dir, None, dirs.get)
    assert refs == {"simulation": run_dir, "stored-run": stored}


def test_a_run_being_judged_says_so():
    """Between its end and its verdict a test run's live status has the phase "judging"."""
    from concurrent.futures import ThreadPoolExecutor

    c = parse_campaign(short_test_document())
    run = ActiveRun("r1", "simulation", c, Path("r1"), "u", ThreadPoolExecutor(max_workers=1))
    try:
        run.status = "completed"
        assert run.live_status()["phase"] == "ended" and not run.live_status()["judging"]
        run.judging = True
        live = run.live_status()
        assert live["phase"] == "judging" and live["judging"] is True
        RunLive(**live)  # the REST schema takes it
        LiveRunState(run_id="r1", mode="simulation", **{k: live[k] for k in LIVE_KEYS})
    finally:
        run.executor.shutdown()


LIVE_KEYS = ("status", "phase", "judging", "progress", "duration_s", "time_s")


def test_a_hils_test_run_is_judged_against_its_simulation(client, login, monkeypatch, request):
    """A HILS run (the API tests' stand-in session) of a test with a "simulation" reference:
    the simulation is run into <run_dir>/reference-simulation while the run shows the phase
    "judging", then the verdict and the assessments are stored. The stand-in plays no steps:
    every assessment is "not reached", an error, and so is the verdict."""
    if request.node.callspec.params.get("db_url") != "sqlite":
        pytest.skip("the judging path does not depend on the database (a run of ~10 s)")
    use_fake_hils(monkeypatch)
    doc = short_test_document()
    doc["campaign"].update(name="short-hils-test", mode="hils")
    doc["assessments"].append(
        {
            "id": "REQ-AG-01",
            "title": "agrees with the simulation",
            "step": "swing",
            "kind": "reference",
            "signal": "shaft_torque_Nm",
            "reference": "simulation",
            "max": 2.5,
        }
    )
    op = login(client, "operator")
    cid = _add_campaign(client, doc)
    run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
    wait_live(client, run_id, op, min_time_s=0.3)
    assert client.post(f"/api/runs/{run_id}/stop", headers=op).status_code == 200
    phases = set()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        body = client.get(f"/api/runs/{run_id}", headers=op).json()
        if body["live"] is None:
            break
        phases.add(body["live"]["phase"])
        time.sleep(0.1)
    assert "judging" in phases, phases
    assert body["status"] == "stopped" and body["verdict"] == "error", body
    run_dir = Path(client.app.state.settings.runs_dir) / run_id
    assert (run_dir / "reference-simulation" / "run.json").is_file()
    report = client.get(f"/api/runs/{run_id}/report", headers=op).json()
    agree = {a["id"]: a for a in report["assessments"]}["REQ-AG-01"]
    assert agree["kind"] == "reference" and agree["result"] == "error"
    assert agree["message"] == "step 'swing' was not reached"
    assert body["assessments_summary"]["total"] == len(report["assessments"])
