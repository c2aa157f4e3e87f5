"""Write the frontend decoder test's fixture: one tick of the live hub as a binary batch frame
and the same tick as the JSON batch the hub sends (``hils.app.live``, the real encoder).

    python scripts/make_live_frame_fixture.py [OUT_DIR]   # default: frontend/src/live/fixtures

Writes ``batch-frame.bin`` (the WebSocket binary message) and ``batch-frame.json`` (the JSON
text message of the same tick, for the same viewer subscription, as the hub would send it).
The tick is fixed (run "fixture-run", 1 kHz rows, the hub's stride 5, 37 rows, a fixed wall
clock), so the output is byte for byte the same at every run. It has what a decoder must get
right: time_s not the run's first column (the frame puts it first), a NaN in a strided row
(null in JSON, NaN in the frame), a column without any finite value (min/max null/NaN), values
that float32 rounds, and a header whose length needs padding to the next multiple of 8.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "frontend" / "src" / "live" / "fixtures"
COLUMNS = ["shaft_torque_Nm", "time_s", "motor_speed_rad_per_s", "run_state", "pressure_Pa"]
SIGNALS = ["shaft_torque_Nm", "motor_speed_rad_per_s", "run_state", "pressure_Pa"]
WALL_CLOCK_S = 1_765_000_000.125  # the fixed server wall clock [s since the epoch]


def fixture_rows(n: int = 37) -> np.ndarray:
    k = np.arange(n, dtype=np.float64)
    rows = np.column_stack(
        [
            1234.5678 * np.sin(0.1 * k),  # rounded by float32
            1.0 + k * 1e-3,  # time_s: exact (float64)
            0.1 * k - 1.7,
            np.full(n, 2.0),
            np.full(n, np.nan),  # no finite value: min/max null
        ]
    )
    rows[10, 2] = np.nan  # a strided row's NaN: null / NaN
    rows[12, 0] = 9999.0  # between strided rows: only max shows it
    return rows


def write_fixture(out: Path) -> tuple[Path, Path]:
    sys.path.insert(0, str(REPO / "backend"))
    from hils.app.live.hub import LiveHub
    from hils.app.live.tick import Tick

    rows = fixture_rows()
    hub = LiveHub(samples_per_s=200.0)
    hub.wall_clock = lambda: WALL_CLOCK_S
    run = {
        "run_id": "fixture-run",
        "mode": "hils",
        "columns": COLUMNS,
        "row_rate_hz": 1000.0,
        "duration_s": 16.0,
        "cycle_duration_s": 16.0,
        "phases": [],
    }
    hub.offer(("run", json.dumps({"type": "run", **run})))
    as_json = hub.connect(SIGNALS, "json")
    as_binary = hub.connect(SIGNALS, "binary")
    for c in (as_json, as_binary):
        c.queue.get_nowait()  # hello
    hub.offer(
        (
            "tick",
            Tick(
                run_id="fixture-run",
                seq=42,
                server_time_s=WALL_CLOCK_S - 0.01,
                pushed_time_s=WALL_CLOCK_S - 0.040,
                newest_push_s=WALL_CLOCK_S - 0.005,
                rows_in_batch=len(rows),
                stride=5,
                first_row=0,
                columns=COLUMNS,
                lo=np.fmin.reduce(rows, axis=0),
                hi=np.fmax.reduce(rows, axis=0),
                strided=rows[::5].copy(),
            ),
        )
    )
    text, frame = as_json.queue.get_nowait(), as_binary.queue.get_nowait()
    assert isinstance(text, str) and isinstance(frame, bytes)
    out.mkdir(parents=True, exist_ok=True)
    bin_path, json_path = out / "batch-frame.bin", out / "batch-frame.json"
    bin_path.write_bytes(frame)
    json_path.write_text(text + "\n")
    return bin_path, json_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args()
    for p in write_fixture(args.out):
        print(f"wrote {p} ({p.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
