"""Duty-cycle file and loader: the shipped 90 degree digging cycle and every validation error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hils.physics.errors import ModelFileError
from hils.physics.model.cycle import (
    CYCLE_COLUMNS,
    MAX_PILOT_PA,
    VALUE_COLUMNS,
    Cycle,
    default_models_dir,
    list_cycles,
    load_cycle,
)

REDUCER_RATIO = 150.0  # docs/parameters-20t.md, "Reducer and slewing bearing"
HEADER = "time_s,boom_pilot_Pa,arm_pilot_Pa,bucket_pilot_Pa,motor_speed_target_rad_per_s"
GOOD_ROWS = ["0,0,0,0,0", "0.5,1e6,-2e6,3.2e6,10", "1.0,0,0,0,0"]


@pytest.fixture(scope="module")
def shipped() -> Cycle:
    return load_cycle("digging-90deg")


def swing_angle(c: Cycle) -> np.ndarray:
    """Upper-structure angle [rad]: cumulative trapezoidal integral of motor speed / ratio."""
    w = c.column("motor_speed_target_rad_per_s") / REDUCER_RATIO
    steps = np.diff(c.time_s) * (w[1:] + w[:-1]) / 2.0
    return np.concatenate([[0.0], np.cumsum(steps)])


# --- the shipped cycle ---------------------------------------------------------------------------


def test_shipped_cycle_loads_with_metadata(shipped: Cycle) -> None:
    assert "digging-90deg" in list_cycles()
    assert shipped.name == "digging-90deg"
    assert shipped.file == default_models_dir() / "cycles" / "digging-90deg.csv"
    assert shipped.duration_s == pytest.approx(16.0, abs=1e-12)
    assert shipped.time_s.shape == (1601,)
    assert shipped.values.shape == (1601, 4)
    assert shipped.values.dtype == np.float64 and shipped.values.flags.c_contiguous
    assert shipped.time_s.flags.c_contiguous
    assert np.all(np.isfinite(shipped.values))
    np.testing.assert_allclose(np.diff(shipped.time_s), 0.01, atol=1e-9)
    assert shipped.columns == VALUE_COLUMNS == tuple(c[0] for c in CYCLE_COLUMNS[1:])
    meta = shipped.metadata
    assert meta["duration_s"] == 16.0 and meta["sample_period_s"] == 0.01
    assert [p["name"] for p in meta["phases"]] == ["dig", "boom-up swing", "dump", "return swing"]
    assert set(meta["columns"]) == {c[0] for c in CYCLE_COLUMNS}
    assert all(p["source"] and p["description"] for p in meta["phases"])


def test_shipped_swing_reaches_90_deg_and_returns(shipped: Cycle) -> None:
    angle = swing_angle(shipped)
    end_forward = int(np.argmin(np.abs(shipped.time_s - 9.0)))
    assert angle[end_forward] == pytest.approx(math.pi / 2, rel=0.01)
    assert angle.max() == pytest.approx(math.pi / 2, rel=0.01)
    assert abs(angle[-1]) <= 0.01 * math.pi / 2
    assert angle.min() >= -0.01 * math.pi / 2  # never swings right of the dig position


def test_shipped_swing_speed_and_acceleration(shipped: Cycle) -> None:
    w = shipped.column("motor_speed_target_rad_per_s") / REDUCER_RATIO
    peak_rpm = np.abs(w).max() * 60.0 / (2.0 * math.pi)
    assert 8.0 <= peak_rpm <= 10.0
    assert 8.0 <= w.min() * -60.0 / (2.0 * math.pi) <= 10.0  # return swing too
    accel = np.diff(w) / np.diff(shipped.time_s)
    assert np.abs(accel).max() <= 0.6 + 1e-9
    t = shipped.time_s
    assert np.all(w[t < 5.5] == 0.0) and np.all(w[(t >= 9.0) & (t <= 11.2)] == 0.0)


def test_shipped_pilots_within_full_stroke(shipped: Cycle) -> None:
    pilots = shipped.values[:, :3]
    assert np.abs(pilots).max() <= 3.2e6
    assert pilots.max() == pytest.approx(3.2e6) and pilots.min() == pytest.approx(-3.2e6)
    np.testing.assert_array_equal(shipped.values[0], 0.0)
    np.testing.assert_array_equal(shipped.values[-1], 0.0)
    # dig: arm in 70 %; boom-up swing: boom up full; dump: bucket open full; return: boom down
    arm, bucket, boom = (
        shipped.column(n) for n in ("arm_pilot_Pa", "bucket_pilot_Pa", "boom_pilot_Pa")
    )
    assert shipped.at(2.0)[1] == pytest.approx(0.6e6 + 0.7 * 2.6e6) == arm[200]
    assert bucket[1000] == pytest.approx(-3.2e6)
    assert boom[1200] < -1e6 and boom[600] == pytest.approx(3.2e6)


# --- Cycle object --------------------------------------------------------------------------------


def test_at_is_exact_at_samples_and_midpoints(shipped: Cycle) -> None:
    for k in (0, 1, 250, 531, 799, 1600):
        np.testing.assert_array_equal(shipped.at(shipped.time_s[k]), shipped.values[k])
    for k in (0, 30, 531, 777, 1599):
        mid = 0.5 * (shipped.time_s[k] + shipped.time_s[k + 1])
        expect = 0.5 * (shipped.values[k] + shipped.values[k + 1])
        np.testing.assert_allclose(shipped.at(mid), expect, rtol=1e-12, atol=1e-9)


def test_at_holds_outside_range_and_column_access(tmp_path: Path) -> None:
    c = load_cycle(write(tmp_path, "c.csv", [HEADER, *GOOD_ROWS]))
    assert c.metadata == {} and c.name == "c"
    assert c.at(0.25).shape == (4,)
    np.testing.assert_allclose(c.at(0.25), [0.5e6, -1e6, 1.6e6, 5.0])
    np.testing.assert_array_equal(c.at(-3.0), c.values[0])
    np.testing.assert_array_equal(c.at(99.0), c.values[-1])
    np.testing.assert_array_equal(c.column("time_s"), [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(c.column("arm_pilot_Pa"), [0.0, -2e6, 0.0])
    with pytest.raises(KeyError, match="swing_pilot_Pa"):
        c.column("swing_pilot_Pa")


def test_resample(tmp_path: Path) -> None:
    c = load_cycle(write(tmp_path, "c.csv", [HEADER, *GOOD_ROWS]))
    t, v = c.resample(0.1)
    assert t.shape == (11,) and v.shape == (11, 4) and v.flags.c_contiguous
    np.testing.assert_allclose(t[-1], 1.0)
    np.testing.assert_allclose(v[:, 4 - 1], [0, 2, 4, 6, 8, 10, 8, 6, 4, 2, 0], atol=1e-9)
    with pytest.raises(ValueError, match="dt"):
        c.resample(0.0)


def test_columns_in_any_order_and_path_or_models_dir(tmp_path: Path) -> None:
    cols = HEADER.split(",")
    perm = [4, 0, 3, 1, 2]
    rows = [",".join(cols[i] for i in perm)]
    rows += [",".join(r.split(",")[i] for i in perm) for r in GOOD_ROWS]
    (tmp_path / "cycles").mkdir()
    write(tmp_path / "cycles", "mine.csv", rows)
    c = load_cycle("mine", models_dir=tmp_path)
    np.testing.assert_array_equal(c.values[1], [1e6, -2e6, 3.2e6, 10.0])
    assert load_cycle(str(tmp_path / "cycles" / "mine.csv")).name == "mine"


# --- validation errors ---------------------------------------------------------------------------


def write(d: Path, name: str, lines: list[str]) -> Path:
    p = d / name
    p.write_text("\n".join(lines) + "\n")
    return p


def expect_error(path: Path, key: str, reason: str) -> None:
    with pytest.raises(ModelFileError) as info:
        load_cycle(path)
    msg = str(info.value)
    assert path.name in msg and key in msg and reason in msg, msg
    assert info.value.key == key and reason in info.value.reason


@pytest.mark.parametrize(
    ("header", "rows", "key", "reason"),
    [
        (HEADER.replace(",bucket_pilot_Pa", ""), ["0,0,0,0", "1,0,0,0"], "bucket_pilot_Pa",
         "missing column"),
        (HEADER.replace("boom_pilot_Pa", "boom_pilot_MPa"), GOOD_ROWS, "boom_pilot_MPa",
         "wrong unit: expected boom_pilot_Pa"),
        (HEADER.replace("_rad_per_s", "_rpm"), GOOD_ROWS, "motor_speed_target_rpm",
         "wrong unit: expected motor_speed_target_rad_per_s"),
        (HEADER + ",swing_pilot_Pa", [r + ",0" for r in GOOD_ROWS], "swing_pilot_Pa",
         "unknown column"),
        (HEADER + ",arm_pilot_Pa", [r + ",0" for r in GOOD_ROWS], "arm_pilot_Pa",
         "duplicate column"),
        (HEADER, ["0,0,0,0,0", "0.5,0,abc,0,0"], "arm_pilot_Pa[row 2]", "not a number"),
        (HEADER, ["0,0,0,0,0", "0.5,0,,0,0"], "arm_pilot_Pa[row 2]", "not a number"),
        (HEADER, ["0,0,0,0,0", "0.5,0,0,0,nan"], "motor_speed_target_rad_per_s[row 2]",
         "must be finite"),
        (HEADER, ["0,0,0,0,0", "0.5,0,0,inf,0"], "bucket_pilot_Pa[row 2]", "must be finite"),
        (HEADER, ["0.1,0,0,0,0", "0.5,0,0,0,0"], "time_s[row 1]", "start at 0"),
        (HEADER, ["0,0,0,0,0", "0.5,0,0,0,0", "0.5,0,0,0,0"], "time_s[row 3]",
         "increase strictly"),
        (HEADER, ["0,0,0,0,0", "0.5,0,0,0,0", "0.4,0,0,0,0"], "time_s[row 3]",
         "increase strictly"),
        (HEADER, ["0,0,0,0,0", "0.5,0,-6e6,0,0"], "arm_pilot_Pa[row 2]",
         "|pilot pressure| must be <= 5e+06 Pa"),
        (HEADER, ["0,0,0,0,0"], "rows", "at least 2 data rows"),
        (HEADER, ["0,0,0,0,0", "0.5,0,0,0"], "row 2", "expected 5 cells, got 4"),
    ],
)  # fmt: skip
def test_csv_errors(tmp_path: Path, header: str, rows: list[str], key: str, reason: str) -> None:
    expect_error(write(tmp_path, "bad.csv", [header, *rows]), key, reason)


def test_limit_is_exactly_5_mpa(tmp_path: Path) -> None:
    c = load_cycle(write(tmp_path, "c.csv", [HEADER, "0,5e6,-5e6,0,0", "1,0,0,0,0"]))
    assert np.abs(c.values).max() == MAX_PILOT_PA


def test_missing_file_names_the_shipped_cycles(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match=r"nope\.csv: file: no such cycle.*digging-90deg"):
        load_cycle("nope")


SIDECAR_OK = 'title = "t"\nduration_s = 1.0\nsample_period_s = 0.5\n[columns.time_s]\nunit = "s"\n'


@pytest.mark.parametrize(
    ("toml", "key", "reason"),
    [
        ('title = "t"\nauthor = "me"\n', "author", "unknown key"),
        ("duration_ms = 1000\n", "duration_ms", "wrong unit: expected duration_s"),
        ("title = 3\n", "title", "must be a string"),
        ('duration_s = "16"\n', "duration_s", "must be a number"),
        ("duration_s = true\n", "duration_s", "must be a number"),
        ("duration_s = nan\n", "duration_s", "must be finite"),
        ("duration_s = 2.0\n", "duration_s", "disagrees with the CSV"),
        ("sample_period_s = 0.1\n", "sample_period_s", "not sampled every 0.1 s"),
        ('columns = "x"\n', "columns", "must be a table"),
        ('[columns.boom_pilot_MPa]\nunit = "MPa"\n', "columns.boom_pilot_MPa",
         "wrong unit: expected boom_pilot_Pa"),
        ('[columns.swing_pilot_Pa]\nunit = "Pa"\n', "columns.swing_pilot_Pa", "unknown key"),
        ("[columns.time_s]\nunit = 1\n", "columns.time_s.unit", "must be a string"),
        ('phases = "dig"\n', "phases", "must be an array of tables"),
        ("[[phases]]\nstart_s = 0.0\nend_ms = 5.0\n", "phases[0].end_ms",
         "wrong unit: expected end_s"),
        ('[[phases]]\nname = "a"\n[[phases]]\nname = 2\n', "phases[1].name", "must be a string"),
        ("[[phases]]\nstart_s = 0.8\nend_s = 0.2\n", "phases[0].end_s", "must be >= start_s"),
        ("[lever]\nramp_s = [0.3]\n", "lever.ramp_s", "must be a number"),
        ("title = \n", "toml", "invalid TOML"),
    ],
)  # fmt: skip
def test_sidecar_errors(tmp_path: Path, toml: str, key: str, reason: str) -> None:
    csv_path = write(tmp_path, "c.csv", [HEADER, *GOOD_ROWS])
    (tmp_path / "c.toml").write_text(toml)
    with pytest.raises(ModelFileError) as info:
        load_cycle(csv_path)
    msg = str(info.value)
    assert "c.toml" in msg and key in msg and reason in msg, msg


def test_valid_sidecar_is_returned_as_metadata(tmp_path: Path) -> None:
    csv_path = write(tmp_path, "c.csv", [HEADER, *GOOD_ROWS])
    (tmp_path / "c.toml").write_text(SIDECAR_OK)
    meta = load_cycle(csv_path).metadata
    assert meta["title"] == "t" and meta["columns"]["time_s"]["unit"] == "s"
