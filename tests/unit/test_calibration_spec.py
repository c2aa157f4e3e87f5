"""The calibration document (hils.calibration.calibration_spec, calibration_check): defaults,
every structural error at its dotted path in one go, the names checked against the model
files (declared keys and ranges, a cycle's measured reference, its signals, the window)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hils.calibration.calibration_check import check_calibration, file_value, machine_parameters
from hils.calibration.calibration_spec import parse_calibration
from hils.fielddata.reference import reference_path, write_reference
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign_errors import CampaignError

FRICTION = "cylinders.boom.coulomb_friction_N"
LOSS = "hydraulics.branches.boom_A_line.line.loss_coefficient"


def doc(**head: Any) -> dict[str, Any]:
    return {
        "calibration": {"name": "c1", "machine": "excavator-20t", "cycle": "log", **head},
        "parameters": [{"key": FRICTION, "min": 500.0, "max": 8000.0}, {"key": LOSS}],
        "signals": [{"name": "boom_stroke_m"}, {"name": "shaft_torque_Nm", "weight": 2.0}],
    }


def errors(d: Any, models: Path | None = None) -> dict[str, str]:
    with pytest.raises(CampaignError) as exc:
        cal = parse_calibration(d)
        check_calibration(cal, models)
    errs = getattr(exc.value, "errors", [exc.value])
    return {e.field: e.reason for e in errs}


def test_defaults_and_round_trip():
    cal = parse_calibration(doc())
    assert cal.method == "least_squares" and cal.dt_s == 0.002 and cal.max_evaluations == 200
    assert cal.delay_s is None and cal.window_s is None and cal.write_machine
    assert cal.signals[1].weight == 2.0 and cal.parameters[1].minimum is None
    again = parse_calibration(cal.to_dict())
    assert again == cal
    assert parse_calibration(doc(delay=0.1, window_s=[1, 2])).delay_s == 0.1


def test_every_structural_error_at_its_path():
    d = doc(dt_s=0.5, method="newton", max_evaluations=1, delay="late", window_s=[3, 1], x=1)
    d["parameters"][0].update(min=9000.0, initial="a")
    d["parameters"][1] = {"key": FRICTION, "step": 1}
    d["signals"].append({"name": "2bad", "weight": 0})
    got = errors(d)
    assert set(got) >= {
        "calibration.dt_s",
        "calibration.method",
        "calibration.max_evaluations",
        "calibration.delay",
        "calibration.window_s",
        "calibration.x",
        "parameters[0].max",
        "parameters[0].initial",
        "parameters[1].key",
        "parameters[1].step",
        "signals[2].name",
        "signals[2].weight",
    }, got
    assert "fitted twice" in got["parameters[1].key"]
    assert set(errors({"calibration": {}})) >= {
        "calibration.name",
        "calibration.machine",
        "calibration.cycle",
        "parameters",
        "signals",
    }


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("models")
    shipped = default_models_dir()
    shutil.copytree(shipped / "machines" / "excavator-20t", root / "machines" / "excavator-20t")
    (root / "cycles").mkdir()
    t = np.arange(0.0, 4.0 + 1e-9, 0.01)
    rows = np.column_stack([t, np.zeros((len(t), 4))])
    header = "time_s,boom_pilot_Pa,arm_pilot_Pa,bucket_pilot_Pa,motor_speed_target_rad_per_s"
    np.savetxt(root / "cycles" / "log.csv", rows, delimiter=",", header=header, comments="")
    np.savetxt(root / "cycles" / "bare.csv", rows, delimiter=",", header=header, comments="")
    cols = {"boom_stroke_m": 0.9 + 0.1 * np.sin(t), "shaft_torque_Nm": np.cos(t)}
    cols["boom_stroke_m"][5] = np.nan
    cols["flat_Pa"] = np.ones_like(t)
    units = {"boom_stroke_m": "m", "shaft_torque_Nm": "Nm", "flat_Pa": "Pa"}
    write_reference(reference_path("log", root), "log", t, cols, units, "log.mf4")
    return root


def test_checked_against_the_model_files(models):
    checked = check_calibration(parse_calibration(doc()), models)
    f, loss = checked.parameters
    assert (f.unit, f.lower, f.upper, f.initial) == ("N", 500.0, 8000.0, 3000.0)
    assert loss.unit == "1" and loss.initial == 3.0 and loss.lower == 0.0 and loss.upper > 3.0
    assert checked.window_s == (0.0, 4.0)
    assert f.unscaled(f.scaled(1234.5)) == pytest.approx(1234.5)
    c = checked.campaign()
    assert c.mode == "simulation" and c.machine == "excavator-20t" and c.dt_s == 0.002


def test_names_checked_every_error_at_once(models):
    d = doc(window_s=[2.0, 9.0])
    d["parameters"][0].update(min=-1.0, max=1e9, initial=2e9)
    d["parameters"][1]["key"] = "cylinders.boom.nope_N"
    d["signals"] = [{"name": "arm_stroke_m"}, {"name": "flat_Pa"}]
    got = errors(d, models)
    assert "declared minimum" in got["parameters[0].min"]
    assert "declared maximum" in got["parameters[0].max"]
    assert "parameters[0].initial" in got
    assert "not a declared key" in got["parameters[1].key"]
    assert "within the reference" in got["calibration.window_s"]
    assert "not in the reference" in got["signals[0].name"]
    assert "constant" in got["signals[1].name"] or "not a signal" in got["signals[1].name"]
    got = errors(doc(cycle="bare"), models)
    assert got == {"calibration.cycle": "cycle 'bare' has no measured reference"}
    unbounded = doc()
    unbounded["parameters"] = [{"key": "cylinders.boom.stop_stiffness_N_per_m"}]
    params = {p["key"]: p for p in machine_parameters("excavator-20t", models)}
    if params["cylinders.boom.stop_stiffness_N_per_m"]["max"] is None:
        assert "parameters[0].max" in errors(unbounded, models)


def test_file_value_and_catalog(models):
    assert file_value({"a": {"b": 2}}, "a.b") == 2.0 and file_value({"a": {}}, "a.b") is None
    params = {p["key"]: p for p in machine_parameters("excavator-20t", models)}
    assert params[FRICTION]["value"] == 3000.0 and params[LOSS]["value"] == 3.0
