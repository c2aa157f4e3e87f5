"""Trace export (CSV, Parquet, MF4) and reading, from finished and still-running run dirs."""

from __future__ import annotations

import io
import time

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from hils.app.traces.export import iter_csv, parquet_file, unit_of, write_mf4
from hils.app.traces.trace_store import (
    TraceNotFound,
    UnknownSignal,
    read_trace_columns,
    trace_columns,
    trace_file,
)
from hils.realtime.recorder import TraceRecorder
from hils.traces import write_trace

COLUMNS = [
    "time_s",
    "shaft_torque_Nm",
    "speed_measured_rad_per_s",
    "boom_head_pressure_Pa",
    "lateness_us",
    "run_state",
]
N = 5000


def _data() -> dict[str, np.ndarray]:
    t = np.arange(1, N + 1) * 1e-3
    return {
        "time_s": t,
        "shaft_torque_Nm": 400 * np.sin(t),
        "speed_measured_rad_per_s": 130 * np.cos(t),
        "boom_head_pressure_Pa": 1e7 + t,
        "lateness_us": np.full(N, 12.5),
        "run_state": np.full(N, 2.0),
    }


@pytest.fixture(params=["parquet", "arrow"])
def run_dir(request, tmp_path):
    d = tmp_path / "run"
    data = _data()
    if request.param == "parquet":
        write_trace(d / "trace.parquet", data)
    else:  # a run still going: the recorder's IPC stream, not closed
        rec = TraceRecorder(d / "trace.arrow", COLUMNS, {"run_id": "r"}, flush_interval_s=0)
        block = np.column_stack([data[c] for c in COLUMNS])
        rec.append(block[:3000])
        rec.append(block[3000:])
        rec.flush()
        request.addfinalizer(rec.close)
    return d


@pytest.mark.parametrize(
    ("name", "unit"),
    [
        ("shaft_torque_Nm", "N m"),
        ("speed_measured_rad_per_s", "rad/s"),
        ("boom_head_pressure_Pa", "Pa"),
        ("boom_stroke_m", "m"),
        ("time_s", "s"),
        ("lateness_us", "us"),
        ("mechanical_friction_power_W", "W"),
        ("swing_kinetic_energy_J", "J"),
        ("motor_q_current_A", "A"),
        ("motor_q_voltage_V", "V"),
        ("pump1_flow_m3_per_s", "m^3/s"),
        ("boom_velocity_m_per_s", "m/s"),
        ("feedback_age_ms", "ms"),
        ("run_state", ""),
        ("can_rx_rejected", ""),
    ],
)
def test_units_come_from_the_name_suffix(name, unit):
    assert unit_of(name) == unit


def test_trace_store_reads_columns(run_dir):
    assert trace_columns(run_dir) == COLUMNS
    x = read_trace_columns(run_dir, ["shaft_torque_Nm"])
    assert list(x) == ["time_s", "shaft_torque_Nm"]
    np.testing.assert_array_equal(x["shaft_torque_Nm"], _data()["shaft_torque_Nm"])
    w = read_trace_columns(run_dir, ["run_state"], t0=1.0, t1=2.0)
    assert w["time_s"][0] <= 1.0 and w["time_s"][-1] >= 2.0  # the caller cuts exactly
    with pytest.raises(UnknownSignal) as e:
        read_trace_columns(run_dir, ["nope_Nm"])
    assert e.value.name == "nope_Nm"


def test_no_trace_is_an_error(tmp_path):
    with pytest.raises(TraceNotFound):
        trace_file(tmp_path)


def test_csv_streams_the_whole_trace(run_dir):
    chunks = list(iter_csv(run_dir, batch_rows=1000))
    assert len(chunks) >= 5
    assert chunks[0].startswith(b'"time_s","shaft_torque_Nm"')
    assert not chunks[1].startswith(b'"time_s"')  # one header only
    t = pacsv.read_csv(io.BytesIO(b"".join(chunks)))
    assert t.column_names == COLUMNS and t.num_rows == N
    np.testing.assert_array_equal(
        t.column("shaft_torque_Nm").to_numpy(), _data()["shaft_torque_Nm"]
    )


def test_parquet_export(run_dir, tmp_path):
    p, temporary = parquet_file(run_dir, tmp_path / "scratch")
    assert temporary == (trace_file(run_dir).suffix == ".arrow")
    t = pq.read_table(p)
    assert t.column_names == COLUMNS and t.num_rows == N


def test_mf4_opens_back_with_names_units_and_samples(run_dir, tmp_path):
    from asammdf import MDF

    out = write_mf4(
        run_dir, tmp_path / "x.mf4", "r-1", {"campaign": {"name": "demo"}}, [(1.5, "boom up")]
    )
    with MDF(out) as mdf:
        names = {n for n in mdf.channels_db if n != "time"}
        assert names == set(COLUMNS) - {"time_s"}
        s = mdf.get("shaft_torque_Nm")
        assert s.unit == "N m"
        assert mdf.get("speed_measured_rad_per_s").unit == "rad/s"
        assert mdf.get("boom_head_pressure_Pa").unit == "Pa"
        np.testing.assert_array_equal(s.samples, _data()["shaft_torque_Nm"])
        np.testing.assert_allclose(s.timestamps, _data()["time_s"])
        assert "boom up" in mdf.header.comment
        data, _, _ = mdf.extract_attachment(0)
        assert b'"demo"' in data


def test_finished_trace_columns_are_cached_until_the_file_changes(tmp_path):
    from hils.app.traces.trace_store import COLUMN_CACHE, ColumnCache

    d = tmp_path / "run"
    write_trace(d / "trace.parquet", _data())
    a = read_trace_columns(d, ["shaft_torque_Nm"])
    b = read_trace_columns(d, ["shaft_torque_Nm"], t0=1.0, t1=2.0)  # window: served from cache
    assert b["shaft_torque_Nm"] is a["shaft_torque_Nm"]
    assert not a["shaft_torque_Nm"].flags.writeable
    data = _data()
    data["shaft_torque_Nm"] = data["shaft_torque_Nm"] + 1.0
    time.sleep(0.05)  # past the file system's timestamp granularity
    write_trace(d / "trace.parquet", data)  # rewritten: another mtime key
    c = read_trace_columns(d, ["shaft_torque_Nm"])
    np.testing.assert_array_equal(c["shaft_torque_Nm"], data["shaft_torque_Nm"])
    small = ColumnCache(3 * N * 8)
    for i in range(5):
        small.put(("f", 0, 0), f"c{i}", np.zeros(N))
    assert small.bytes <= small.max_bytes and set(small.get_many(("f", 0, 0), ["c3", "c4"])) == {
        "c3",
        "c4",
    }
    assert small.get_many(("f", 0, 0), ["c0"]) == {}
    assert COLUMN_CACHE.bytes <= COLUMN_CACHE.max_bytes
