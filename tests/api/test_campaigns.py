"""Campaign CRUD: validation naming the field, soft delete, duplicate, audit entries."""

from __future__ import annotations

import copy

import pytest
from sqlalchemy import select

from hils.app.core.tables import AuditLog, Campaign
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign

CAMPAIGNS_DIR = default_models_dir() / "campaigns"


def hils_doc(name: str = "my-hils") -> dict:
    doc = load_campaign(CAMPAIGNS_DIR / "demo-hils.toml").to_dict()
    doc["campaign"]["name"] = name
    return doc


def sim_doc(name: str = "my-sim") -> dict:
    doc = load_campaign(CAMPAIGNS_DIR / "demo-simulation.toml").to_dict()
    doc["campaign"]["name"] = name
    return doc


def _audit(client, action: str) -> list[AuditLog]:
    with client.app.state.session_factory() as db:
        return list(db.scalars(select(AuditLog).where(AuditLog.action == action)))


def _error(r) -> tuple[str, list, str]:
    assert r.status_code == 422, r.text
    d = r.json()["detail"][0]
    return d["field"], d["loc"], d["msg"]


def test_seeded_demo_campaigns(client, login):
    rows = client.get("/api/campaigns", headers=login(client, "viewer")).json()
    assert [c["name"] for c in rows] == ["demo-hils", "demo-simulation", "demo-test"]
    assert rows[0]["mode"] == "hils" and rows[0]["machine"] == "excavator-20t"
    assert rows[0]["document"]["solver"]["dt_s"] == 0.001
    assert len(rows[2]["document"]["steps"]) == 5 and len(rows[2]["document"]["assessments"]) == 8
    assert len(_audit(client, "campaign.seed")) == 3


def test_create_read_update_delete(client, login):
    eng = login(client, "engineer")
    r = client.post("/api/campaigns", json=sim_doc(), headers=eng)
    assert r.status_code == 201, r.text
    c = r.json()
    assert (c["name"], c["mode"], c["cycle"], c["created_by"]) == (
        "my-sim",
        "simulation",
        "digging-90deg",
        "engineer-user",
    )
    # the stored document is the normalized one (defaults filled in)
    assert c["document"]["bench"]["name"] == "virtual-bench"
    assert client.get(f"/api/campaigns/{c['id']}", headers=eng).json() == c
    doc = sim_doc("my-sim-2")
    doc["campaign"]["description"] = "longer"
    doc["solver"]["dt_s"] = 0.002
    r = client.put(f"/api/campaigns/{c['id']}", json=doc, headers=eng)
    assert r.status_code == 200, r.text
    assert r.json()["name"] == "my-sim-2" and r.json()["description"] == "longer"
    assert r.json()["updated_at"] >= c["updated_at"]
    assert client.delete(f"/api/campaigns/{c['id']}", headers=eng).status_code == 204
    (create,) = _audit(client, "campaign.create")
    (upd,) = _audit(client, "campaign.update")
    (delete,) = _audit(client, "campaign.delete")
    assert create.username == upd.username == delete.username == "engineer-user"
    assert create.target == upd.target == delete.target == f"campaign:{c['id']}"
    assert upd.detail == {"name": "my-sim-2", "changed": ["campaign", "solver"], "version": 2}


def test_soft_delete_hides_but_keeps_the_row(client, login):
    eng = login(client, "engineer")
    cid = client.post("/api/campaigns", json=sim_doc(), headers=eng).json()["id"]
    assert client.delete(f"/api/campaigns/{cid}", headers=eng).status_code == 204
    names = [c["name"] for c in client.get("/api/campaigns", headers=eng).json()]
    assert "my-sim" not in names
    assert client.get(f"/api/campaigns/{cid}", headers=eng).status_code == 404
    assert client.put(f"/api/campaigns/{cid}", json=sim_doc(), headers=eng).status_code == 404
    assert client.delete(f"/api/campaigns/{cid}", headers=eng).status_code == 404
    with client.app.state.session_factory() as db:
        row = db.get(Campaign, cid)
        assert row is not None and row.deleted_at is not None and row.name == "my-sim"
    # the name is free again
    assert client.post("/api/campaigns", json=sim_doc(), headers=eng).status_code == 201


