"""Calibrations in the console (routes/calibrations.py, hils.app.calibrations): roles; bad
documents answered 422 at their field; 409 beside a study and a HILS run (and a study and a
HILS start refused while one runs); a small calibration through to ``done`` on a 1-worker
LocalCluster with its result, overlay and machine version; a calibration left running at a
restart is interrupted.

The measured cycle is made here: the first 5 s of digging-90deg simulated at dt 10 ms with the
boom cylinder's Coulomb friction at 4000 N (the file says 3000 N), no noise, no delay; the
calibration fits that one parameter from the file's value."""

from __future__ import annotations

import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from hils.app.calibrations.calibration_manager import CalibrationJob
from hils.app.calibrations.calibration_table import CalibrationRow
from hils.app.core.settings import DEFAULT_MODELS_DIR
from hils.app.core.tables import AuditLog
from hils.app.main import create_app
from hils.app.runs.active_run import ActiveRun
from hils.app.studies.study_manager import StudyJob
from hils.calibration.evaluation import simulate_window
from hils.fielddata.reference import reference_path, write_reference
from hils.physics.model.cycle import load_cycle
from hils.realtime.campaign import Campaign

from .runs_support import campaign_ids, use_fake_hils, wait_final

CAL_S = 300.0  # a handful of simulations: seconds once the kernels are loaded
FRICTION = "cylinders.boom.coulomb_friction_N"
CYCLE = "api-log"
SIGNALS = ("boom_stroke_m", "boom_head_pressure_Pa")


def _measured_cycle(models: Path) -> None:
    src = load_cycle("digging-90deg", models)
    keep = src.time_s <= 5.0
    t = src.time_s[keep]
    header = "time_s," + ",".join(src.columns)
    rows = np.column_stack([t, src.values[keep]])
    np.savetxt(models / "cycles" / f"{CYCLE}.csv", rows, delimiter=",", header=header, comments="")
    c = Campaign("truth", "excavator-20t", CYCLE, mode="simulation", dt_s=0.01)
    truth = simulate_window(c, {FRICTION: 4000.0}, t, SIGNALS, models)
    assert truth["ok"], truth["error"]
    units = {"boom_stroke_m": "m", "boom_head_pressure_Pa": "Pa"}
    write_reference(reference_path(CYCLE, models), CYCLE, t, truth["signals"], units, "api.csv")


@pytest.fixture
def cal_settings(app_settings, tmp_path):
    models = tmp_path / "models"
    shutil.copytree(DEFAULT_MODELS_DIR, models)
    _measured_cycle(models)
    return app_settings.model_copy(update={"study_workers": 1, "models_dir": models})


@pytest.fixture
def client(cal_settings):
    with TestClient(create_app(cal_settings)) as c:
        yield c


def cal_doc(**head: Any) -> dict[str, Any]:
    return {
        "calibration": {
            "name": "api-fit", "machine": "excavator-20t", "cycle": CYCLE,
            "window_s": [0.5, 4.9], "dt_s": 0.01, "max_evaluations": 12, **head,
        },
        "parameters": [{"key": FRICTION, "min": 1000.0, "max": 8000.0}],
        "signals": [{"name": s} for s in SIGNALS],
    }  # fmt: skip


def _wait(client, headers, cid, timeout_s=CAL_S) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        c = client.get(f"/api/calibrations/{cid}", headers=headers).json()
        if (
            c["status"] not in ("queued", "running")
            and client.app.state.calibration_manager.job is None
        ):
            return c
        time.sleep(0.1)
    raise TimeoutError(f"calibration {cid} still {c['status']} after {timeout_s} s")


def _actions(client) -> list[str]:
    with client.app.state.session_factory() as db:
        return [a.action for a in db.scalars(select(AuditLog).order_by(AuditLog.id))]


def _fake_job(client) -> None:
    client.app.state.calibration_manager.job = CalibrationJob(99, "busy", None, {})  # type: ignore[arg-type]


