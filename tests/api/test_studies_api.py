"""Studies in the console (routes/studies.py, hils.app.studies): roles; every bad document a
422 at its field; versions; a run to completion on a 1-worker LocalCluster (the database rows
are the points, the results sorted and paged, CSV and Parquet downloads, a point with its
trace, a campaign made from a point); cancel, then a run that resumes only the missing points;
studies and HILS runs refuse each other; a study left running at a restart is interrupted;
the demo studies are seeded; the study routes never answer 5xx to a fuzzer.

Points are real simulation runs of demo-simulation at dt 10 ms (~10 ms each, once the numba
cache is warm)."""

from __future__ import annotations

import csv
import io
import shutil
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from hils.app.core.settings import DEFAULT_MODELS_DIR
from hils.app.core.tables import AuditLog, StudyPoint
from hils.app.core.tables import Study as StudyRow
from hils.app.main import create_app
from hils.app.runs.active_run import ActiveRun
from hils.app.studies.study_manager import StudyJob, StudyManager

from .runs_support import campaign_ids, use_fake_hils, wait_final

STUDY_S = 300.0  # a few points: seconds on a quiet machine, a minute on a loaded one
PAYLOAD = "linkage.bucket.payload_mass_kg"
# the demo studies the first start seeds (models/studies/*.toml, each named as its file)
DEMO_STUDIES = sorted(p.stem for p in (DEFAULT_MODELS_DIR / "studies").glob("*.toml"))


def study_doc(name: str = "sweep", n: int = 4, **over: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "study": {"name": name, "description": "payload sweep", "campaign": "demo-simulation"},
        "space": {"design": "grid"},
        "parameters": [
            {"key": PAYLOAD, "values": [500.0 * i for i in range(n)]},
            {"key": "solver.dt_s", "values": [0.01]},
        ],
        "outputs": {
            "figures": ["shaft_torque_peak_Nm", "swing_energy_in_J"],
            "trace_signals": ["shaft_torque_Nm"],
            "trace_every_s": 0.5,
        },
        "execution": {"points_per_task": 1},
    }
    doc.update(over)
    return doc


@pytest.fixture
def study_settings(app_settings):
    return app_settings.model_copy(update={"study_workers": 1})


@pytest.fixture
def client(study_settings):
    with TestClient(create_app(study_settings)) as c:
        yield c


def _create(client, headers, doc=None) -> dict[str, Any]:
    r = client.post("/api/studies", json={"document": doc or study_doc()}, headers=headers)
    assert r.status_code == 201, r.text
    return r.json()


def _wait(client, headers, sid, states=("completed",), timeout_s=STUDY_S) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        s = client.get(f"/api/studies/{sid}", headers=headers).json()
        if s["state"] in states and client.app.state.study_manager.running() is None:
            return s
        time.sleep(0.05)
    raise TimeoutError(f"study {sid} not {states} in {timeout_s} s: {s}")


def _db_points(client, sid) -> list[int]:
    with client.app.state.session_factory() as db:
        q = select(StudyPoint.index).where(StudyPoint.study_id == sid).order_by(StudyPoint.index)
        return list(db.scalars(q))


def _names(studies: list[dict[str, Any]]) -> list[str]:
    return sorted(s["name"] for s in studies)


def _actions(client) -> list[str]:
    with client.app.state.session_factory() as db:
        return [a.action for a in db.scalars(select(AuditLog).order_by(AuditLog.id))]


