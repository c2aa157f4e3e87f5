"""Campaign versions: POST (and the seed) make version 1, a PUT that changes the document the
next one with its row, an identical PUT keeps it; the versions list (newest first, what each
changed), one version's document and TOML; the version a run ran; roles; the migration's
backfill of the campaigns of a 0004 database."""

from __future__ import annotations

import copy
import json
from datetime import UTC, datetime

import sqlalchemy as sa
from alembic import command
from sqlalchemy import select

from hils.app.core.db import alembic_config, create_db_engine
from hils.app.core.tables import AuditLog, CampaignVersion
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign

from .runs_support import wait_final

CAMPAIGNS_DIR = default_models_dir() / "campaigns"
NEW_ASSESSMENT = {
    "id": "REQ-SW-03",
    "title": "loaded swing: peak speed at most 125 rad/s",
    "step": "loaded swing",
    "kind": "statistic",
    "signal": "motor_speed_rad_per_s",
    "statistic": "max",
    "max": 125.0,
}


def _demo_test(client, headers) -> dict:
    rows = client.get("/api/campaigns", headers=headers).json()
    return next(r for r in rows if r["name"] == "demo-test")


def _changed(doc: dict) -> dict:
    """The demo test without its fault step (and the assessment of it), one assessment more."""
    doc = copy.deepcopy(doc)
    doc["steps"] = [s for s in doc["steps"] if s["name"] != "feedback loss"]
    doc["assessments"] = [a for a in doc["assessments"] if a["id"] != "REQ-FB-01"]
    doc["assessments"].append(dict(NEW_ASSESSMENT))
    return doc


def test_put_makes_versions_and_they_are_listed_and_served(client, login, tmp_path):
    eng, viewer = login(client, "engineer"), login(client, "viewer")
    demo = _demo_test(client, viewer)
    cid, v1_doc = demo["id"], demo["document"]
    assert demo["version"] == 1  # seeded

    r = client.put(f"/api/campaigns/{cid}", json=_changed(v1_doc), headers=eng)
    assert r.status_code == 200, r.text
    v2 = r.json()
    assert v2["version"] == 2
    with client.app.state.session_factory() as db:
        rows = db.scalars(
            select(CampaignVersion)
            .where(CampaignVersion.campaign_id == cid)
            .order_by(CampaignVersion.version)
        ).all()
        assert [(x.version, x.saved_by) for x in rows] == [(1, None), (2, "engineer-user")]
        assert rows[1].document == v2["document"] and rows[0].document == v1_doc
        upd = db.scalars(select(AuditLog).where(AuditLog.action == "campaign.update")).one()
        assert upd.detail == {
            "name": "demo-test",
            "changed": ["assessments", "steps"],
            "version": 2,
        }

    # identical: the same version, nothing written
    r = client.put(f"/api/campaigns/{cid}", json=v2["document"], headers=eng)
    assert r.status_code == 200, r.text
    assert r.json()["version"] == 2 and r.json()["updated_at"] == v2["updated_at"]
    assert client.get(f"/api/campaigns/{cid}", headers=viewer).json()["version"] == 2

    v3_doc = copy.deepcopy(v2["document"])
    v3_doc["campaign"]["description"] = "version three"
    assert client.put(f"/api/campaigns/{cid}", json=v3_doc, headers=eng).json()["version"] == 3

    r = client.get(f"/api/campaigns/{cid}/versions", headers=viewer)
    assert r.status_code == 200, r.text
    listed = r.json()
    assert [x["version"] for x in listed] == [3, 2, 1]
    assert [x["saved_by"] for x in listed] == ["engineer-user", "engineer-user", None]
    assert listed[0]["name"] == "demo-test" and listed[0]["saved_at"] >= listed[1]["saved_at"]
    assert listed[0]["summary"] == {
        "changed": ["campaign"],
        "steps": 4,
        "assessments": 8,
        "assessments_added": [],
        "assessments_removed": [],
    }
    assert listed[1]["summary"] == {
        "changed": ["assessments", "steps"],
        "steps": 4,
        "assessments": 8,
        "assessments_added": ["REQ-SW-03"],
        "assessments_removed": ["REQ-FB-01"],
    }
    assert listed[2]["summary"] == {
        "changed": [],
        "steps": 5,
        "assessments": 8,
        "assessments_added": [],
        "assessments_removed": [],
    }
    # a page keeps the summaries against the version before it
    page = client.get(f"/api/campaigns/{cid}/versions?limit=1&offset=1", headers=viewer).json()
    assert page == [listed[1]]

    r = client.get(f"/api/campaigns/{cid}/versions/2", headers=viewer)
    assert r.status_code == 200, r.text
    got = r.json()
    assert (got["campaign_id"], got["version"], got["current"]) == (cid, 2, False)
    assert got["document"] == v2["document"]
    assert client.get(f"/api/campaigns/{cid}/versions/3", headers=viewer).json()["current"]

    r = client.get(f"/api/campaigns/{cid}/versions/1/campaign.toml", headers=viewer)
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/toml")
    assert 'filename="demo-test-v1.toml"' in r.headers["content-disposition"]
    assert "version 1" in r.text.splitlines()[0]
    (tmp_path / "v1.toml").write_text(r.text)
    loaded = load_campaign(tmp_path / "v1.toml")
    assert loaded == load_campaign(CAMPAIGNS_DIR / "demo-test.toml")
    assert json.loads(json.dumps(loaded.to_dict())) == v1_doc
    r = client.get(f"/api/campaigns/{cid}/versions/2/campaign.toml", headers=viewer)
    (tmp_path / "v2.toml").write_text(r.text)
    assert json.loads(json.dumps(load_campaign(tmp_path / "v2.toml").to_dict())) == got["document"]
    r = client.get(f"/api/campaigns/{cid}/campaign.toml", headers=viewer)
    assert "version 3" in r.text.splitlines()[0]


