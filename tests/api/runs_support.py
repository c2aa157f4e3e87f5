"""Helpers of the run API tests: a stand-in HILS session (no real-time worker, no bench).

``FakeHilsSession`` has ``RunSession``'s interface: ``start`` writes run.json and opens a
trace.arrow like the recorder does, ``poll`` makes the rows of the periods elapsed since the
last poll (1 kHz of plant time per wall second, ``SPEEDUP`` faster), ``stop``/``estop`` end the
run at the next poll (stopped / faulted), the end converts the trace to Parquet and writes the
final record. ``use_fake_hils(monkeypatch)`` puts it (and a bench that is never started) into
the run manager for HILS campaigns; simulation campaigns keep the real session.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hils.realtime.recorder import TraceRecorder, finalize_to_parquet
from hils.realtime.run_record import TRACE_ARROW, TRACE_PARQUET, new_record, utc_now, write_record
from hils.realtime.session import RunSession

FAKE_COLUMNS = [
    "time_s",
    "shaft_torque_Nm",
    "motor_speed_rad_per_s",
    "boom_stroke_m",
    "speed_measured_rad_per_s",
    "torque_command_Nm",
    "run_state",
    "lateness_us",
    "step_time_us",
    "missed_periods",
    "can_rx_rejected",
    "can_tx_errors",
    "warning_mask",
    "recording",
]
SPEEDUP = 1.0
DT_S = 1e-3


class FakeHilsSession:
    instances: ClassVar[list[FakeHilsSession]] = []

    def __init__(self, campaign: Any, run_dir: Path, run_id: str | None = None, **_: Any) -> None:
        self.campaign = campaign
        self.run_dir = Path(run_dir)
        self.run_id = run_id or self.run_dir.name
        self.record = new_record(self.run_id, campaign.to_dict())
        self.columns: list[str] = []
        self.done = False
        self.run_state = 0
        self.rows_recorded = 0
        self.rows_lost = 0
        self.computed_time_s: float | None = None  # a HILS session streams rows instead
        self.end: tuple[str, str] | None = None
        self.commands: list[str] = []
        self.proc = None
        FakeHilsSession.instances.append(self)

    def start(self) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.columns = list(FAKE_COLUMNS)
        self.recorder = TraceRecorder(self.run_dir / TRACE_ARROW, self.columns, {}, 0.0)
        self.record.update(status="running", started_at=utc_now())
        write_record(self.run_dir, self.record)
        self.t_wall0 = time.monotonic()
        self.k = 0

    def _rows(self) -> np.ndarray:
        k_now = int((time.monotonic() - self.t_wall0) * SPEEDUP / DT_S)
        k = np.arange(self.k + 1, k_now + 1, dtype=np.float64)
        self.k = k_now
        t = k * DT_S
        rows = np.zeros((len(k), len(self.columns)))
        c = {n: i for i, n in enumerate(self.columns)}
        rows[:, c["time_s"]] = t
        rows[:, c["shaft_torque_Nm"]] = 400 * np.sin(t)
        rows[:, c["motor_speed_rad_per_s"]] = 130 * np.sin(t)
        rows[:, c["speed_measured_rad_per_s"]] = 130 * np.sin(t) + 0.1
        rows[:, c["torque_command_Nm"]] = 400 * np.sin(t)
        rows[:, c["run_state"]] = 2
        rows[:, c["lateness_us"]] = 20
        rows[:, c["step_time_us"]] = 150
        rows[:, c["recording"]] = 1
        return rows

    def poll(self) -> np.ndarray:
        if self.done:
            return np.zeros((0, len(self.columns)))
        rows = self._rows()
        if len(rows):
            self.run_state = 2
            self.recorder.append(rows)
            self.rows_recorded += len(rows)
        if self.end is not None:
            self._finish(*self.end)
        return rows

    def stop(self, who: str = "") -> None:
        self.commands.append("stop")
        self.stop_by = who
        self.end = self.end or ("stopped", "operator stop")

    def estop(self, who: str = "") -> None:
        self.commands.append("estop")
        self.estop_by = who
        self.end = ("faulted", "e-stop")

    def _finish(self, status: str, cause: str) -> None:
        self.recorder.close()
        n = finalize_to_parquet(self.run_dir / TRACE_ARROW, self.run_dir / TRACE_PARQUET)
        (self.run_dir / TRACE_ARROW).unlink()
        self.run_state = 4 if status == "stopped" else 5
        self.record["events"] = [
            [0.0, "state", "IDLE -> ARMED"],
            [0.001, "state", "ARMED -> RUNNING"],
        ]
        if status == "faulted":
            self.record["first_trip"] = {"cause": "e-stop", "t_s": self.k * DT_S}
            self.record["events"].append([self.k * DT_S, "trip", "e-stop"])
        self.record.update(
            status=status,
            cause=cause,
            ended_at=utc_now(),
            statistics={
                "rows": n,
                "plant_time_s": self.k * DT_S,  # the real worker reports its final plant time
                "missed_periods": 0,
                "lateness_us": {"p99_us": 20.0},
            },
            files={"trace": TRACE_PARQUET},
        )
        write_record(self.run_dir, self.record)
        self.done = True


def session_factory(campaign: Any, *args: Any, **kwargs: Any) -> Any:
    if campaign.mode == "hils":
        return FakeHilsSession(campaign, *args, **kwargs)
    return RunSession(campaign, *args, **kwargs)


def use_fake_hils(monkeypatch: Any) -> None:
    import hils.app.runs.run_manager as rm

    FakeHilsSession.instances.clear()
    monkeypatch.setattr(rm, "RunSession", session_factory)
    import hils.app.runs.bench_manager as bm

    monkeypatch.setattr(
        bm.BenchManager, "ensure", lambda self, c: {"host": "127.0.0.1", "can_port": 1}
    )


def campaign_ids(client: Any, headers: dict[str, str]) -> dict[str, int]:
    r = client.get("/api/campaigns", headers=headers)
    assert r.status_code == 200, r.text
    return {c["name"]: c["id"] for c in r.json()}


def wait_final(client: Any, run_id: str, headers: dict[str, str], timeout_s: float = 90.0) -> dict:
    from hils.realtime.run_record import FINAL_STATUSES

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        r = client.get(f"/api/runs/{run_id}", headers=headers)
        assert r.status_code == 200, r.text
        if r.json()["status"] in FINAL_STATUSES and r.json()["live"] is None:
            return r.json()
        time.sleep(0.1)
    raise TimeoutError(f"run {run_id} did not end in {timeout_s} s: {r.json()}")


def wait_live(client: Any, run_id: str, headers: dict[str, str], min_time_s: float = 0.2) -> dict:
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        body = client.get(f"/api/runs/{run_id}", headers=headers).json()
        live = body.get("live") or {}
        if (live.get("time_s") or 0.0) >= min_time_s:
            return body
        time.sleep(0.05)
    raise TimeoutError(f"run {run_id} not live: {body}")
