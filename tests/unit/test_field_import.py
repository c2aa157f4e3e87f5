"""Importing a measured log as a duty cycle (hils.fielddata): the mapping's errors, each at its
path naming the channel and the time; the files written, their provenance, and the cycle
loaded and run like any other."""

from __future__ import annotations

import copy
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from fielddata_support import MAPPING, RPM, cycle_channels, write_csv
from hils.fielddata.cycle_files import CYCLE_NAME_RE, CycleExists, CycleNameError
from hils.fielddata.importer import import_log, preview_import
from hils.fielddata.mapping import MappingError, parse_mapping
from hils.fielddata.reference import load_reference
from hils.physics.model.cycle import default_models_dir, load_cycle
from hils.realtime.campaign import NAME_RE


@pytest.fixture
def models(tmp_path: Path) -> Path:
    d = tmp_path / "models"
    shutil.copytree(
        default_models_dir() / "machines" / "excavator-20t", d / "machines" / "excavator-20t"
    )
    shutil.copytree(
        default_models_dir() / "cycles", d / "cycles", ignore=shutil.ignore_patterns("*.py")
    )
    return d


@pytest.fixture
def digging(models: Path):
    return load_cycle("digging-90deg", models)


def _log(tmp_path: Path, digging, rate_hz: float = 100.0, t0: float = 5.0, edit=None) -> Path:
    t = np.arange(0.0, 16.0, 1.0 / rate_hz)
    ch = cycle_channels(digging, t)
    ch["s_boom"] = 1000.0 * (0.9 + 0.1 * np.sin(t))
    if edit:
        edit(t + t0, ch)
    return write_csv(tmp_path / "log.csv", t + t0, ch)


def _issues(log: Path, mapping: dict, models: Path) -> dict[str, str]:
    with pytest.raises(MappingError) as exc:
        preview_import(log, mapping, models)
    return {i.dotted: i.message for i in exc.value.issues}


def test_the_cycle_name_rule_is_the_model_files_without_the_dot():
    assert CYCLE_NAME_RE.pattern == NAME_RE.pattern.replace("_.-", "_-")


def test_structure_errors_all_at_once_at_their_paths():
    bad = copy.deepcopy(MAPPING)
    bad["source"]["time_unit"] = "bar"
    bad["resample"]["gaps"] = "ignore"
    bad["resample"]["sample_period_s"] = 0.0
    bad["inputs"]["arm_pilot_Pa"]["unit"] = "furlong"
    bad["inputs"]["bucket_pilot_Pa"]["unit"] = "rpm"
    del bad["inputs"]["motor_speed_target_rad_per_s"]
    bad["outputs"]["boom_stroke_m"]["unit"] = "bar"
    bad["extra"] = {}
    with pytest.raises(MappingError) as exc:
        parse_mapping(bad)
    got = {i.dotted: i.message for i in exc.value.issues}
    assert got["source.time_unit"] == "unit 'bar' is a pressure, the time needs s"
    assert got["resample.gaps"] == "must be one of refuse, bridge (got 'ignore')"
    assert got["resample.sample_period_s"] == "must be between 0.0001 and 1 (got 0)"
    assert got["inputs.arm_pilot_Pa.unit"].startswith("unknown unit 'furlong' (known: Pa, kPa")
    assert got["inputs.bucket_pilot_Pa.unit"] == (
        "unit 'rpm' is an angular speed, bucket_pilot_Pa needs Pa"
    )
    assert got["inputs.motor_speed_target_rad_per_s"] == "missing: give its channel (or a constant)"
    assert got["outputs.boom_stroke_m.unit"] == "unit 'bar' is a pressure, boom_stroke_m needs m"
    assert got["extra"].startswith("unknown section")
    assert len(got) == 8