def test_unknown_versions_roles_and_deleted_campaigns(client, login):
    eng, viewer = login(client, "engineer"), login(client, "viewer")
    cid = _demo_test(client, viewer)["id"]
    for path in ("versions/9", "versions/9/campaign.toml"):
        r = client.get(f"/api/campaigns/{cid}/{path}", headers=viewer)
        assert r.status_code == 404, r.text
        (d,) = r.json()["detail"]
        assert d["field"] == "version" and d["loc"] == ["path", "version"]
        assert "no version 9 (current: 1)" in d["msg"]
    r = client.get(f"/api/campaigns/{cid}/versions/0", headers=viewer)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "version"
    r = client.get(f"/api/campaigns/{cid}/versions?limit=0", headers=viewer)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "limit"
    for path in ("versions", "versions/1", "versions/1/campaign.toml"):
        assert client.get(f"/api/campaigns/{cid}/{path}").status_code == 401
        assert client.get(f"/api/campaigns/99999/{path}", headers=viewer).status_code == 404
    assert client.post(f"/api/campaigns/{cid}/versions", headers=eng).status_code == 405

    # soft delete: the API forgets the campaign, its version rows stay
    assert client.delete(f"/api/campaigns/{cid}", headers=eng).status_code == 204
    assert client.get(f"/api/campaigns/{cid}/versions", headers=viewer).status_code == 404
    with client.app.state.session_factory() as db:
        n = db.scalars(select(CampaignVersion).where(CampaignVersion.campaign_id == cid)).all()
        assert [x.version for x in n] == [1]


def test_a_run_records_the_version_it_ran(client, login):
    eng, viewer = login(client, "engineer"), login(client, "viewer")
    doc = load_campaign(CAMPAIGNS_DIR / "demo-simulation.toml").to_dict()
    doc["campaign"]["name"] = "versioned-sim"
    r = client.post("/api/campaigns", json=doc, headers=eng)
    assert r.status_code == 201 and r.json()["version"] == 1, r.text
    cid = r.json()["id"]
    doc["solver"]["dt_s"] = 0.002
    assert client.put(f"/api/campaigns/{cid}", json=doc, headers=eng).json()["version"] == 2
    r = client.post(f"/api/campaigns/{cid}/runs", headers=eng)
    assert r.status_code == 201, r.text
    run_id = r.json()["id"]
    assert r.json()["campaign_version"] == 2
    client.post(f"/api/runs/{run_id}/stop", headers=eng)  # short: what it ran is known at start
    rec = wait_final(client, run_id, viewer)
    assert rec["campaign_version"] == 2 and rec["document"]["solver"]["dt_s"] == 0.002
    listed = client.get(f"/api/runs?campaign_id={cid}", headers=viewer).json()
    assert [x["campaign_version"] for x in listed] == [2]
    with client.app.state.session_factory() as db:
        start = db.scalars(select(AuditLog).where(AuditLog.action == "run.start")).one()
        assert start.detail["campaign_version"] == 2


