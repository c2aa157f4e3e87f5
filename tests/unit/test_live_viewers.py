"""The live fan-out benchmark's load generator decodes what the server sends: a binary batch
frame built here byte by byte per the live stream's layout, and today's JSON batch text."""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest
from tests.benchmarks.live_viewers import (
    Viewer,
    batch_arrays,
    batch_header,
    data_offset,
    latency_s,
    text_batch_fields,
    viewer_url,
)

SIGNALS = ["time_s", "motor_speed_rad_per_s", "shaft_torque_Nm"]
TIME_S = [10.000, 10.005, 10.010]
SPEED = [101.25, 102.5, float("nan")]  # NaN: a non-finite value
TORQUE = [-310.0, -305.125, -300.0625]  # exact in float32


def frame(
    server_time_s: float = 1_766_050_000.125, gateway: bool = False, degraded: bool = False
) -> bytes:
    """magic, uint32 H, H bytes of JSON, zeros to a multiple of 8, min[k], max[k] float64,
    time_s[n] float64, each other signal float32[n], all little-endian."""
    header: dict[str, object] = {
        "type": "batch", "run_id": "r-1", "seq": 42, "server_time_s": server_time_s,
        "pushed_time_s": server_time_s - 0.030, "newest_push_s": server_time_s - 0.010,
        "rows_in_batch": 15, "stride": 5, "rows": 3, "signals": SIGNALS,
    }  # fmt: skip
    if gateway:
        reason = "fell behind: ticks merged" if degraded else None
        header["gateway"] = {"name": "gateway-1", "rate_hz": 30.0, "nominal_rate_hz": 30.0,
                             "degraded": degraded, "reason": reason}  # fmt: skip
    text = json.dumps(header).encode()
    out = b"HLB1" + struct.pack("<I", len(text)) + text
    out += b"\0" * (-len(out) % 8)
    out += struct.pack("<3d", 10.0, 101.0, -311.0)  # min over all 15 rows
    out += struct.pack("<3d", 10.014, float("nan"), -300.0)  # max (NaN: all rows null)
    out += struct.pack("<3d", *TIME_S)
    out += struct.pack("<3f", *SPEED) + struct.pack("<3f", *TORQUE)
    return out


def test_header_and_latency_of_a_frame_built_by_hand() -> None:
    f = frame()
    h = batch_header(f)
    assert h["type"] == "batch" and h["seq"] == 42 and h["rows"] == 3
    assert h["signals"] == SIGNALS
    # latency: receipt wall time minus server_time_s, to the float64 resolution of epoch time
    assert latency_s(h, 1_766_050_000.125 + 0.0375) == pytest.approx(0.0375, abs=1e-6)
    assert latency_s(h, 1_766_050_000.125 - 0.002) == pytest.approx(-0.002, abs=1e-6)


def test_arrays_of_a_frame_follow_the_layout() -> None:
    f = frame(gateway=True)
    h, bounds, cols = batch_arrays(f)
    assert h["gateway"]["name"] == "gateway-1"
    assert len(f) % 8 == 0 and data_offset(struct.unpack_from("<I", f, 4)[0]) % 8 == 0
    assert bounds["min"] == {"time_s": 10.0, "motor_speed_rad_per_s": 101.0,
                             "shaft_torque_Nm": -311.0}  # fmt: skip
    assert math.isnan(bounds["max"]["motor_speed_rad_per_s"])
    assert bounds["max"]["shaft_torque_Nm"] == -300.0
    assert cols.shape == (3, 3)
    assert cols[0].tolist() == TIME_S  # time exactly (float64)
    assert cols[2].tolist() == TORQUE  # exact in float32
    assert cols[1, :2].tolist() == SPEED[:2] and math.isnan(cols[1, 2])


def test_a_frame_of_the_wrong_shape_is_refused() -> None:
    f = frame()
    with pytest.raises(ValueError, match="magic"):
        batch_header(b"HLB2" + f[4:])
    with pytest.raises(ValueError, match="overruns"):
        batch_header(f[:20])
    with pytest.raises(ValueError, match="layout gives"):
        batch_arrays(f + b"\0" * 4)


def test_json_batch_fields_and_viewer_counts() -> None:
    batch = {"type": "batch", "run_id": "r", "seq": 7, "server_time_s": 1766050000.5,
             "pushed_time_s": None, "newest_push_s": None, "rows_in_batch": 33, "stride": 5,
             "signals": {"time_s": [1.0]}, "min": {"time_s": 1.0},
             "max": {"time_s": 1.0}}  # fmt: skip
    text = json.dumps(batch, separators=(",", ":"))  # as pydantic's model_dump_json
    assert text_batch_fields(text) == (7, 1766050000.5, 33, False)
    assert text_batch_fields(json.dumps(batch)) == (7, 1766050000.5, 33, False)  # the fallback
    gw = {"name": "gateway-2", "rate_hz": 12.0, "nominal_rate_hz": 30.0, "degraded": True,
          "reason": "behind"}  # fmt: skip
    degraded = json.dumps({**batch, "gateway": gw}, separators=(",", ":"))
    assert text_batch_fields(degraded) == (7, 1766050000.5, 33, True)
    assert text_batch_fields('{"type":"state","server_time_s":1.0}') is None

    v = Viewer("ws://x/api/live")
    v.on_message(text, 1766050000.6)  # before the window: not counted
    v.counting = True
    v.on_message(text.replace('"seq":7', '"seq":8'), 1766050000.52)
    f = frame(1766050000.55, gateway=True, degraded=True).replace(b'"seq": 42', b'"seq": 11')
    v.on_message(f, 1766050000.6)
    v.on_message('{"type":"resync","dropped":1}', 1766050000.7)
    s = v.summary(window_s=2.0)
    assert (s["batches"], s["text_batches"], s["binary_batches"]) == (2, 1, 1)
    assert s["seq_gaps"] == 2 and s["resyncs"] == 1 and s["rate_hz"] == 1.0
    assert s["rows_per_s"] == (33 + 15) / 2.0 and s["degraded_batches"] == 1
    assert s["gateway_reasons"] == ["fell behind: ticks merged"]
    assert np.allclose(v.latencies_ms, [20.0, 50.0], atol=1e-3)
    assert s["max_ms"] == pytest.approx(50.0, abs=1e-3)


def test_viewer_url_carries_token_and_format() -> None:
    u = viewer_url("ws://127.0.0.1:8101/api/live", "a b", "binary", 120.0)
    assert u == "ws://127.0.0.1:8101/api/live?token=a+b&format=binary&max_samples_per_s=120"