def test_roles(client, login):
    viewer, op, eng = (login(client, r) for r in ("viewer", "operator", "engineer"))
    assert client.get("/api/studies").status_code == 401
    assert _names(client.get("/api/studies", headers=viewer).json()) == DEMO_STUDIES
    assert (
        client.post("/api/studies", json={"document": study_doc()}, headers=viewer).status_code
        == 403
    )
    s = _create(client, eng)
    assert s["state"] == "idle" and s["points"] == 4 and s["version"] == 1
    assert s["created_by"] == "engineer-user" and s["campaign_name"] == "demo-simulation"
    assert s["progress"] is None
    sid = s["id"]
    assert client.get(f"/api/studies/{sid}", headers=viewer).status_code == 200
    for method, url in [
        ("PUT", f"/api/studies/{sid}"),
        ("DELETE", f"/api/studies/{sid}"),
        ("POST", f"/api/studies/{sid}/run"),
        ("POST", f"/api/studies/{sid}/cancel"),
        ("POST", f"/api/studies/{sid}/points/0/campaign"),
    ]:
        body = {"document": study_doc()} if method == "PUT" else {"name": "x"}
        r = client.request(method, url, json=body if method != "DELETE" else None, headers=viewer)
        assert r.status_code == 403, (url, r.text)
    # the console's roles rank operator above engineer (tables.ROLES): an operator may too
    assert client.get(f"/api/studies/{sid}", headers=op).status_code == 200
    assert (
        client.post(
            "/api/studies", json={"document": study_doc("by-operator")}, headers=op
        ).status_code
        == 201
    )
    r = client.post("/api/studies", json={"document": study_doc()}, headers=eng)
    assert r.status_code == 409 and r.json()["detail"][0]["loc"] == [
        "body",
        "document",
        "study",
        "name",
    ]
    assert client.delete(f"/api/studies/{sid}", headers=eng).status_code == 204
    assert client.get(f"/api/studies/{sid}", headers=viewer).status_code == 404
    _create(client, eng)  # the name is free again
    assert "study.create" in _actions(client) and "study.delete" in _actions(client)


def _locs(r) -> list[list[Any]]:
    assert r.status_code == 422, r.text
    return [d["loc"] for d in r.json()["detail"]]


def test_bad_documents_name_the_field(client, login):
    eng = login(client, "engineer")

    def post(doc):
        return client.post("/api/studies", json={"document": doc}, headers=eng)

    doc = study_doc()
    doc["parameters"][0]["key"] = "linkage.bucket.no_such_thing_kg"
    assert ["body", "document", "parameters", 0, "key"] in _locs(post(doc))

    doc = study_doc()
    doc["parameters"][0]["values"] = [0.0, -5.0]
    assert ["body", "document", "parameters", 0, "values", 1] in _locs(post(doc))

    doc = study_doc(space={"design": "lhs", "samples": 4})
    doc["parameters"] = [{"key": "solver.dt_s", "min": 0.001, "max": 100.0}]
    assert ["body", "document", "parameters", 0, "max"] in _locs(post(doc))

    doc = study_doc()
    doc["parameters"][0]["key"] = "linkage.bucket.payload_mass_g"
    r = post(doc)
    assert ["body", "document", "parameters", 0, "key"] in _locs(r)
    assert "wrong unit" in r.json()["detail"][0]["msg"] and PAYLOAD in r.json()["detail"][0]["msg"]

    assert ["body", "document", "parameters"] in _locs(post(study_doc(parameters=[])))

    doc = study_doc()
    doc["study"]["campaign"] = "no-such-campaign"
    r = post(doc)
    assert _locs(r) == [["body", "document", "study", "campaign"]]
    assert r.json()["detail"][0]["field"] == "document.study.campaign"

    doc = study_doc()
    doc["space"]["design"] = "bogus"
    assert ["body", "document", "space", "design"] in _locs(post(doc))
    assert _locs(client.post("/api/studies", json={}, headers=eng)) == [["body", "document"]]
    assert _names(client.get("/api/studies", headers=eng).json()) == DEMO_STUDIES  # none added


def test_versions_and_toml(client, login):
    eng, viewer = login(client, "engineer"), login(client, "viewer")
    s = _create(client, eng)
    sid = s["id"]
    doc = study_doc()
    doc["study"]["description"] = "second"
    r = client.put(
        f"/api/studies/{sid}", json={"document": doc, "expected_version": 1}, headers=eng
    )
    assert r.status_code == 200 and r.json()["version"] == 2 and r.json()["description"] == "second"
    r = client.put(f"/api/studies/{sid}", json={"document": doc}, headers=eng)
    assert r.json()["version"] == 2  # identical: the same version
    r = client.put(
        f"/api/studies/{sid}", json={"document": study_doc(), "expected_version": 1}, headers=eng
    )
    assert r.status_code == 409, r.text
    bad = study_doc()
    bad["parameters"][0]["values"] = [-1.0]
    assert ["body", "document", "parameters", 0, "values", 0] in _locs(
        client.put(f"/api/studies/{sid}", json={"document": bad}, headers=eng)
    )
    versions = client.get(f"/api/studies/{sid}/versions", headers=viewer).json()
    assert [v["version"] for v in versions] == [2, 1]
    assert versions[0]["document"]["study"]["description"] == "second"
    assert versions[1]["changed_by"] == "engineer-user"
    r = client.get(f"/api/studies/{sid}/study.toml", headers=viewer)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    assert "attachment" in r.headers["content-disposition"]
    back = tomllib.loads(r.text)
    assert back["study"]["name"] == "sweep" and back["parameters"][0]["key"] == PAYLOAD

    # its campaign deleted: the study stays, but cannot run
    cid = campaign_ids(client, eng)["demo-simulation"]
    assert client.delete(f"/api/campaigns/{cid}", headers=eng).status_code == 204
    r = client.post(f"/api/studies/{sid}/run", headers=eng)
    assert r.status_code == 409 and "demo-simulation" in r.json()["detail"], r.text
    assert client.get(f"/api/studies/{sid}", headers=viewer).json()["state"] == "idle"