CAMPAIGNS = sa.table(
    "campaigns",
    sa.column("id", sa.Integer),
    sa.column("name", sa.String),
    sa.column("document", sa.JSON),
    sa.column("mode", sa.String),
    sa.column("machine", sa.String),
    sa.column("cycle", sa.String),
    sa.column("created_by", sa.String),
    sa.column("created_at", sa.DateTime(timezone=True)),
    sa.column("updated_at", sa.DateTime(timezone=True)),
    sa.column("deleted_at", sa.DateTime(timezone=True)),
)
RUNS = sa.table(
    "runs",
    sa.column("id", sa.String),
    sa.column("campaign_id", sa.Integer),
    sa.column("campaign_name", sa.String),
    sa.column("document", sa.JSON),
    sa.column("mode", sa.String),
    sa.column("status", sa.String),
    sa.column("cause", sa.String),
    sa.column("created_at", sa.DateTime(timezone=True)),
    sa.column("run_dir", sa.String),
)


def test_the_migration_backfills_version_1(db_url):
    """A database at 0004 with two campaigns (one deleted) and a run: after ``upgrade head``
    each campaign is at version 1 with its row, the run's version unknown (null)."""
    cfg = alembic_config(db_url)
    create_db_engine(db_url).dispose()  # a SQLite file's directory
    command.upgrade(cfg, "0004")
    doc = load_campaign(CAMPAIGNS_DIR / "demo-simulation.toml").to_dict()
    doc = json.loads(json.dumps(doc))
    t0 = datetime(2026, 12, 1, 8, 0, tzinfo=UTC)
    t1 = datetime(2026, 12, 2, 9, 30, tzinfo=UTC)
    common = {"mode": "simulation", "machine": "m", "cycle": "c", "created_at": t0}
    engine = create_db_engine(db_url)
    try:
        with engine.begin() as conn:
            conn.execute(
                CAMPAIGNS.insert(),
                [
                    {"id": 7, "name": "old", "document": doc, "created_by": "eve", **common}
                    | {"updated_at": t1, "deleted_at": None},
                    {"id": 8, "name": "gone", "document": {}, "created_by": None, **common}
                    | {"updated_at": t0, "deleted_at": t1},
                ],
            )
            conn.execute(
                RUNS.insert(),
                {
                    "id": "r1",
                    "campaign_id": 7,
                    "campaign_name": "old",
                    "document": doc,
                    "mode": "simulation",
                    "status": "completed",
                    "cause": "",
                    "created_at": t1,
                    "run_dir": "/nowhere",
                },
            )
        command.upgrade(cfg, "head")
        with engine.connect() as conn:
            versions = conn.execute(
                sa.text(
                    "SELECT campaign_id, version, name, saved_by FROM campaign_versions"
                    " ORDER BY campaign_id"
                )
            ).all()
            assert [tuple(v) for v in versions] == [(7, 1, "old", None), (8, 1, "gone", None)]
            stored = conn.execute(
                sa.select(sa.column("document", sa.JSON), sa.column("saved_at", sa.DateTime))
                .select_from(sa.table("campaign_versions"))
                .where(sa.column("campaign_id") == 7)
            ).one()
            assert stored[0] == doc
            saved_at = stored[1]
            assert (saved_at.astimezone(UTC) if saved_at.tzinfo else saved_at) == (
                t1 if saved_at.tzinfo else t1.replace(tzinfo=None)
            )
            current = conn.execute(sa.text("SELECT id, version FROM campaigns ORDER BY id")).all()
            assert [tuple(c) for c in current] == [(7, 1), (8, 1)]
            run = conn.execute(sa.text("SELECT campaign_version FROM runs")).one()
            assert run[0] is None
    finally:
        engine.dispose()
