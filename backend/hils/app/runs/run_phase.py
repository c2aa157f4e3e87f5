"""Where an active run is, in words the console shows: its phase and its progress.

A HILS run goes through ``bench coming up`` (the virtual bench started or checked, the run's
set-up: machine file, host check, bench faults cleared), ``compiling`` (the worker process is
spawned and builds and warms up its plant model: JIT compilation, seconds to minutes on a
loaded machine; it ends with the worker's ``ready``), ``arming`` (the worker's loop runs, the
safety supervisor waits for the bench's permissives and a settled loop: run state idle/armed),
then ``running``, ``stopping`` and ``ended``. ``phase_of`` derives it from what the run manager
knows (the run's status, whether ``RunSession.start`` returned, the newest row's run state). A
simulation run has no bench and no loop to arm: ``starting``, ``running``, ``ended``. A run
of a test campaign is ``judging`` between its end and its verdict (``run_manager._judge``).

``CyclePlan.of(campaign, models_dir)``: the planned plant time of the run (cycle duration x
repetitions) and the cycle file's phases, for the progress bar and the phase readout;
``progress(time_s)`` is the fraction of the planned plant time done [0, 1].
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

log = logging.getLogger("hils.app.runs")

BENCH_COMING_UP = "bench coming up"
COMPILING = "compiling"
ARMING = "arming"
RUNNING = "running"
STOPPING = "stopping"
ENDED = "ended"
STARTING = "starting"  # a simulation run's process starting
JUDGING = "judging"  # a test run ended and is being judged (its verdict follows)
# every phase above, as the live messages and their schema state it (hils.app.schemas.live)
RunPhase = Literal[
    "bench coming up", "compiling", "arming", "running", "stopping", "ended", "starting", "judging"
]
# run states of hils.realtime.safety.RunState: idle, armed, running, stopping, stopped, faulted
_RUN_STATE_PHASE = {0: ARMING, 1: ARMING, 2: RUNNING, 3: STOPPING, 4: ENDED, 5: ENDED}


def phase_of(status: str, session_started: bool, run_state: int, mode: str = "hils") -> str:
    """The phase of a run from its status ("created", "starting", "running" or final), whether
    its ``RunSession.start`` returned, and the run state of its newest telemetry row."""
    if mode != "hils":
        return {"created": STARTING, "starting": STARTING, "running": RUNNING}.get(status, ENDED)
    if status in ("created", "starting"):
        return COMPILING if session_started else BENCH_COMING_UP
    if status == "running":
        return _RUN_STATE_PHASE.get(run_state, RUNNING)
    return ENDED


@dataclass(frozen=True)
class CyclePlan:
    """The planned length of a run and its cycle's phases (empty when the file has none)."""

    duration_s: float | None = None  # every repetition [s]
    cycle_duration_s: float | None = None  # one repetition [s]
    phases: list[dict[str, Any]] = field(default_factory=list)  # {"name", "start_s", "end_s"}

    @classmethod
    def of(cls, campaign: Any, models_dir: str | Path | None) -> CyclePlan:
        """From the campaign's cycle file; an unreadable cycle gives an unknown plan (the run
        itself reports the file's error)."""
        from hils.physics.model.cycle import load_cycle

        try:
            cycle = load_cycle(campaign.cycle, Path(models_dir) if models_dir else None)
        except Exception:
            log.warning("cycle %r of the run could not be read for its plan", campaign.cycle)
            return cls()
        one = float(cycle.duration_s)
        phases = [
            {"name": str(p["name"]), "start_s": float(p["start_s"]), "end_s": float(p["end_s"])}
            for p in cycle.metadata.get("phases", [])
            if "name" in p and "start_s" in p and "end_s" in p
        ]
        return cls(one * max(1, int(campaign.repetitions)), one, phases)

    def progress(self, time_s: float | None) -> float | None:
        """Fraction of the planned plant time done, in [0, 1] (None: unknown)."""
        if time_s is None or not self.duration_s or self.duration_s <= 0:
            return None
        return min(1.0, max(0.0, time_s / self.duration_s))