def test_study_parameters(client, login):
    viewer = login(client, "viewer")
    r = client.get("/api/study-parameters?campaign=demo-simulation", headers=viewer)
    assert r.status_code == 200, r.text
    by_key = {p["key"]: p for p in r.json()}
    p = by_key[PAYLOAD]
    assert p["unit"] == "kg" and p["minimum"] == 0.0 and p["value"] == 0.0 and p["description"]
    assert by_key["solver.dt_s"]["value"] == 0.001 and by_key["cycle.time_scale"]["value"] == 1.0
    k = by_key["reducer.torsional_stiffness_N_m_per_rad"]
    assert k["value"] == 5.0e7 and k["unit"] == "N_m_per_rad"
    r = client.get("/api/study-parameters?campaign=nope", headers=viewer)
    assert r.status_code == 404 and r.json()["detail"][0]["loc"] == ["query", "campaign"]


def test_run_to_completion_results_points_and_campaign(client, login):
    eng, viewer = login(client, "engineer"), login(client, "viewer")
    sid = _create(client, eng)["id"]
    r = client.post(f"/api/studies/{sid}/run", headers=eng)
    assert r.status_code == 202 and r.json()["state"] == "running", r.text
    s = _wait(client, viewer, sid, ("completed", "failed"))
    assert s["state"] == "completed", s
    assert s["progress"]["total"] == s["progress"]["done"] == 4 and s["progress"]["failed"] == 0
    assert s["progress"]["workers"] == 1 and s["ended_at"] is not None
    assert _db_points(client, sid) == [0, 1, 2, 3]
    hub = client.app.state.run_manager.hub
    deadline = time.monotonic() + 10.0
    while hub.state["studies"][0].state != "completed" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert [(x.id, x.state, x.done) for x in hub.state["studies"]] == [(sid, "completed", 4)]
    assert {"study.run", "study.end"} <= set(_actions(client))

    res = client.get(f"/api/studies/{sid}/results", headers=viewer).json()
    names = [c["name"] for c in res["columns"]]
    assert names[:5] == ["index", "status", "error", "wall_s", "verdict"]
    assert {"p:" + PAYLOAD, "p:solver.dt_s", "f:shaft_torque_peak_Nm"} <= set(names)
    cols = {c["name"]: c for c in res["columns"]}
    assert cols["p:" + PAYLOAD]["unit"] == "kg" and cols["p:" + PAYLOAD]["kind"] == "parameter"
    assert cols["f:shaft_torque_peak_Nm"]["unit"] == "N m"
    assert cols["f:swing_energy_in_J"]["kind"] == "figure"
    assert res["total"] == 4 and [row["index"] for row in res["rows"]] == [0, 1, 2, 3]
    assert [row["p:" + PAYLOAD] for row in res["rows"]] == [0.0, 500.0, 1000.0, 1500.0]
    assert all(row["status"] == "ok" for row in res["rows"])

    r = client.get(
        f"/api/studies/{sid}/results?sort=p:{PAYLOAD}&order=desc&limit=2&offset=1", headers=viewer
    ).json()
    assert r["total"] == 4 and [row["index"] for row in r["rows"]] == [2, 1]
    torques = [
        row["f:shaft_torque_peak_Nm"]
        for row in client.get(
            f"/api/studies/{sid}/results?sort=f:shaft_torque_peak_Nm", headers=viewer
        ).json()["rows"]
    ]
    assert torques == sorted(torques)
    r = client.get(f"/api/studies/{sid}/results?sort=nope", headers=viewer)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "sort"]

    r = client.get(f"/api/studies/{sid}/results.csv", headers=viewer)
    assert r.status_code == 200 and "attachment" in r.headers["content-disposition"]
    table = list(csv.DictReader(io.StringIO(r.text)))
    assert len(table) == 4 and list(table[0]) == names
    assert [float(t["p:" + PAYLOAD]) for t in table] == [0.0, 500.0, 1000.0, 1500.0]
    r = client.get(f"/api/studies/{sid}/results.parquet", headers=viewer)
    pt = pq.read_table(io.BytesIO(r.content))
    assert pt.num_rows == 4 and pt.column_names == names
    assert pt.column("f:shaft_torque_peak_Nm").to_pylist() == [
        row["f:shaft_torque_peak_Nm"] for row in res["rows"]
    ]
    # the Parquet files of the study directory hold the same points
    from hils.studies.results_store import read_rows

    on_disk = read_rows(Path(client.app.state.settings.studies_dir) / str(sid))
    assert [x["f:shaft_torque_peak_Nm"] for x in on_disk] == [
        row["f:shaft_torque_peak_Nm"] for row in res["rows"]
    ]

    p = client.get(f"/api/studies/{sid}/points/2", headers=viewer).json()
    assert p["index"] == 2 and p["status"] == "ok" and p["values"][PAYLOAD] == 1000.0
    assert p["figures"]["shaft_torque_peak_Nm"] > 0 and p["trace"] is not None
    assert len(p["trace"]["time_s"]) == len(p["trace"]["shaft_torque_Nm"]) > 10
    assert client.get(f"/api/studies/{sid}/points/99", headers=viewer).status_code == 404

    r = client.get(f"/api/studies/{sid}/sensitivity", headers=viewer)
    assert r.status_code == 200 and set(r.json()) == {"method", "note", "outputs"}, r.text

    r = client.post(
        f"/api/studies/{sid}/points/2/campaign",
        json={"name": "payload-1000", "description": "from the sweep"},
        headers=eng,
    )
    assert r.status_code == 201, r.text
    c = r.json()
    assert c["name"] == "payload-1000" and c["mode"] == "simulation"
    assert c["document"]["machine_overrides"][PAYLOAD] == 1000.0
    assert c["document"]["solver"]["dt_s"] == 0.01 and c["description"] == "from the sweep"
    r = client.post(
        f"/api/studies/{sid}/points/2/campaign", json={"name": "payload-1000"}, headers=eng
    )
    assert r.status_code == 409, r.text
    r = client.post(
        f"/api/studies/{sid}/points/1/campaign", json={"name": "bad name!"}, headers=eng
    )
    assert r.status_code == 422, r.text

    # a new design: the stored points are cleared
    assert client.post(f"/api/studies/{sid}/run", headers=viewer).status_code == 403
    r = client.put(f"/api/studies/{sid}", json={"document": study_doc(n=5)}, headers=eng)
    assert r.status_code == 200 and r.json()["points"] == 5 and r.json()["state"] == "idle"
    assert _db_points(client, sid) == []
    assert client.get(f"/api/studies/{sid}/results", headers=viewer).json()["total"] == 0


