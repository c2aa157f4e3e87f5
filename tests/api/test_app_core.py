"""The application frame: health, docs, the error handlers, migrations, seeding, settings,
stale-run recovery and the frontend mount."""

from __future__ import annotations

import json

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from fastapi import APIRouter
from fastapi.testclient import TestClient
from sqlalchemy import func, inspect, select

from hils.app.core.db import create_db_engine, run_migrations
from hils.app.core.settings import Settings
from hils.app.core.tables import AuditLog, Base, Campaign, Run, User, utc_now
from hils.app.main import create_app
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign
from hils.realtime.run_record import new_record, write_record

TABLES = {"users", "auth_tokens", "campaigns", "runs", "run_events", "audit_log"}


def test_health_is_open(client):
    r = client.get("/api/health")
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "ok" and body["database"] == "ok" and body["version"]


def test_openapi_and_docs(client):
    assert client.get("/docs").status_code == 200
    spec = client.get("/openapi.json").json()
    assert spec["info"]["title"] == "HILS console"
    assert "/api/campaigns/{campaign_id}/duplicate" in spec["paths"]


def test_uncaught_errors_are_a_generic_500(app_settings, caplog):
    app = create_app(app_settings)
    router = APIRouter()

    @router.get("/api/boom")
    def boom() -> None:
        raise RuntimeError("secret internal detail")

    app.include_router(router)
    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.get("/api/boom")
    assert r.status_code == 500
    assert r.json() == {"detail": "internal server error (logged)"}
    assert "secret" not in r.text and "Traceback" not in r.text
    assert "secret internal detail" in caplog.text  # logged, with the traceback


def test_migrations_match_the_tables(db_url):
    """Schema changes go through Alembic: after ``upgrade head`` nothing differs from tables.py."""
    run_migrations(db_url)
    engine = create_db_engine(db_url)
    try:
        with engine.connect() as conn:
            assert set(inspect(conn).get_table_names()) >= TABLES
            diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
        assert diff == []
        run_migrations(db_url)  # idempotent
    finally:
        engine.dispose()


def test_first_start_prints_a_generated_admin_password_once(app_settings, capsys):
    settings = app_settings.model_copy(update={"admin_password": None})
    with TestClient(create_app(settings)):
        pass
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "created user 'admin' with password" in x)
    password = line.rsplit(": ", 1)[1]
    assert len(password) >= 20
    with TestClient(create_app(settings)) as c:  # second start: no new password
        assert "created user" not in capsys.readouterr().out
        r = c.post("/api/auth/login", json={"username": "admin", "password": password})
        assert r.status_code == 200
        with c.app.state.session_factory() as db:
            assert db.scalar(select(func.count()).select_from(User)) == 1
            shipped = len(list((default_models_dir() / "campaigns").glob("*.toml")))
            assert shipped == 3  # demo-hils, demo-simulation, demo-test
            assert db.scalar(select(func.count()).select_from(Campaign)) == shipped  # seeded once
            stored = json.dumps([a.detail for a in db.scalars(select(AuditLog))])
            assert password not in stored


def test_demo_campaigns_are_not_reseeded_after_deletion(app_settings, login):
    with TestClient(create_app(app_settings)) as c:
        eng = login(c, "engineer")
        for camp in c.get("/api/campaigns", headers=eng).json():
            assert c.delete(f"/api/campaigns/{camp['id']}", headers=eng).status_code == 204
    with TestClient(create_app(app_settings)) as c:
        assert c.get("/api/campaigns", headers=login(c, "engineer")).json() == []


def test_stale_runs_are_recovered_at_start(app_settings, tmp_path):
    run_dir = tmp_path / "runs" / "r1"
    run_dir.mkdir(parents=True)
    doc = load_campaign(default_models_dir() / "campaigns" / "demo-simulation.toml").to_dict()
    rec = new_record("r1", doc)
    rec["status"] = "running"
    write_record(run_dir, rec)
    with TestClient(create_app(app_settings)) as c, c.app.state.session_factory() as db:
        db.add(
            Run(
                id="r1",
                campaign_name="demo",
                document={},
                mode="hils",
                status="running",
                run_dir=str(run_dir),
                started_at=utc_now(),
            )
        )
        db.commit()
    with TestClient(create_app(app_settings)) as c, c.app.state.session_factory() as db:
        run = db.get(Run, "r1")
        assert run.status == "aborted" and run.ended_at is not None
        assert "recovered" in run.cause
        assert db.scalar(select(AuditLog).where(AuditLog.action == "run.recover"))
    assert json.loads((run_dir / "run.json").read_text())["status"] == "aborted"


def test_a_recovered_test_run_is_judged_at_start(app_settings, tmp_path):
    """A server that died during a test run: at restart the run is recovered, then judged on
    what it left (here nothing ran: every assessment is an error, the run too)."""
    doc = load_campaign(default_models_dir() / "campaigns" / "demo-test.toml").to_dict()
    doc["campaign"]["mode"] = "simulation"
    doc["assessments"] = [a for a in doc["assessments"] if a["kind"] != "reference"]
    run_dir = tmp_path / "runs" / "t1"
    run_dir.mkdir(parents=True)
    rec = new_record("t1", doc)
    rec["status"] = "running"
    write_record(run_dir, rec)
    with TestClient(create_app(app_settings)) as c, c.app.state.session_factory() as db:
        db.add(Run(id="t1", campaign_name="demo-test", document=doc, mode="simulation",
                   status="running", run_dir=str(run_dir), started_at=utc_now()))  # fmt: skip
        db.commit()
    with TestClient(create_app(app_settings)) as c, c.app.state.session_factory() as db:
        run = db.get(Run, "t1")
        assert run.status == "aborted" and run.verdict == "error"
        assert len(run.assessments) == len(doc["assessments"]) + 1  # + run:completed
        assert {a.result for a in run.assessments} == {"error"}
    assert json.loads((run_dir / "test-result.json").read_text())["verdict"] == "error"


def test_frontend_is_served_with_spa_fallback(app_settings, tmp_path):
    dist = tmp_path / "dist"
    (dist / "assets").mkdir(parents=True)
    (dist / "index.html").write_text("<html>console</html>")
    (dist / "assets" / "app.js").write_text("console.log(1)")
    with TestClient(create_app(app_settings.model_copy(update={"frontend_dir": dist}))) as c:
        assert c.get("/").text == "<html>console</html>"
        assert c.get("/runs/42").text == "<html>console</html>"  # client-side route
        assert c.get("/assets/app.js").text == "console.log(1)"
        assert c.get("/assets/missing.js").status_code == 404
        assert c.get("/api/health").json()["status"] == "ok"
        assert c.get("/api/campaigns").status_code == 401


def test_settings_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("HILS_DATA_DIR", str(tmp_path / "d"))
    monkeypatch.setenv("HILS_TOKEN_LIFETIME_S", "600")
    monkeypatch.setenv("HILS_ADMIN_PASSWORD", "from-env-password")
    monkeypatch.setenv("HILS_NUMBA_CACHE", "/elsewhere")  # other HILS_ variables are ignored
    s = Settings()
    assert s.database_url == f"sqlite:///{tmp_path / 'd' / 'hils.db'}"
    assert s.runs_dir == tmp_path / "d" / "runs"
    assert s.token_lifetime_s == 600
    assert s.admin_password.get_secret_value() == "from-env-password"
    assert "from-env-password" not in repr(s)
    assert s.host == "127.0.0.1"
