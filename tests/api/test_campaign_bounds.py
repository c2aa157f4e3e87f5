"""Campaign validation reports every mistake in one 422 (each at its field, naming the bound);
the declared bounds and defaults the campaign form shows; the second shipped cycle."""

from __future__ import annotations

import pytest

from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign

from .runs_support import wait_final

CAMPAIGNS_DIR = default_models_dir() / "campaigns"
PAYLOAD = "linkage.bucket.payload_mass_kg"


def _doc(name: str, file: str = "demo-hils.toml") -> dict:
    doc = load_campaign(CAMPAIGNS_DIR / file).to_dict()
    doc["campaign"]["name"] = name
    return doc


def _details(r) -> dict[str, dict]:
    assert r.status_code == 422, r.text
    return {d["field"]: d for d in r.json()["detail"]}


def test_every_mistake_is_reported_in_one_422(client, login):
    """Five mistakes in three sections, found by three different checks (structure, machine
    declarations, supervisor rules): one request, one item each, in the existing format."""
    doc = _doc("many-mistakes")
    doc["campaign"]["repetitions"] = 0
    doc["solver"]["dt_s"] = 5.0
    doc["machine_overrides"] = {PAYLOAD: 1e12, "motor.rotor_inertia_kg_m2": 0.2}
    doc["limits"]["shaft_torque"]["warn_Nm"] = 750.0  # above its trip level 720
    doc["limits"]["stop_ramp_Nm_per_s"] = 1000.0  # a stop too slow for the bench
    r = client.post("/api/campaigns", json=doc, headers=login(client, "engineer"))
    d = _details(r)
    assert set(d) == {
        "campaign.repetitions",
        "solver.dt_s",
        f"machine_overrides.{PAYLOAD}",
        "limits.shaft_torque.warn_Nm",
        "limits.stop_ramp_Nm_per_s",
    }, d
    assert "must be between 1 and 1000" in d["campaign.repetitions"]["msg"]
    assert "between 0.0005 and 0.005 s in hils mode" in d["solver.dt_s"]["msg"]
    assert d[f"machine_overrides.{PAYLOAD}"]["loc"] == ["body", "machine_overrides", PAYLOAD]
    assert "below trip_Nm 720" in d["limits.shaft_torque.warn_Nm"]["msg"]
    assert "24666.7" in d["limits.stop_ramp_Nm_per_s"]["msg"]
    assert d["limits.stop_ramp_Nm_per_s"]["loc"] == ["body", "limits", "stop_ramp_Nm_per_s"]
    assert all(x["type"] == "value_error" for x in d.values())
    # nothing was stored
    names = [
        c["name"] for c in client.get("/api/campaigns", headers=login(client, "viewer")).json()
    ]
    assert "many-mistakes" not in names


def test_a_payload_of_1e12_kg_is_refused_naming_the_field_and_the_range(client, login):
    eng = login(client, "engineer")
    doc = _doc("payload", "demo-simulation.toml")
    doc["machine_overrides"] = {PAYLOAD: 1e12}
    d = _details(client.post("/api/campaigns", json=doc, headers=eng))
    assert list(d) == [f"machine_overrides.{PAYLOAD}"]
    assert d[f"machine_overrides.{PAYLOAD}"]["msg"] == "must be >= 0 and <= 5000 kg (got 1e+12)"
    doc["machine_overrides"] = {PAYLOAD: 2400.0}  # a full bucket of wet clay
    r = client.post("/api/campaigns", json=doc, headers=eng)
    assert r.status_code == 201, r.text


def test_one_error_per_field_and_a_bad_name_does_not_hide_the_rest(client, login):
    doc = _doc("x")
    doc["campaign"]["machine"] = "../machines/excavator-20t"  # never used as a path
    doc["campaign"]["repetitions"] = 5000
    doc["limits"]["motor_speed"]["trip_rad_per_s"] = 300.0
    d = _details(client.post("/api/campaigns", json=doc, headers=login(client, "engineer")))
    assert set(d) == {
        "campaign.machine",
        "campaign.repetitions",
        "limits.motor_speed.trip_rad_per_s",
    }
    assert (
        len(
            client.post("/api/campaigns", json=doc, headers=login(client, "engineer")).json()[
                "detail"
            ]
        )
        == 3
    )
    assert "bench rating 230 rad/s" in d["limits.motor_speed.trip_rad_per_s"]["msg"]


