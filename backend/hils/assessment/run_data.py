"""What an evaluation reads of a finished run: its record, its trace and its steps' times.

A step's times come from the trace's worker columns (``realtime/columns.py``): the rows of step
i are those with ``step_index == i``; the step started at ``time_s - step_time_s`` of its first
row (the plant time at its entry) and ended at the ``time_s`` of its last. A step without rows
(a set_parameter, or one never reached) starts and ends where the step before it ended. Its
outcome is the worker's (``statistics.sequence.outcomes``: completed, timeout, stopped, not
reached) where the record has it, else what the rows say.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hils.realtime.campaign import Campaign
from hils.realtime.run_record import TRACE_PARQUET, read_record
from hils.realtime.test_sequence import steps_of


@dataclass(frozen=True)
class StepTimes:
    """Step ``index`` of the run: plant times [s] of its entry and its end, its outcome."""

    index: int
    name: str
    kind: str
    start_s: float
    end_s: float
    status: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "name": self.name,
            "kind": self.kind,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "status": self.status,
        }


@dataclass
class RunData:
    """A finished run: ``record`` (run.json), ``trace`` (columns), ``steps``, its campaign."""

    run_dir: Path
    record: dict[str, Any]
    campaign: Campaign
    trace: dict[str, np.ndarray]
    steps: list[StepTimes] = field(default_factory=list)

    @property
    def statistics(self) -> dict[str, Any]:
        return dict(self.record.get("statistics") or {})

    def step(self, name: str | None) -> StepTimes | None:
        """The step of that name; None: the whole run as one pseudo-step."""
        if name is None:
            t = self.trace.get("time_s", np.zeros(0))
            end = float(t[-1]) if len(t) else 0.0
            return StepTimes(-1, "run", "run", 0.0, end, self.record.get("status", ""))
        return next((s for s in self.steps if s.name == name), None)


def load_run(run_dir: Path, campaign: Campaign) -> RunData:
    """The run's record, trace (empty when it has none) and steps."""
    from hils.traces import read_trace

    record = read_record(run_dir)
    p = run_dir / TRACE_PARQUET
    trace = read_trace(p) if p.exists() else {}
    if "time_s" in trace:
        trace["time_s"] = monotonic_time(trace["time_s"], campaign.dt_s)
    data = RunData(run_dir, record, campaign, trace)
    data.steps = step_times(campaign, trace, data.statistics)
    return data


def monotonic_time(t: np.ndarray, dt_s: float) -> np.ndarray:
    """The plant time made strictly increasing: a row at which the plant did not advance (the
    stop ramp after a trip or the cycle's end, while the loop went on) is one period after the
    row before it, so what the loop did after the plant stopped keeps its place in time."""
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2:
        return t
    still = np.concatenate([[False], np.diff(t) <= 0.0])
    if not still.any():
        return t
    out = t.copy()
    for k in np.flatnonzero(still):
        out[k] = out[k - 1] + dt_s
    return out


def step_times(
    c: Campaign, trace: dict[str, np.ndarray], statistics: dict[str, Any]
) -> list[StepTimes]:
    """Each step's times and outcome (module docstring)."""
    outcomes = list((statistics.get("sequence") or {}).get("outcomes") or [])
    t = trace.get("time_s")
    idx = trace.get("step_index")
    since = trace.get("step_time_s")
    out: list[StepTimes] = []
    prev_end = 0.0
    for i, st in enumerate(steps_of(c)):
        start = end = prev_end
        rows = np.flatnonzero(idx == i) if t is not None and idx is not None else np.zeros(0, int)
        if len(rows) and t is not None:
            first, last = int(rows[0]), int(rows[-1])
            start = float(t[first] - (since[first] if since is not None else 0.0))
            end = float(t[last])
        status = outcomes[i] if i < len(outcomes) else ("completed" if len(rows) else "")
        if not status:
            status = "completed" if st.kind == "set_parameter" and out else "not reached"
        out.append(StepTimes(i, st.name, st.kind, start, end, status))
        prev_end = end
    return out


def sha256_of_file(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return ""


def sha256_of_document(doc: Any) -> str:
    """The hash of a JSON document in its canonical form (sorted keys, no spaces)."""
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()
