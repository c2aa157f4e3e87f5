"""A simulation run against the measured reference of its imported cycle (GET
/api/runs/{id}/measured): the log is made from the model itself, its outputs late by a known
0.12 s and noisy, so the delay found and the differences left are known."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from fielddata_support import MAPPING, RPM, cycle_channels, models_copy, write_csv
from hils.app.core.settings import Settings
from hils.physics.model.cycle import default_models_dir, load_cycle
from hils.physics.model.machine import load_machine
from hils.physics.simulation import Simulation
from hils.physics.solver.newmark import NewmarkSettings
from hils.realtime.campaign import load_campaign

from .runs_support import wait_final

DELAY_S = 0.12
LOG_START_S = 3.0  # the log's clock at the cycle's t = 0
CYCLE_S = 8.0  # the first 8 s of the digging cycle: dig and the start of the swing
NOISE_STROKE_MM, NOISE_SPEED_RPM = 0.3, 3.0


@pytest.fixture
def app_settings(app_settings: Settings, tmp_path: Path) -> Settings:
    """The conftest's settings on a temporary copy of the models directory (imports write)."""
    return app_settings.model_copy(update={"models_dir": models_copy(tmp_path)})


def _model_log(path: Path) -> Path:
    """The digging cycle's inputs at 1 kHz and a simulation's outputs, late by DELAY_S."""
    cycle = load_cycle("digging-90deg")
    sim = Simulation(
        load_machine("excavator-20t", mode="simulation"), NewmarkSettings(1e-3), cycle=cycle
    )
    trace = sim.run(duration_s=CYCLE_S + 1.0)
    t_sim = trace["time_s"]
    t = np.arange(0.0, CYCLE_S + 0.5, 1e-3)
    ch = cycle_channels(cycle, t)
    rng = np.random.default_rng(3)
    late = np.clip(t - DELAY_S, 0.0, None)  # the machine at rest before t = 0
    ch["s_boom"] = 1000.0 * np.interp(late, t_sim, trace["boom_stroke_m"]) + rng.normal(
        0, NOISE_STROKE_MM, t.shape
    )
    speed = np.interp(late, t_sim, trace["motor_speed_rad_per_s"]) / RPM
    ch["n_motor"] = speed + rng.normal(0.0, NOISE_SPEED_RPM, t.shape)
    return write_csv(path, t + LOG_START_S, ch)


def test_a_run_against_the_measurement_of_its_cycle(client, login, tmp_path):
    eng, op, viewer = (login(client, r) for r in ("engineer", "operator", "viewer"))
    log = _model_log(tmp_path / "model-log.csv")
    up = client.post(
        "/api/cycle-imports",
        params={"filename": log.name},
        content=log.read_bytes(),
        headers={**eng, "Content-Type": "application/octet-stream"},
    ).json()
    mapping = copy.deepcopy(MAPPING)
    mapping["source"].update(start_s=LOG_START_S, end_s=LOG_START_S + CYCLE_S)
    mapping["outputs"]["motor_speed_rad_per_s"] = {"channel": "n_motor", "unit": "rpm"}
    r = client.post(
        f"/api/cycle-imports/{up['id']}/save",
        json={"name": "model-dig", "mapping": mapping},
        headers=eng,
    )
    assert r.status_code == 201, r.text
    doc = load_campaign(default_models_dir() / "campaigns" / "demo-simulation.toml").to_dict()
    doc["campaign"].update(name="model-dig-sim", cycle="model-dig")
    cid = client.post("/api/campaigns", json=doc, headers=eng).json()["id"]
    run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
    assert wait_final(client, run_id, op, timeout_s=300)["status"] == "completed"

    r = client.get(f"/api/runs/{run_id}/measured", params={"max_points": 400}, headers=viewer)
    assert r.status_code == 200, r.text
    m = r.json()
    assert m["cycle"] == "model-dig" and m["source_file"] == "model-log.csv"
    assert m["delay_signal"] == "motor_speed_rad_per_s"  # the larger range (rad/s vs m)
    assert m["delay_s"] == pytest.approx(DELAY_S, abs=0.002)  # a fifth of the 10 ms sample
    assert m["window_s"][0] == pytest.approx(0.0) and m["window_s"][1] == pytest.approx(
        CYCLE_S - m["delay_s"], abs=1e-6
    )
    by = {s["signal"]: s for s in m["signals"]}
    assert set(by) == {"boom_stroke_m", "motor_speed_rad_per_s"}
    stroke, speed = by["boom_stroke_m"], by["motor_speed_rad_per_s"]
    assert stroke["unit"] == "m" and speed["unit"] == "rad_per_s"
    # what is left is the noise, through the import's anti-aliasing filter (pass band ~0.08
    # of the log's 500 Hz Nyquist band: sigma x 0.28 = 0.085 mm and 0.089 rad/s), and the
    # run's inputs being the filtered cycle (the lever ramps' corners rounded)
    assert stroke["rms_difference"] < 1.5e-4 and stroke["rms_pct_of_range"] < 0.05
    assert stroke["reference_range"] == pytest.approx(0.378, abs=0.01)
    assert speed["rms_difference"] < 0.15 and speed["rms_pct_of_range"] < 0.15
    assert speed["max_pct_of_range"] < 0.5 and abs(speed["mean_difference"]) < 0.02
    assert len(m["time_s"]) == 400 and set(m["run"]) == set(m["measured"]) == set(by)

    one = client.get(
        f"/api/runs/{run_id}/measured", params={"signals": "boom_stroke_m"}, headers=viewer
    ).json()
    assert one["delay_signal"] == "boom_stroke_m" and one["delay_s"] == pytest.approx(
        DELAY_S, abs=0.01
    )
    bad = client.get(
        f"/api/runs/{run_id}/measured", params={"signals": "arm_stroke_m"}, headers=viewer
    )
    assert bad.status_code == 422 and bad.json()["detail"][0]["field"] == "signals"
    assert client.get("/api/runs/no-such-run/measured", headers=viewer).status_code == 404
    assert client.get(f"/api/runs/{run_id}/measured").status_code == 401


def test_a_run_of_a_cycle_without_reference_is_422_naming_the_run(client, login, monkeypatch):
    from .runs_support import campaign_ids, use_fake_hils, wait_live

    use_fake_hils(monkeypatch)
    op, viewer = login(client, "operator"), login(client, "viewer")
    cid = campaign_ids(client, op)["demo-hils"]
    run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
    wait_live(client, run_id, op, 0.5)  # a trace with rows (the stand-in's, no simulation)
    client.post(f"/api/runs/{run_id}/stop", headers=op)
    wait_final(client, run_id, op)
    r = client.get(f"/api/runs/{run_id}/measured", headers=viewer)
    assert r.status_code == 422
    (item,) = r.json()["detail"]
    assert item["field"] == "run_id"
    assert item["msg"] == "cycle 'digging-90deg' of this run has no measured reference"