def test_unknown_channels_and_output_signals(tmp_path, models, digging):
    bad = copy.deepcopy(MAPPING)
    bad["inputs"]["boom_pilot_Pa"]["channel"] = "p_boom"
    bad["outputs"]["boom_strok_m"] = {"channel": "s_boom", "unit": "mm"}
    bad["outputs"]["arm_stroke_m"] = {"channel": "s_arm", "unit": "mm"}
    got = _issues(_log(tmp_path, digging), bad, models)
    assert got["inputs.boom_pilot_Pa.channel"] == (
        "no channel 'p_boom' in the log (channels: p_boom_up, p_boom_down, p_arm, p_bucket, "
        "n_swing, s_boom)"
    )
    assert got["outputs.boom_strok_m"].startswith(
        "'boom_strok_m' is not a trace signal of the model"
    )
    assert got["outputs.arm_stroke_m.channel"].startswith("no channel 's_arm' in the log")


def test_a_missing_time_column_lists_the_columns(tmp_path, models, digging):
    bad = copy.deepcopy(MAPPING)
    bad["source"]["time_channel"] = "time"
    got = _issues(_log(tmp_path, digging), bad, models)
    assert got == {
        "source.time_channel": "no column 'time' in the log (columns: t, p_boom_up, "
        "p_boom_down, p_arm, p_bucket, n_swing, s_boom)"
    }


def test_time_going_back_names_channel_time_and_sample(tmp_path, models, digging):
    log = _log(tmp_path, digging)
    lines = log.read_text().splitlines()
    k = 2 + 731  # header rows, then sample 731 (t = 12.31 s) written before its predecessor
    lines[k], lines[k + 1] = lines[k + 1], lines[k]
    log.write_text("\n".join(lines) + "\n")
    got = _issues(log, MAPPING, models)
    assert got["inputs.boom_pilot_Pa.channel"] == (
        "channel 'p_boom_up': time goes back at t = 12.310 s (sample 732)"
    )


def test_a_gap_is_refused_naming_channel_length_and_time(tmp_path, models, digging):
    def dropout(t, ch):
        ch["p_arm"][(t > 30.125) & (t < 30.325)] = np.nan  # 30.13 ... 30.32 s

    m = copy.deepcopy(MAPPING)
    m["source"].update(start_s=20.0, end_s=30.9)
    log = _log(tmp_path, digging, t0=15.0, edit=dropout)
    got = _issues(log, m, models)
    assert got == {
        "inputs.arm_pilot_Pa.channel": "gap of 0.210 s in 'p_arm' at t = 30.120 s "
        "(20 NaN samples: a dropout)"
    }
    m["resample"].update(gaps="bridge", max_bridge_s=0.5)
    r = preview_import(log, m, models)
    assert [g.as_dict() for g in r.bridged_gaps] == [
        {"channel": "p_arm", "start_s": pytest.approx(10.12), "end_s": pytest.approx(10.33)}
    ]


def test_pilot_above_the_maximum_names_column_channel_value_and_time(tmp_path, models, digging):
    def spike(t, ch):
        ch["p_boom_up"][(t >= 12.34 - 1e-9) & (t < 12.6)] = 56.0  # bar: 5.6 MPa

    got = _issues(_log(tmp_path, digging, edit=spike), MAPPING, models)
    assert got == {
        "inputs.boom_pilot_Pa": "boom_pilot_Pa (channel 'p_boom_up'): 5.6 MPa at t = 12.340 s "
        "is above the maximum 5 MPa"
    }


def test_motor_speed_above_the_machines_maximum(tmp_path, models, digging):
    def fast(t, ch):
        ch["n_swing"][(t >= 9.0 - 1e-9) & (t < 9.5)] = 14.0  # rpm x 150 = 219.9 rad/s

    got = _issues(_log(tmp_path, digging, edit=fast), MAPPING, models)
    assert got == {
        "inputs.motor_speed_target_rad_per_s": "motor_speed_target_rad_per_s (channel 'n_swing'): "
        "220 rad/s at t = 9.000 s is above the motor's maximum (machine excavator-20t, "
        "inverter.speed_limit_rad_per_s) 209.44 rad/s"
    }