def test_a_point_varying_the_time_scale_has_no_campaign(client, login):
    eng = login(client, "engineer")
    doc = study_doc(space={"design": "list"})
    doc["parameters"] = [
        {"key": "cycle.time_scale", "values": [1.0, 1.5]},
        {"key": PAYLOAD, "values": [0.0, 10.0]},
    ]
    sid = _create(client, eng, doc)["id"]
    with client.app.state.session_factory() as db:  # a computed point, as the manager writes it
        db.add(
            StudyPoint(
                study_id=sid,
                index=1,
                status="ok",
                error="",
                wall_s=0.1,
                verdict=None,
                values={"cycle.time_scale": 1.5, PAYLOAD: 10.0},
                figures={"shaft_torque_peak_Nm": 1.0},
                assessments={},
            )
        )
        db.commit()
    r = client.post(f"/api/studies/{sid}/points/1/campaign", json={"name": "scaled"}, headers=eng)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "cycle.time_scale", r.text
    assert (
        client.post(
            f"/api/studies/{sid}/points/0/campaign", json={"name": "scaled"}, headers=eng
        ).status_code
        == 404
    )


def test_a_test_campaigns_assessments_are_columns_with_their_units(client, login):
    eng = login(client, "engineer")
    doc = study_doc(space={"design": "list"})
    doc["study"]["campaign"] = "demo-test"
    doc["parameters"] = [{"key": PAYLOAD, "values": [0.0]}]
    sid = _create(client, eng, doc)["id"]
    measured = {"REQ-LT-01": 595.0, "REQ-FB-01": 0.022, "REQ-EN-01": 0.714, "REQ-AG-01": 0.0}
    with client.app.state.session_factory() as db:  # a judged point, as the manager writes it
        db.add(
            StudyPoint(
                study_id=sid,
                index=0,
                status="ok",
                error="",
                wall_s=3.5,
                verdict="pass",
                values={PAYLOAD: 0.0},
                figures={"shaft_torque_peak_Nm": 595.0},
                assessments={k: {"measured": v, "result": "pass"} for k, v in measured.items()},
            )
        )
        db.commit()
    res = client.get(f"/api/studies/{sid}/results", headers=eng).json()
    units = {c["name"]: c["unit"] for c in res["columns"]}
    assert units["a:REQ-LT-01"] == "N m"  # peak load torque
    assert units["a:REQ-FB-01"] == "s"  # the trip's delay after the fault
    assert units["a:REQ-AG-01"] == "%"  # HILS against simulation, % of range
    assert units["a:REQ-EN-01"] == "1"  # recovered / delivered energy
    assert units["r:REQ-LT-01"] is None
    row = res["rows"][0]
    assert row["verdict"] == "pass" and row["a:REQ-FB-01"] == 0.022 and row["r:REQ-FB-01"] == "pass"


