"""One run the run manager is driving: its campaign, session, task, phase, plan and what
viewers see of it (``live_status``). ``hils.app.runs.run_manager`` creates and drives these; the
routes read them (``routes/runs.py``)."""

from __future__ import annotations

import asyncio
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hils.app.runs.run_health import RunHealth, state_name
from hils.app.runs.run_phase import BENCH_COMING_UP, JUDGING, CyclePlan, phase_of
from hils.realtime.campaign import Campaign
from hils.realtime.session import RunSession


@dataclass
class ActiveRun:
    run_id: str
    mode: str
    campaign: Campaign
    run_dir: Path
    user: str
    executor: ThreadPoolExecutor
    session: RunSession | None = None
    started: bool = False  # RunSession.start() returned
    stop_requested: bool = False
    estop_requested: bool = False
    status: str = "created"
    last_row: np.ndarray | None = None
    health: RunHealth | None = None
    task: asyncio.Task[None] | None = None
    poll_time_max_s: float = 0.0
    state_sent_s: float = 0.0
    events_seen: int = 0  # events of the session's record handed to the alarm latch
    stop_by: str = ""  # who asked for a stop / e-stop (before the session existed, too)
    estop_by: str = ""
    done: threading.Event = field(default_factory=threading.Event)
    created_s: float = field(default_factory=time.time)  # server wall time of the start [s]
    phase: str = BENCH_COMING_UP  # hils.app.runs.run_phase
    phase_since_s: float = field(default_factory=time.time)  # server wall time it began [s]
    plan: CyclePlan = field(default_factory=CyclePlan)
    judging: bool = False  # a finished test run being judged (run_manager._judge)

    def time_s(self) -> float | None:
        s = self.session
        if s is None or self.last_row is None or "time_s" not in s.columns:
            return None
        return float(self.last_row[s.columns.index("time_s")])

    def computed_time_s(self) -> float | None:
        """Plant time done [s]: the newest telemetry row's, or what an offline simulation has
        computed so far (it streams no rows: its process reports its progress)."""
        t = self.time_s()
        if t is None and self.session is not None:
            t = self.session.computed_time_s
        return t

    def update_phase(self) -> str:
        """The run's phase now (``run_phase.phase_of``); a change restarts ``phase_since_s``."""
        s = self.session
        code = int(s.run_state) if s is not None else 0
        phase = phase_of(self.status, self.started, code, self.mode)
        if phase != self.phase:
            self.phase, self.phase_since_s = phase, time.time()
        return phase

    def live_status(self) -> dict[str, Any]:
        """What viewers see of the run (the live ``state`` message's ``state``); times ending in
        ``_since_s``/``created_s`` are the server's wall clock [s since the epoch]."""
        s = self.session
        code = int(s.run_state) if s is not None else 0
        time_s = self.time_s()
        phase = self.update_phase()
        return {
            "status": self.status,
            "phase": JUDGING if self.judging else phase,
            "judging": self.judging,
            "phase_since_s": self.phase_since_s,
            "created_s": self.created_s,
            "progress": self.plan.progress(self.computed_time_s()),
            "duration_s": self.plan.duration_s,
            "run_state": code,
            "run_state_name": state_name(code),
            "time_s": time_s,
            "rows_recorded": s.rows_recorded if s is not None else 0,
            "rows_lost": s.rows_lost if s is not None else 0,
            "stop_requested": self.stop_requested,
            "health": self.health.health() if self.health is not None else {},
        }