def test_field_bounds_are_declared_with_unit_default_and_reason(client, login):
    r = client.get("/api/campaigns/field-bounds", headers=login(client, "viewer"))
    assert r.status_code == 200, r.text
    by = {(b["path"], b["mode"]): b for b in r.json()}
    reps = by[("campaign.repetitions", None)]
    assert (reps["min"], reps["max"], reps["default"], reps["integer"]) == (1, 1000, 1, True)
    assert reps["reason"]
    assert (by[("solver.dt_s", "hils")]["min"], by[("solver.dt_s", "hils")]["max"]) == (5e-4, 5e-3)
    assert by[("solver.dt_s", "simulation")]["max"] == 0.02
    assert by[("bench.delay_compensation_s", None)]["unit"] == "s"
    assert client.get("/api/campaigns/field-bounds").status_code == 401


def test_benches_report_the_limit_defaults_and_their_bounds(client, login):
    benches = {
        b["name"]: b for b in client.get("/api/benches", headers=login(client, "viewer")).json()
    }
    fields = {f["path"]: f for f in benches["virtual-bench"]["limit_fields"]}
    trip = fields["limits.motor_speed.trip_rad_per_s"]
    assert (trip["default"], trip["max"], trip["unit"]) == (225.0, 230.0, "rad/s")
    assert fields["limits.shaft_torque.trip_Nm"]["max"] == 800.0
    assert fields["limits.torque_limit_Nm"]["default"] == 740.0
    ramp = fields["limits.stop_ramp_Nm_per_s"]
    assert ramp["default"] == 50_000.0 and ramp["min"] == pytest.approx(740.0 / 0.030)
    assert fields["limits.speed_error.persistence_s"]["max"] == 1.0
    hyst = fields["limits.shaft_torque.hysteresis_Nm"]
    assert (hyst["default"], hyst["min"], hyst["unit"]) == (0.0, 0.0, "N m")
    assert len(fields) == 21  # 4 limits x (warn, trip, persistence, hysteresis) + 5 scalars


def test_the_truck_loading_cycle_is_listed_and_previewed(client, login):
    v = login(client, "viewer")
    cycles = {c["name"]: c for c in client.get("/api/cycles", headers=v).json()}
    assert set(cycles) == {"digging-90deg", "digging-90deg-13t", "truck-loading-180deg"}
    truck = cycles["truck-loading-180deg"]
    assert truck["duration_s"] == 23.0 and truck["rows"] == 2301
    assert truck["swing_angle_deg"] == pytest.approx(180.0, abs=1e-3)
    assert truck["peak_motor_speed_rad_per_s"] == pytest.approx(150 * 3.14159265 / 4, rel=1e-6)
    assert cycles["digging-90deg"]["swing_angle_deg"] == pytest.approx(90.0, abs=1e-3)
    detail = client.get("/api/cycles/truck-loading-180deg", headers=v).json()
    assert [p["name"] for p in detail["phases"]] == [
        "dig",
        "lift and swing to the truck",
        "dump",
        "swing back and lower",
    ]
    prev = client.get("/api/cycles/truck-loading-180deg/preview?max_points=200", headers=v).json()
    assert prev["method"] == "minmax" and len(prev["time_s"]) == 200
    assert max(prev["columns"]["motor_speed_target_rad_per_s"]) == pytest.approx(117.81, abs=0.01)


def test_a_simulation_campaign_on_the_truck_loading_cycle_completes(client, login):
    eng = login(client, "engineer")
    doc = _doc("truck-sim", "demo-simulation.toml")
    doc["campaign"]["cycle"] = "truck-loading-180deg"
    r = client.post("/api/campaigns", json=doc, headers=eng)
    assert r.status_code == 201, r.text
    run = client.post(f"/api/campaigns/{r.json()['id']}/runs", headers=eng)
    assert run.status_code == 201, run.text
    rec = wait_final(client, run.json()["id"], eng, timeout_s=180.0)
    assert rec["status"] == "completed", rec["cause"]
    assert rec["statistics"]["rows"] >= 23_000
    assert rec["document"]["campaign"]["cycle"] == "truck-loading-180deg"
    # inside the HILS limits of virtual-bench with margin: 436 N m / 118 rad/s measured
    stats = rec["statistics"]
    assert stats["duration_s"] == pytest.approx(23.0, abs=0.01)
    assert stats["peak_abs_shaft_torque_Nm"] < 620.0  # the shaft-torque warning level
    assert stats["peak_abs_motor_speed_rad_per_s"] < 209.44  # the motor's 2,000 rpm
