"""The binary batch frame (``hils.app.live.frames``) and the hub's per-viewer encoding: a round
trip, the binary batch carries the JSON batch's numbers (float32 for the columns, exact for time
and min/max, NaN for null), one encode per distinct (signals, format, stride) with 200 viewers,
and the per-viewer decimation ``max_samples_per_s`` on the run's row grid."""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest

from hils.app.live.console import ConsoleLive
from hils.app.live.frames import FrameError, decode_frame, encode_frame, frame_as_json_batch
from hils.app.live.tick import Tick
from hils.app.schemas.live import LiveBatch, LiveBatchHeader

COLUMNS = ["time_s", "shaft_torque_Nm", "motor_speed_rad_per_s", "run_state", "extra_W"]


def _rows(start: int, n: int) -> np.ndarray:
    k = np.arange(start, start + n, dtype=np.float64)
    return np.column_stack([k * 1e-3, np.sin(k) * 1234.5678, 2 * k + 0.1, np.full(n, 2.0), -k])


def _drain(client) -> list[str | bytes]:
    out = []
    while not client.queue.empty():
        out.append(client.queue.get_nowait())
    return out


def test_round_trip_and_layout():
    header = {"type": "batch", "rows": 3, "signals": ["time_s", "a", "b"], "seq": 7}
    lo, hi = np.array([0.0, -1.5, np.nan]), np.array([0.002, 2.5, np.nan])
    t = np.array([0.0, 0.001, 0.002])
    values = np.array([[1.0, np.inf, -2.0], [np.nan, 3.0, 4.0]])
    data = encode_frame(header, lo, hi, t, values)
    assert data[:4] == b"HLB1"
    (h,) = struct.unpack("<I", data[4:8])
    assert json.loads(data[8 : 8 + h]) == header
    start = 8 + h + (-(8 + h) % 8)
    assert start % 8 == 0 and set(data[8 + h : start]) <= {0}
    assert len(data) == start + 8 * (2 * 3 + 3) + 4 * 3 * 2
    f = decode_frame(data)
    assert f.header == header and f.signals == ["time_s", "a", "b"]
    np.testing.assert_array_equal(f.time_s, t)
    np.testing.assert_array_equal(f.min[:2], lo[:2])
    assert math.isnan(f.min[2]) and math.isnan(f.max[2])
    assert f.values.dtype == np.float32
    assert f.column("a").tolist()[0] == 1.0 and math.isnan(f.column("a")[1])  # inf: NaN
    assert frame_as_json_batch(f)["signals"]["b"] == [None, 3.0, 4.0]
    with pytest.raises(FrameError):
        decode_frame(data[:-1])
    with pytest.raises(FrameError):
        decode_frame(b"XXXX" + data[4:])
    with pytest.raises(FrameError):
        encode_frame({**header, "rows": 2}, lo, hi, t, values)


def _one_tick_both_formats(signals):
    hub = ConsoleLive(samples_per_s=250)  # stride 4
    hub.publish_run("r1", "hils", COLUMNS)
    hub.tick()
    as_json, as_binary = hub.connect(signals), hub.connect(signals, "binary")
    _drain(as_json), _drain(as_binary)
    rows = _rows(0, 33)
    rows[5, 1] = np.nan  # not strided: only min/max see it (ignored)
    rows[8, 2] = np.nan  # strided: null / NaN
    rows[:, 4] = np.nan  # a column without a finite value: min/max null
    hub.push_rows(rows)
    hub.tick()
    (text,) = _drain(as_json)
    (data,) = _drain(as_binary)
    return json.loads(text), data