def test_import_writes_a_cycle_that_loads_and_runs_with_its_provenance(tmp_path, models, digging):
    log = _log(tmp_path, digging, rate_hz=1000.0)
    result = import_log(log, MAPPING, models, "field-dig", imported_by="tester", title="Field dig")
    names = [p.name for p in result.files]
    assert names == ["field-dig.csv", "field-dig.toml", "field-dig.reference.parquet"]
    assert result.rows == 1600 and result.duration_s == pytest.approx(15.99, abs=1e-9)
    c = load_cycle("field-dig", models)
    ref_t, ref_v = digging.resample(0.01)
    # the anti-aliasing filter rounds the lever ramps' corners (40 Hz cutoff): < 1 % of 3.2 MPa
    err = np.abs(c.values - ref_v[: c.values.shape[0]])
    assert err[:, :3].max() < 0.01 * 3.2e6
    assert np.abs(c.values[:, 3] - ref_v[:1600, 3]).max() < 0.01 * np.abs(ref_v[:, 3]).max()
    # rpm of the upper structure -> motor rad/s: x 2 pi / 60 x 150
    assert c.values[:, 3].max() == pytest.approx(ref_v[:, 3].max(), rel=2e-3)
    meta = c.metadata
    assert meta["status"] == "M" and meta["title"] == "Field dig"
    prov = meta["provenance"]
    assert prov["source_file"] == "log.csv" and prov["source_format"] == "csv"
    assert prov["source_size_bytes"] == log.stat().st_size and len(prov["source_sha256"]) == 64
    assert prov["imported_by"] == "tester" and prov["imported_at"].endswith("Z")
    assert tomllib.loads(prov["mapping"]) == MAPPING
    assert prov["log_start_s"] == 5.0 and prov["reference_signals"] == ["boom_stroke_m"]
    ref = load_reference("field-dig", models)
    np.testing.assert_allclose(ref.time_s, c.time_s)
    t_log = c.time_s  # the log's t = 5 s is the cycle's 0
    np.testing.assert_allclose(ref.columns["boom_stroke_m"], 0.9 + 0.1 * np.sin(t_log), atol=2e-4)
    assert ref.units == {"boom_stroke_m": "m"}
    with pytest.raises(CycleExists):
        import_log(log, MAPPING, models, "field-dig")
    with pytest.raises(CycleNameError):
        import_log(log, MAPPING, models, "../evil")
    _run_briefly(c, models)


def _run_briefly(cycle, models: Path) -> None:
    from hils.physics.model.machine import load_machine
    from hils.physics.simulation import Simulation
    from hils.physics.solver.newmark import NewmarkSettings

    sim = Simulation(
        load_machine("excavator-20t", models, mode="simulation"), NewmarkSettings(1e-3), cycle=cycle
    )
    trace = sim.run(duration_s=1.0)
    assert trace.completed and len(trace.data) == 1001
    assert np.all(np.isfinite(trace["boom_stroke_m"]))


def test_constant_input_and_a_window(tmp_path, models, digging):
    m = copy.deepcopy(MAPPING)
    m["inputs"]["bucket_pilot_Pa"] = {"constant": 0.0}
    m["source"].update(start_s=7.0, end_s=12.0)
    r = preview_import(_log(tmp_path, digging), m, models)
    assert r.rows == 501 and not r.files
    assert np.all(r.cycle["bucket_pilot_Pa"] == 0.0)
    expected = digging.resample(0.01)[1][200:701, 3]
    np.testing.assert_allclose(r.cycle["motor_speed_target_rad_per_s"], expected, atol=1e-4)
    assert (
        r.cycle["motor_speed_target_rad_per_s"].max() == pytest.approx(expected.max(), rel=1e-6)
        and RPM > 0
    )