def test_names_are_unique_among_live_campaigns(client, login):
    eng = login(client, "engineer")
    r = client.post("/api/campaigns", json=sim_doc("demo-hils"), headers=eng)
    assert r.status_code == 409 and r.json()["detail"][0]["field"] == "campaign.name"
    cid = client.post("/api/campaigns", json=sim_doc(), headers=eng).json()["id"]
    r = client.put(f"/api/campaigns/{cid}", json=sim_doc("demo-simulation"), headers=eng)
    assert r.status_code == 409
    assert client.put(f"/api/campaigns/{cid}", json=sim_doc(), headers=eng).status_code == 200


def test_duplicate(client, login):
    eng = login(client, "engineer")
    src = client.get("/api/campaigns", headers=eng).json()[0]
    r = client.post(f"/api/campaigns/{src['id']}/duplicate", headers=eng)
    assert r.status_code == 201, r.text
    assert r.json()["name"] == "demo-hils-copy"
    assert r.json()["document"]["limits"] == src["document"]["limits"]
    r = client.post(f"/api/campaigns/{src['id']}/duplicate", headers=eng)
    assert r.json()["name"] == "demo-hils-copy-2"
    r = client.post(f"/api/campaigns/{src['id']}/duplicate", json={"name": "b1"}, headers=eng)
    assert r.json()["name"] == "b1"
    r = client.post(f"/api/campaigns/{src['id']}/duplicate", json={"name": "b1"}, headers=eng)
    assert r.status_code == 409
    r = client.post(f"/api/campaigns/{src['id']}/duplicate", json={"name": "a b"}, headers=eng)
    assert _error(r)[0] == "name"
    assert client.post("/api/campaigns/9999/duplicate", headers=eng).status_code == 404
    assert [e.detail["source"] for e in _audit(client, "campaign.duplicate")] == [src["id"]] * 3


def test_unknown_machine(client, login):
    doc = hils_doc()
    doc["campaign"]["machine"] = "excavator-99t"
    field, loc, msg = _error(
        client.post("/api/campaigns", json=doc, headers=login(client, "engineer"))
    )
    assert (field, loc) == ("campaign.machine", ["body", "campaign", "machine"])
    assert "excavator-99t" in msg and "excavator-20t" in msg


@pytest.mark.parametrize("name", ["../machines/excavator-20t", "/etc/passwd.toml", "x.toml"])
def test_machine_names_are_not_paths(client, login, name):
    doc = sim_doc()
    doc["campaign"]["machine"] = name
    r = client.post("/api/campaigns", json=doc, headers=login(client, "engineer"))
    assert _error(r)[0] == "campaign.machine"


def test_override_of_a_missing_parameter(client, login):
    doc = sim_doc()
    doc["machine_overrides"] = {"motor.rotor_inertia_kg_m2": 0.2, "motor.no_such_thing_kg": 1.0}
    field, loc, msg = _error(
        client.post("/api/campaigns", json=doc, headers=login(client, "engineer"))
    )
    assert field == "machine_overrides.motor.no_such_thing_kg"
    assert loc == ["body", "machine_overrides", "motor.no_such_thing_kg"]
    assert "no such parameter" in msg


def test_override_out_of_range_and_accepted(client, login):
    eng = login(client, "engineer")
    doc = sim_doc()
    doc["machine_overrides"] = {"motor.rotor_inertia_kg_m2": -1.0}
    field, _, msg = _error(client.post("/api/campaigns", json=doc, headers=eng))
    assert field == "machine_overrides.motor.rotor_inertia_kg_m2" and "> 0" in msg
    doc["machine_overrides"] = {"motor.rotor_inertia_kg_m2": 0.2}
    r = client.post("/api/campaigns", json=doc, headers=eng)
    assert r.status_code == 201
    assert r.json()["document"]["machine_overrides"] == {"motor.rotor_inertia_kg_m2": 0.2}