def test_roles(client, login):
    assert client.get("/api/calibrations").status_code == 401
    assert client.get("/api/calibration-parameters?machine=excavator-20t").status_code == 401
    viewer = login(client, "viewer")
    r = client.post("/api/calibrations", json={"document": cal_doc()}, headers=viewer)
    assert r.status_code == 403
    assert client.post("/api/calibrations/1/cancel", headers=viewer).status_code == 403
    assert client.get("/api/calibrations", headers=viewer).json() == []
    assert client.get("/api/calibrations/1", headers=viewer).status_code == 404
    r = client.get("/api/calibration-parameters?machine=excavator-20t", headers=viewer)
    assert r.status_code == 200
    by_key = {p["key"]: p for p in r.json()}
    p = by_key[FRICTION]
    assert p["unit"] == "N" and p["value"] == 3000.0 and p["description"]
    loss = by_key["hydraulics.branches.boom_A_line.line.loss_coefficient"]
    assert loss["value"] == 3.0 and loss["unit"] == "1"
    r = client.get("/api/calibration-parameters?machine=nope", headers=viewer)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "machine"]


def _fields(r) -> dict[str, list[Any]]:
    assert r.status_code == 422, r.text
    return {d["field"]: d["loc"] for d in r.json()["detail"]}


def test_bad_documents_name_the_field(client, login):
    eng = login(client, "engineer")
    doc = cal_doc(dt_s=1.0, method="newton")
    doc["parameters"][0]["min"] = "low"
    doc["signals"].append({"name": "boom_stroke_m", "weight": -1})
    got = _fields(client.post("/api/calibrations", json={"document": doc}, headers=eng))
    assert got["document.calibration.dt_s"] == ["body", "document", "calibration", "dt_s"]
    assert "document.calibration.method" in got
    assert got["document.parameters[0].min"] == ["body", "document", "parameters", 0, "min"]
    assert got["document.signals[2].name"] == ["body", "document", "signals", 2, "name"]
    assert "document.signals[2].weight" in got

    doc = cal_doc(cycle="digging-90deg")  # a shipped cycle: no measured reference
    doc["parameters"][0]["min"] = -5.0
    doc["signals"][1]["name"] = "arm_stroke_m"
    r = client.post("/api/calibrations", json={"document": doc}, headers=eng)
    detail = {d["field"]: d["msg"] for d in r.json()["detail"]}
    assert r.status_code == 422
    assert detail["document.calibration.cycle"] == "cycle 'digging-90deg' has no measured reference"
    assert "declared minimum" in detail["document.parameters[0].min"]

    doc = cal_doc()
    doc["signals"][1]["name"] = "arm_stroke_m"  # not measured in this reference
    doc["parameters"][0]["key"] = "cylinders.boom.friction_N"
    got = _fields(client.post("/api/calibrations", json={"document": doc}, headers=eng))
    assert set(got) == {"document.signals[1].name", "document.parameters[0].key"}
    assert client.get("/api/calibrations", headers=eng).json() == []


def test_refused_beside_a_study_or_a_hils_run(client, login, monkeypatch):
    use_fake_hils(monkeypatch)
    eng, op = login(client, "engineer"), login(client, "operator")
    sm, rm = client.app.state.study_manager, client.app.state.run_manager
    sm.job = StudyJob(7, "sweep", None, None, False, embedded=True)  # type: ignore[arg-type]
    try:
        r = client.post("/api/calibrations", json={"document": cal_doc()}, headers=eng)
        assert r.status_code == 409, r.text
        d = r.json()["detail"][0]
        assert d["field"] == "calibration" and "study 'sweep'" in d["msg"]
    finally:
        sm.job = None
    fake = ActiveRun("fake-hils", "hils", None, Path("x"), "u", ThreadPoolExecutor(max_workers=1))
    rm.active[fake.run_id] = fake
    try:
        r = client.post("/api/calibrations", json={"document": cal_doc()}, headers=eng)
        assert r.status_code == 409 and "HILS run fake-hils" in r.json()["detail"][0]["msg"]
    finally:
        rm.active.pop(fake.run_id)
        fake.executor.shutdown()
    assert client.get("/api/calibrations", headers=eng).json() == []

    _fake_job(client)  # a calibration runs: another one and a HILS start are refused
    try:
        r = client.post("/api/calibrations", json={"document": cal_doc()}, headers=eng)
        assert r.status_code == 409 and "one at a time" in r.json()["detail"][0]["msg"]
        hils = campaign_ids(client, op)["demo-hils"]
        r = client.post(f"/api/campaigns/{hils}/runs", headers=op)
        assert r.status_code == 409 and "calibration 'busy'" in r.json()["detail"], r.text
        sid = client.get("/api/studies", headers=eng).json()[0]["id"]  # a seeded demo study
        r = client.post(f"/api/studies/{sid}/run", headers=eng)
        assert r.status_code == 409 and "calibration 'busy'" in r.text, r.text
    finally:
        client.app.state.calibration_manager.job = None
    r = client.post(f"/api/campaigns/{hils}/runs", headers=op)
    assert r.status_code == 201, r.text
    client.post(f"/api/runs/{r.json()['id']}/stop", headers=op)
    wait_final(client, r.json()["id"], op)


