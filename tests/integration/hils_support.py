"""Helpers of the HILS integration tests: campaigns, running a session to a plant time."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import Campaign, load_campaign, parse_campaign
from hils.realtime.session import RunSession

DEMO_HILS = default_models_dir() / "campaigns" / "demo-hils.toml"
DEMO_SIMULATION = default_models_dir() / "campaigns" / "demo-simulation.toml"
SWING_ACCELERATION_T_S = 5.64  # digging cycle: the first swing accelerates, ~500 N m load torque


def hils_campaign(**limits: Any) -> Campaign:
    doc = load_campaign(DEMO_HILS).to_dict()
    doc["limits"].update(limits)
    return parse_campaign(doc)


_STARTED: list[RunSession] = []


def start(campaign: Campaign, run_dir: Path, **options: Any) -> RunSession:
    """Start a session; ``cleanup_sessions`` (autouse in the HILS test modules) ends it even
    when the test fails, so no worker or SCHED_FIFO bench outlives its test."""
    s = RunSession(campaign, run_dir, **options)
    _STARTED.append(s)
    s.start()
    return s


def cleanup_sessions() -> None:
    while _STARTED:
        s = _STARTED.pop()
        if not s.done:
            s.stop()
            try:
                s.wait(timeout_s=30)
            finally:
                s._cleanup_processes()


def run_to(session: RunSession, plant_time_s: float, timeout_s: float = 120.0) -> None:
    """Poll the session until its plant time reaches ``plant_time_s`` (or the run ends)."""
    i_t = session.columns.index("time_s")
    deadline = time.monotonic() + timeout_s
    while not session.done:
        rows = session.poll()
        if len(rows) and rows[-1, i_t] >= plant_time_s:
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f"plant time {plant_time_s} s not reached in {timeout_s} s")
        time.sleep(0.02)


def bench_control(session: RunSession) -> Any:
    """The running bench's control socket; when the run already ended (a host stall of a
    loaded VM tripped it before the test's step), a failure that says so with the run's cause
    instead of an AttributeError on the stopped bench."""
    if session.bench_proc is None:
        rec = session.record
        raise AssertionError(
            f"the run ended before the test's step: {rec.get('status')} ({rec.get('cause')}), "
            f"first trip {rec.get('first_trip')}"
        )
    return session.bench_proc.control()


def trace(run_dir: Path) -> dict[str, np.ndarray]:
    t = pq.read_table(run_dir / "trace.parquet")
    return {n: t.column(n).to_numpy() for n in t.column_names}