def test_cancel_then_run_again_resumes_the_missing_points(client, login, monkeypatch):
    eng, viewer = login(client, "engineer"), login(client, "viewer")
    sid = _create(client, eng, study_doc(n=6))["id"]
    assert client.post(f"/api/studies/{sid}/cancel", headers=eng).status_code == 409
    fired: list[int] = []
    original = StudyManager._on_batch

    def cancel_after_the_first(self, job, results):  # the API's cancel, after one batch
        original(self, job, results)
        if not fired:
            fired.append(len(results))
            with self.session_factory() as db:
                self.cancel(db, db.get(StudyRow, job.study_id), None)

    monkeypatch.setattr(StudyManager, "_on_batch", cancel_after_the_first)
    assert client.post(f"/api/studies/{sid}/run", headers=eng).status_code == 202
    s = _wait(client, viewer, sid, ("cancelled", "completed", "failed"))
    assert s["state"] == "cancelled", s
    first = _db_points(client, sid)
    assert len(first) == 1 and s["progress"]["done"] == 1
    monkeypatch.setattr(StudyManager, "_on_batch", original)
    r = client.post(f"/api/studies/{sid}/run", json={"fresh": False}, headers=eng)
    assert r.status_code == 202, r.text
    s = _wait(client, viewer, sid, ("completed", "failed"))
    assert (
        s["state"] == "completed" and s["progress"]["resumed"] == 1 and s["progress"]["done"] == 6
    )
    assert _db_points(client, sid) == list(range(6))
    assert "study.cancel" in _actions(client)

    # the API's cancel while it runs (here: before its first point)
    r = client.post(f"/api/studies/{sid}/run", json={"fresh": True}, headers=eng)
    assert r.status_code == 202 and r.json()["state"] == "running"
    second = client.post(f"/api/studies/{sid}/run", headers=eng)
    assert second.status_code == 409 and "running" in second.json()["detail"]
    r = client.post(f"/api/studies/{sid}/cancel", headers=eng)
    assert r.status_code == 202 and r.json()["state"] == "cancelling", r.text
    s = _wait(client, viewer, sid, ("cancelled", "completed"))
    assert s["state"] == "cancelled" and len(_db_points(client, sid)) < 6