@pytest.mark.parametrize("signals", [None, ["*"], ["extra_W", "shaft_torque_Nm"]])
def test_the_binary_batch_carries_the_json_batchs_numbers(signals):
    j, data = _one_tick_both_formats(signals)
    LiveBatch.model_validate(j)
    f = decode_frame(data)
    LiveBatchHeader.model_validate(f.header)
    b = frame_as_json_batch(f)
    assert list(b["signals"]) == list(j["signals"]) and f.signals[0] == "time_s"
    for k in ("run_id", "seq", "pushed_time_s", "newest_push_s", "rows_in_batch", "stride"):
        assert b[k] == j[k], k
    assert abs(b["server_time_s"] - j["server_time_s"]) < 1.0
    assert b["min"] == j["min"] and b["max"] == j["max"]  # exact, null as null
    assert b["signals"]["time_s"] == j["signals"]["time_s"]  # exact
    for name, values in j["signals"].items():
        if name == "time_s":
            continue
        got = b["signals"][name]
        assert [v is None for v in got] == [v is None for v in values], name
        for x, y in zip(got, values, strict=True):
            if y is not None:  # float32: relative 2^-24
                assert x == pytest.approx(y, rel=6e-8, abs=1e-30)
                assert x == float(np.float32(y))


def test_one_encode_per_distinct_key_with_200_viewers():
    hub = ConsoleLive(samples_per_s=200)
    hub.publish_run("r1", "hils", COLUMNS)
    hub.tick()
    kinds = [
        (None, "json", None),
        (None, "binary", None),
        (["*"], "binary", None),
        (None, "binary", 50.0),
        (None, "binary", 40.0),  # ceil(1000 / 40) = 25, a multiple of 5
    ]
    viewers = [hub.connect(*kinds[i % len(kinds)]) for i in range(200)]
    before = hub.fanout.encodes
    hub.push_rows(_rows(0, 33))
    hub.tick()
    strides = {hub.fanout.viewer_stride(5, k[2]) for k in kinds}
    assert strides == {5, 20, 25}
    assert hub.fanout.encodes - before == len(kinds)  # 5 distinct keys, 200 viewers
    sent = [_drain(v)[-1] for v in viewers]
    assert all(isinstance(m, bytes) for i, m in enumerate(sent) if kinds[i % 5][1] == "binary")
    assert len({id(m) for m in sent}) == len(kinds)  # the very same object per key


def test_decimation_by_max_samples_per_s_stays_on_the_run_grid():
    hub = ConsoleLive(samples_per_s=200)  # hub stride 5
    hub.publish_run("r1", "hils", COLUMNS)
    hub.tick()
    slow = hub.connect(None, "binary", 120.0)  # ceil(1000/120) = 9 -> 10 (a multiple of 5)
    full = hub.connect(None, "binary")
    _drain(slow), _drain(full)
    times: list[float] = []
    for i in range(10):  # ticks of 37 rows: the grid must continue across batches
        hub.push_rows(_rows(37 * i, 37))
        hub.tick()
        (data,) = _drain(slow)
        f = decode_frame(data)
        assert f.header["stride"] == 10
        times += f.time_s.tolist()
        (whole,) = _drain(full)
        assert decode_frame(whole).header["stride"] == 5
    rows = np.round(np.array(times) * 1e3).astype(int)
    assert rows.tolist() == list(range(0, 370, 10))  # every 10th row of the run, none lost


def test_a_tick_frame_round_trips_and_merges():
    hub = ConsoleLive(samples_per_s=200)
    hub.publish_run("r1", "hils", ["shaft_torque_Nm", "time_s"])  # time_s not first
    got: list[Tick] = []
    hub.add_sink(
        type("S", (), {"offer": lambda self, item: item[0] == "tick" and got.append(item[1])})()
    )
    for i in range(2):
        hub.push_rows(np.column_stack([np.arange(33.0), np.arange(33 * i, 33 * i + 33) * 1e-3]))
        hub.tick()
    back = Tick.from_frame(got[0].frame())
    assert back.columns == ["time_s", "shaft_torque_Nm"] and back.first_row == 0
    np.testing.assert_array_equal(back.strided[:, 0], got[0].strided[:, 1])
    assert got[1].first_row == 35  # 33 rows: the next grid row after 30 is 35
