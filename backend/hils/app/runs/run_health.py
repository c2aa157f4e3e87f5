"""Health and alarms of a HILS run, from the telemetry rows the run manager polls.

``RunHealth(columns)`` is fed every polled block (``feed(rows)``); ``health()`` gives the
numbers a viewer's health strip shows and ``/metrics`` exports, over the last
``WINDOW_ROWS`` rows (about a second at 1 kHz) for the percentiles and the newest row for the
cumulative counters::

    lateness_p99_us, step_time_p99_us, step_time_max_us   (the window)
    missed_periods, can_rx_rejected, can_tx_errors        (cumulative since the loop started)
    feedback_age_ms, bench_state, warning_mask            (newest row)
    steps                                                 (rows seen in this run)

``alarms(events)``: the limits at warning level now (``warning_mask`` bit i is
``LIMIT_NAMES[i]``) and the trips among the run record's events.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from hils.realtime.safety_config import LIMIT_NAMES

WINDOW_ROWS = 1000
STATE_NAMES = ("idle", "armed", "running", "stopping", "stopped", "faulted")
LAST_ROW_COLUMNS = (
    "missed_periods",
    "can_rx_rejected",
    "can_tx_errors",
    "feedback_age_ms",
    "bench_state",
    "warning_mask",
    "run_state",
    "time_s",
)


def state_name(code: int) -> str:
    return STATE_NAMES[code] if 0 <= code < len(STATE_NAMES) else f"state {code}"


class RunHealth:
    def __init__(self, columns: Sequence[str]) -> None:
        self.index = {n: i for i, n in enumerate(columns)}
        self.steps = 0
        self.last: dict[str, float] = {}
        self._lateness: deque[np.ndarray] = deque()
        self._step_time: deque[np.ndarray] = deque()
        self._window = 0

    def feed(self, rows: np.ndarray) -> None:
        if len(rows) == 0 or not self.index:
            return
        self.steps += len(rows)
        newest = rows[-1]
        for name in LAST_ROW_COLUMNS:
            if name in self.index:
                self.last[name] = float(newest[self.index[name]])
        for name, buf in (("lateness_us", self._lateness), ("step_time_us", self._step_time)):
            if name in self.index:
                buf.append(rows[-WINDOW_ROWS:, self.index[name]].copy())
        self._window += min(len(rows), WINDOW_ROWS)
        while self._window > WINDOW_ROWS and len(self._lateness) > 1:
            drop = len(self._lateness.popleft())
            if self._step_time:
                self._step_time.popleft()
            self._window -= drop

    @staticmethod
    def _p99(buf: deque[np.ndarray]) -> float | None:
        if not buf:
            return None
        x = np.concatenate(buf)
        x = x[np.isfinite(x)]
        return float(np.percentile(x, 99)) if len(x) else None

    def health(self) -> dict[str, Any]:
        st = np.concatenate(self._step_time) if self._step_time else np.zeros(0)
        st = st[np.isfinite(st)]
        return {
            "steps": self.steps,
            "lateness_p99_us": self._p99(self._lateness),
            "step_time_p99_us": self._p99(self._step_time),
            "step_time_max_us": float(st.max()) if len(st) else None,
            "missed_periods": self.last.get("missed_periods"),
            "can_rx_rejected": self.last.get("can_rx_rejected"),
            "can_tx_errors": self.last.get("can_tx_errors"),
            "feedback_age_ms": self.last.get("feedback_age_ms"),
            "bench_state": self.last.get("bench_state"),
        }

    def alarms(self, events: Sequence[Sequence[Any]] = ()) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        mask = int(self.last.get("warning_mask", 0) or 0)
        for i, name in enumerate(LIMIT_NAMES):
            if mask >> i & 1:
                out.append({"level": "warning", "limit": name, "text": f"{name} at warning level"})
        for e in events:
            if len(e) >= 3 and e[1] == "trip":
                out.append({"level": "trip", "t_s": e[0], "text": str(e[2])})
        return out