def test_studies_and_hils_runs_refuse_each_other(client, login, monkeypatch):
    use_fake_hils(monkeypatch)
    eng, op = login(client, "engineer"), login(client, "operator")
    sid = _create(client, eng)["id"]
    rm, sm = client.app.state.run_manager, client.app.state.study_manager
    fake = ActiveRun("fake-hils", "hils", None, Path("x"), "u", ThreadPoolExecutor(max_workers=1))
    rm.active[fake.run_id] = fake
    try:
        r = client.post(f"/api/studies/{sid}/run", headers=eng)
        assert r.status_code == 409 and "HILS run fake-hils" in r.json()["detail"], r.text
    finally:
        rm.active.pop(fake.run_id)
        fake.executor.shutdown()
    assert client.get(f"/api/studies/{sid}", headers=eng).json()["state"] == "idle"

    hils = campaign_ids(client, op)["demo-hils"]
    sm.job = StudyJob(sid, "sweep", None, None, False, embedded=True)  # type: ignore[arg-type]
    try:
        r = client.post(f"/api/campaigns/{hils}/runs", headers=op)
        assert r.status_code == 409 and "study 'sweep'" in r.json()["detail"], r.text
        sm.job.embedded = False  # on an external cluster: the bench is free
        r = client.post(f"/api/campaigns/{hils}/runs", headers=op)
        assert r.status_code == 201, r.text
    finally:
        sm.job = None
    run_id = r.json()["id"]
    client.post(f"/api/runs/{run_id}/stop", headers=op)
    wait_final(client, run_id, op)


def test_a_study_running_at_a_restart_is_interrupted(study_settings, login):
    with TestClient(create_app(study_settings)) as c:
        eng = login(c, "engineer")
        sid = _create(c, eng)["id"]
        with c.app.state.session_factory() as db:
            row = db.get(StudyRow, sid)
            row.state = "running"
            db.commit()
    with TestClient(create_app(study_settings)) as c:
        s = c.get(f"/api/studies/{sid}", headers=login(c, "viewer")).json()
        assert s["state"] == "interrupted" and s["ended_at"] is not None and s["error"]
        with c.app.state.session_factory() as db:
            n = db.scalar(
                select(func.count()).select_from(AuditLog).where(AuditLog.action == "study.recover")
            )
        assert n == 1


def test_demo_studies_are_seeded(study_settings, tmp_path, login):
    models = tmp_path / "models"
    shutil.copytree(DEFAULT_MODELS_DIR, models)
    (models / "studies").mkdir(exist_ok=True)
    for f in (models / "studies").glob("*.toml"):
        f.unlink()
    (models / "studies" / "demo-payload.toml").write_text(
        '[study]\nname = "demo-payload"\ncampaign = "demo-simulation"\n\n'
        '[space]\ndesign = "grid"\n\n'
        f'[[parameters]]\nkey = "{PAYLOAD}"\nvalues = [0.0, 1000.0]\n'
    )
    (models / "studies" / "broken.toml").write_text('[study]\nname = "broken"\n')
    settings = study_settings.model_copy(update={"models_dir": models})
    with TestClient(create_app(settings)) as c:
        studies = c.get("/api/studies", headers=login(c, "viewer")).json()
        assert [(s["name"], s["points"], s["created_by"]) for s in studies] == [
            ("demo-payload", 2, None)
        ]
    with TestClient(create_app(settings)) as c:
        assert len(c.get("/api/studies", headers=login(c, "viewer")).json()) == 1  # not twice


@pytest.mark.parametrize("mode", ["positive", "negative"])
def test_study_routes_never_answer_5xx(client, login, mode):
    from schemathesis import GenerationMode

    from .fuzz_support import fuzz, operations

    eng = login(client, "engineer")
    _create(client, eng)  # study 1 exists: the fuzzer reaches past the 404
    gen = GenerationMode.POSITIVE if mode == "positive" else GenerationMode.NEGATIVE
    skipped = {"/api/studies/{study_id}/run", "/api/studies/{study_id}/cancel"}  # a cluster each
    ops = operations(
        client.app,
        lambda op: (
            op.path.startswith(("/api/studies", "/api/study-parameters")) and op.path not in skipped
        ),
    )
    assert len(ops) >= 12
    failures = fuzz(client, ops, eng, gen)
    assert not failures, "\n\n".join(failures)