def test_a_calibration_runs_to_done_with_its_overlay_and_machine(client, login, cal_settings):
    eng, viewer = login(client, "engineer"), login(client, "viewer")
    r = client.post("/api/calibrations", json={"document": cal_doc()}, headers=eng)
    assert r.status_code == 202, r.text
    cid = r.json()["id"]
    assert r.json()["status"] in ("queued", "running") and r.json()["result"] is None
    early = client.get(f"/api/calibrations/{cid}/overlay", headers=viewer)
    if early.status_code == 409:  # (a fast machine may already be done)
        assert early.json()["detail"][0]["field"] == "id"
    c = _wait(client, viewer, cid)
    assert c["status"] == "done", c
    res = c["result"]
    (p,) = res["parameters"]
    assert p["initial"] == 3000.0 and p["fitted"] == pytest.approx(4000.0, rel=0.01), p
    assert p["ci_low"] <= p["fitted"] <= p["ci_high"] and not p["at_bound"]
    assert res["delay_s"] == pytest.approx(0.0, abs=0.011)
    assert res["cost_after"] < 0.01 * res["cost_before"]
    assert {s["signal"] for s in res["signals"]} == set(SIGNALS)
    assert 2 <= res["evaluations"] <= 12 and c["progress"]["evaluations"] == res["evaluations"]
    assert res["correlation"] == [[pytest.approx(1.0)]]
    new = cal_settings.models_dir / "machines" / res["machine_written"]
    text = (new / "machine.toml").read_text()
    assert "fitted to api.csv (cycle api-log)" in text
    assert c["machine"] == "excavator-20t" and c["cycle"] == CYCLE and c["ended_at"]

    o = client.get(f"/api/calibrations/{cid}/overlay?max_points=100", headers=viewer).json()
    assert 50 <= len(o["time_s"]) <= 100 and o["units"]["boom_head_pressure_Pa"] == "Pa"
    for part in ("measured", "before", "after"):
        assert set(o[part]) == set(SIGNALS) and len(o[part]["boom_stroke_m"]) == len(o["time_s"])
    m, a = np.array(o["measured"]["boom_stroke_m"]), np.array(o["after"]["boom_stroke_m"])
    b = np.array(o["before"]["boom_stroke_m"])
    assert np.abs(a - m).max() < np.abs(b - m).max()

    listed = client.get("/api/calibrations", headers=viewer).json()
    assert [x["id"] for x in listed] == [cid] and listed[0]["status"] == "done"
    assert client.post(f"/api/calibrations/{cid}/cancel", headers=eng).status_code == 409
    actions = _actions(client)
    assert "calibration.start" in actions and "calibration.end" in actions


def test_cancel_and_a_restart_interrupts(cal_settings, login):
    with TestClient(create_app(cal_settings)) as c:
        eng = login(c, "engineer")
        r = c.post("/api/calibrations", json={"document": cal_doc()}, headers=eng)
        cid = r.json()["id"]
        r = c.post(f"/api/calibrations/{cid}/cancel", headers=eng)
        assert r.status_code in (202, 409), r.text  # 409: it was already over
        got = _wait(c, eng, cid)
        assert got["status"] in ("cancelled", "done"), got
        if r.status_code == 202:
            assert got["status"] == "cancelled" and "calibration.cancel" in _actions(c)
        with c.app.state.session_factory() as db:
            row = db.get(CalibrationRow, cid)
            row.status = "running"
            db.commit()
    with TestClient(create_app(cal_settings)) as c:
        got = c.get(f"/api/calibrations/{cid}", headers=login(c, "viewer")).json()
        assert got["status"] == "interrupted" and got["ended_at"] and got["error"]
        with c.app.state.session_factory() as db:
            q = select(func.count()).select_from(AuditLog)
            n = db.scalar(q.where(AuditLog.action == "calibration.recover"))
        assert n == 1
