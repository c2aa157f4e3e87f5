"""A test sequence in the offline loop (simulation mode of ``hils test``): each fault kind's
trip and its timing, a sensor offset, a payload written mid-run, and the verdicts of the
evaluation (a bound tightened fails exactly that assessment, with the value measured)."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hils.assessment.test_runner import judge, run_test
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import parse_campaign
from hils.realtime.offline_loop import run_offline_test

FEEDBACK_TIMEOUT_S = 0.020  # models/benches/virtual-bench.toml feedback_timeout_s
DT_S = 0.001
PAYLOAD = "linkage.bucket.payload_mass_kg"


def campaign_doc(fault: dict[str, Any] | None = None, **extra: Any) -> dict[str, Any]:
    """A short test: hold 0.3 s, swing up to 100 rad/s and back, then (optionally) a fault."""
    steps: list[dict[str, Any]] = [
        {"name": "rest", "kind": "hold", "duration_s": 0.3},
        {"name": "swing", "kind": "speed_profile",
         "points": [[0.0, 0.0], [1.5, 100.0], [2.0, 100.0], [3.5, 0.0]]},
    ]  # fmt: skip
    if fault is not None:
        steps.append({"name": "fault", "kind": "fault", "duration_s": 0.3, **fault})
    d: dict[str, Any] = {
        "campaign": {"name": "short-test", "mode": "simulation", "machine": "excavator-20t",
                     "cycle": "digging-90deg"},
        "solver": {"dt_s": DT_S},
        "bench": {"name": "virtual-bench"},
        "sequence": {"settable": [PAYLOAD]},
        "steps": steps,
    }  # fmt: skip
    d.update(extra)
    return d


def run(d: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, Any], list]:
    return run_offline_test(parse_campaign(d), None)


def step_rows(tr: dict[str, np.ndarray], i: int) -> np.ndarray:
    return np.flatnonzero(tr["step_index"] == i)


def fault_start_s(tr: dict[str, np.ndarray], i: int) -> float:
    r = step_rows(tr, i)[0]
    return float(tr["time_s"][r] - tr["step_time_s"][r])


@pytest.mark.parametrize("fault", ["feedback_loss", "freeze_counter"])
def test_no_feedback_trips_after_the_watchdog_timeout(fault: str) -> None:
    tr, st, ev = run(campaign_doc({"fault": fault}))
    assert st["state"] == "faulted" and st["first_trip"]["limit_name"] == "feedback_timeout"
    delay = st["first_trip"]["t_s"] - fault_start_s(tr, 2)
    # the age grows 1 ms a period from the fault's first period; the trip is the first period
    # with age > 20 ms, stamped after that period's plant step: 21-22 ms after the start
    assert FEEDBACK_TIMEOUT_S < delay <= FEEDBACK_TIMEOUT_S + 2.5 * DT_S, delay
    assert st["sequence"]["outcomes"] == ["completed", "completed", "stopped"]
    assert any(e[1] == "fault" and f"{fault} injected" in e[2] for e in ev)
    rejected = tr["can_rx_rejected"][-1]
    assert (rejected > 0) == (fault == "freeze_counter")


@pytest.mark.parametrize(
    ("fault", "cause"), [("inverter_fault", "inverter fault"), ("dyno_fault", "dynamometer fault")]
)
def test_a_drive_fault_trips_with_its_cause_at_once(fault: str, cause: str) -> None:
    tr, st, _ = run(campaign_doc({"fault": fault}))
    assert st["first_trip"]["cause"] == cause
    assert st["first_trip"]["t_s"] - fault_start_s(tr, 2) <= 2 * DT_S + 1e-9


def test_a_speed_offset_shifts_what_the_plant_measures_and_nothing_trips() -> None:
    tr, st, _ = run(campaign_doc({"fault": "speed_offset", "value": 5.0}))
    assert st["state"] == "stopped" and st["first_trip"] is None
    first = step_rows(tr, 2)[0]
    w = tr["speed_measured_rad_per_s"]
    # the reading jumps by the offset at the step's first period (the shaft has not moved yet:
    # resolver noise 0.02 rad/s); then the plant, dragged 5 rad/s, loads the drive (physics)
    assert w[first] - w[first - 1] == pytest.approx(5.0, abs=0.2)
    assert abs(w[step_rows(tr, 0)].mean()) < 0.2


def test_a_payload_written_mid_run_loads_the_boom_cylinder() -> None:
    d = campaign_doc()
    d["steps"] = [
        {"name": "empty", "kind": "hold", "duration_s": 0.5},
        {"name": "load", "kind": "set_parameter", "parameter": PAYLOAD, "value": 2000.0},
        {"name": "loaded", "kind": "hold", "duration_s": 1.5},
    ]
    tr, st, ev = run(d)
    p = tr["boom_head_pressure_Pa"]
    empty, loaded = p[step_rows(tr, 0)][-50:].mean(), p[step_rows(tr, 2)][-50:].mean()
    # 2 t in the bucket at ~8 m reach adds tens of bar to the boom's holding pressure
    assert loaded - empty > 1.0e6, (empty, loaded)
    assert any(e[1] == "parameter" and PAYLOAD in e[2] for e in ev)


ASSESSMENTS = [
    {"id": "R-PEAK", "kind": "statistic", "step": "swing", "signal": "shaft_torque_Nm",
     "statistic": "max_abs", "limit": "shaft_torque.warn"},
    {"id": "R-SPEED", "kind": "statistic", "step": "swing", "signal": "motor_speed_rad_per_s",
     "statistic": "max", "min": 95.0, "max": 105.0},
    {"id": "R-TRIP", "kind": "event", "step": "fault", "expect": "trip",
     "cause": "feedback_timeout", "within_s": 0.040},
    {"id": "R-AGREE", "kind": "reference", "step": "swing", "signal": "shaft_torque_Nm",
     "max": 2.5},
]  # fmt: skip


def test_verdicts_and_a_tightened_bound_fails_exactly_that_assessment(tmp_path: Path) -> None:
    d = campaign_doc({"fault": "feedback_loss"}, assessments=copy.deepcopy(ASSESSMENTS))
    c = parse_campaign(d)
    out = run_test(c, "simulation", tmp_path / "run")
    r = out.result
    assert r["verdict"] == "pass", [(a["id"], a["result"], a["message"]) for a in r["assessments"]]
    by_id = {a["id"]: a for a in r["assessments"]}
    assert by_id["R-SPEED"]["measured"] == pytest.approx(100.0, abs=2.0)
    assert by_id["R-PEAK"]["bound"] == {"max": 620.0}  # the campaign's default warn level
    assert 0.020 < by_id["R-TRIP"]["measured"] <= 0.0225
    assert by_id["R-AGREE"]["measured"] == 0.0  # simulation mode: its own reference
    assert json.loads((tmp_path / "run" / "test-result.json").read_text())["verdict"] == "pass"
    # the same run judged with R-SPEED's upper bound below what was measured
    d2 = copy.deepcopy(d)
    d2["assessments"][1]["max"] = 99.0
    tight = judge(parse_campaign(d2), tmp_path / "run", {"simulation": tmp_path / "run"})
    res = {a["id"]: a["result"] for a in tight.result["assessments"]}
    assert tight.result["verdict"] == "fail"
    assert res == {"R-PEAK": "pass", "R-SPEED": "fail", "R-TRIP": "pass", "R-AGREE": "pass"}
    failed = next(a for a in tight.result["assessments"] if a["id"] == "R-SPEED")
    assert failed["measured"] == pytest.approx(by_id["R-SPEED"]["measured"])
    assert failed["margin"] == pytest.approx(99.0 - failed["measured"])


def test_an_unexpected_trip_fails_the_run_and_later_steps_are_errors(tmp_path: Path) -> None:
    d = campaign_doc({"fault": "inverter_fault"}, assessments=copy.deepcopy(ASSESSMENTS[:3]))
    d["steps"].append({"name": "after", "kind": "hold", "duration_s": 0.2})
    d["assessments"].append(
        {
            "id": "R-AFTER",
            "kind": "statistic",
            "step": "after",
            "signal": "shaft_torque_Nm",
            "statistic": "max",
            "max": 1e6,
        }
    )
    r = run_test(parse_campaign(d), "simulation", tmp_path).result
    res = {a["id"]: a["result"] for a in r["assessments"]}
    assert res["R-TRIP"] == "fail"  # an inverter fault is not a feedback timeout
    assert res["R-AFTER"] == "error" and res["run:no-unexpected-trip"] == "fail"
    assert r["verdict"] == "error"


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hils", "test", *args], cwd=cwd, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip


def _write_toml(path: Path, d: dict[str, Any]) -> Path:
    import tomli_w

    path.write_text(tomli_w.dumps(d))
    return path


def test_a_json_campaign_file_is_read_like_its_toml(tmp_path: Path) -> None:
    from hils.realtime.campaign import load_campaign

    d = campaign_doc(assessments=copy.deepcopy(ASSESSMENTS[:2]))
    (tmp_path / "c.json").write_text(json.dumps(d))
    assert load_campaign(tmp_path / "c.json") == load_campaign(_write_toml(tmp_path / "c.toml", d))


def test_hils_test_exit_codes_junit_and_report_dir(tmp_path: Path) -> None:
    d = campaign_doc(assessments=copy.deepcopy(ASSESSMENTS[:2]))
    ok = _write_toml(tmp_path / "ok.toml", d)
    r = _cli(str(ok), "--out", str(tmp_path / "r1"), "--junit", str(tmp_path / "j" / "ok.xml"),
             "--report", str(tmp_path / "rep"), cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert "verdict PASS" in r.stdout
    assert (tmp_path / "j" / "ok.xml").read_text().startswith("<?xml")
    assert {p.name for p in (tmp_path / "rep").iterdir()} >= {
        "test-report.html",
        "test-result.json",
    }
    d["assessments"][1].update(min=40.0, max=50.0)
    bad = _write_toml(tmp_path / "bad.toml", d)
    r = _cli(str(bad), "--out", str(tmp_path / "r2"), cwd=tmp_path)
    assert r.returncode == 1 and "FAIL  R-SPEED" in r.stdout, r.stdout
    plain = default_models_dir() / "campaigns" / "demo-simulation.toml"
    r = _cli(str(plain), cwd=tmp_path)
    assert r.returncode == 2 and "not a test" in r.stderr


def test_the_demo_test_campaign_is_valid_toml_with_requirement_ids() -> None:
    doc = tomllib.loads((default_models_dir() / "campaigns" / "demo-test.toml").read_text())
    ids = [a["id"] for a in doc["assessments"]]
    assert len(ids) == len(set(ids)) and all(i.startswith("REQ-") for i in ids)