@pytest.mark.parametrize(("make", "dt_s"), [(hils_doc, 0.1), (hils_doc, 0.0001), (sim_doc, 1.0)])
def test_dt_outside_its_range(client, login, make, dt_s):
    doc = make()
    doc["solver"]["dt_s"] = dt_s
    field, loc, msg = _error(
        client.post("/api/campaigns", json=doc, headers=login(client, "engineer"))
    )
    assert (field, loc) == ("solver.dt_s", ["body", "solver", "dt_s"])
    assert "between" in msg


def test_limit_above_the_bench_rating(client, login):
    doc = hils_doc()
    doc["limits"]["shaft_torque"]["trip_Nm"] = 5000.0
    field, loc, msg = _error(
        client.post("/api/campaigns", json=doc, headers=login(client, "engineer"))
    )
    assert field == "limits.shaft_torque.trip_Nm"
    assert loc == ["body", "limits", "shaft_torque", "trip_Nm"]
    assert "rating" in msg


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["campaign"].update(cycle="nope"), "campaign.cycle"),
        (lambda d: d["bench"].update(name="nope"), "bench.name"),
        (lambda d: d["campaign"].update(name="has space"), "campaign.name"),
        (lambda d: d["campaign"].update(mode="both"), "campaign.mode"),
        (lambda d: d["campaign"].update(repetitions="3"), "campaign.repetitions"),
        (lambda d: d["campaign"].update(repetitions=0), "campaign.repetitions"),
        (lambda d: d["solver"].update(scheme="cosim"), "solver.scheme"),
        (lambda d: d["solver"].update(extra=1), "solver.extra"),
        (lambda d: d.update(unknown_section={}), "unknown_section"),
        (lambda d: d["limits"].update(torque_slew_Nm_per_s=-1.0), "limits.torque_slew_Nm_per_s"),
        (lambda d: d.pop("campaign"), "campaign"),
    ],
)
def test_other_errors_name_their_field(client, login, edit, field):
    doc = copy.deepcopy(hils_doc())
    edit(doc)
    r = client.post("/api/campaigns", json=doc, headers=login(client, "engineer"))
    assert _error(r)[0] == field


def test_non_finite_numbers_are_422_not_500(client, login):
    body = (
        '{"campaign": {"name": "n", "machine": "excavator-20t", "cycle": "digging-90deg",'
        ' "mode": "simulation"}, "limits": {"x": NaN}}'
    )
    r = client.post(
        "/api/campaigns",
        content=body,
        headers={**login(client, "engineer"), "content-type": "application/json"},
    )
    assert _error(r)[0] == "limits.x"


def test_list_filters(client, login):
    v = login(client, "viewer")
    assert [c["name"] for c in client.get("/api/campaigns?mode=simulation", headers=v).json()] == [
        "demo-simulation"
    ]
    assert len(client.get("/api/campaigns?limit=1", headers=v).json()) == 1
    assert len(client.get("/api/campaigns?limit=1&offset=1", headers=v).json()) == 1
    assert client.get("/api/campaigns?mode=x", headers=v).status_code == 422
    assert client.get("/api/campaigns/0", headers=v).status_code == 422
    assert client.get(f"/api/campaigns/{2**40}", headers=v).status_code == 422


def test_a_stored_test_campaign_downloads_as_toml_that_hils_reads(client, login, tmp_path):
    from hils.realtime.campaign import load_campaign

    rows = client.get("/api/campaigns", headers=login(client, "viewer")).json()
    demo = next(r for r in rows if r["name"] == "demo-test")
    r = client.get(f"/api/campaigns/{demo['id']}/campaign.toml", headers=login(client, "viewer"))
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/toml")
    assert 'filename="demo-test.toml"' in r.headers["content-disposition"]
    (tmp_path / "c.toml").write_text(r.text)
    assert load_campaign(tmp_path / "c.toml") == load_campaign(CAMPAIGNS_DIR / "demo-test.toml")
    assert (
        client.get(
            "/api/campaigns/99999/campaign.toml", headers=login(client, "viewer")
        ).status_code
        == 404
    )
    assert client.get(f"/api/campaigns/{demo['id']}/campaign.toml").status_code == 401
