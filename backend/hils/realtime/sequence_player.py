"""The per-period cursor over a compiled schedule (``test_sequence.Schedule``).

Each period of a running plant: ``inputs()`` gives the row of the coming plant step, the plant
steps, then ``after_step(signals, t_s)`` moves on: one row, or to the end of a wait's plan when
its condition has held ``wait_hold_rows`` consecutive steps. Leaving a plan enters the next
(and any plan of no rows after it, a set_parameter). Entries and exits are queued as
``Transition``s for the loop to act on at the start of its next period (``take``): the
parameter writes, the faults, the events. Nothing here allocates per period but a transition.

Outcomes per step: "not reached", "running", "completed", "timeout" (a wait whose condition
never held), "stopped" (the run ended inside it). A timeout with ``on_timeout = "stop"`` sets
``stop_requested``: the loop stops the run, controlled.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .test_sequence import Schedule, StepPlan


class Transition(NamedTuple):
    """Plan ``plan`` was entered (``entered`` True) or left at plant time ``t_s``."""

    plan: StepPlan
    entered: bool
    t_s: float


class SequencePlayer:
    """Cursor, wait state and outcomes of one run of a schedule."""

    def __init__(self, schedule: Schedule) -> None:
        self.schedule = schedule
        self.plans = schedule.plans
        self.pilots = schedule.pilots
        self.speeds = schedule.speed_targets
        self.row = 1  # the row of the coming plant step
        self.index = -1  # the plan being played (-1: before the first; len: after the last)
        self.step_start_s = 0.0
        self.outcomes = ["not reached"] * len(self.plans)
        self.transitions: list[Transition] = []
        self.finished = False
        self.stop_requested = False
        self._held = 0  # consecutive steps the current wait's condition held
        self._enter(0, 0.0)

    # ------------------------------------------------------------------ the loop's side
    def inputs(self) -> tuple[np.ndarray, float]:
        """(pilots [Pa], motor speed target [rad/s]) of the coming plant step."""
        r = min(self.row, self.schedule.last_row)
        return self.pilots[r], float(self.speeds[r])

    def speed_target(self) -> float:
        return float(self.speeds[min(self.row, self.schedule.last_row)])

    def after_step(self, signals: np.ndarray, t_s: float) -> None:
        """The plant has stepped row ``row`` (its time is now ``t_s``): move on."""
        if self.finished:
            return
        plan = self.plans[self.index]
        met = False
        if plan.wait_signal >= 0:
            x = float(signals[plan.wait_signal])
            if plan.wait_abs:
                x = abs(x)
            if (x - plan.wait_level) * plan.wait_sign > 0.0:
                self._held += 1
                met = self._held >= plan.wait_hold_rows
            else:
                self._held = 0
        self.row += 1
        end = plan.start_row + plan.n_rows
        if met:
            self.row = end
        if self.row >= end:
            timed_out = plan.wait_signal >= 0 and not met
            self.outcomes[self.index] = "timeout" if timed_out else "completed"
            self.transitions.append(Transition(plan, False, t_s))
            if timed_out and plan.step.on_timeout == "stop":
                self.stop_requested = True
                self.finished = True
                self.index = len(self.plans)
                return
            self._enter(self.index + 1, t_s)

    def take(self) -> list[Transition]:
        """The transitions queued since the last call (the loop acts on each)."""
        out, self.transitions = self.transitions, []
        return out

    def end(self) -> None:
        """The run ended: a step still running is "stopped"."""
        for i, o in enumerate(self.outcomes):
            if o == "running":
                self.outcomes[i] = "stopped"

    @property
    def step_index(self) -> int:
        """The plan played now (-1 when finished)."""
        return self.index if 0 <= self.index < len(self.plans) else -1

    # ------------------------------------------------------------------ plans
    def _enter(self, i: int, t_s: float) -> None:
        while i < len(self.plans):
            plan = self.plans[i]
            self.index, self.step_start_s, self._held = i, t_s, 0
            self.transitions.append(Transition(plan, True, t_s))
            if plan.n_rows:
                self.outcomes[i] = "running"
                self.row = plan.start_row
                return
            self.outcomes[i] = "completed"  # no rows: its entry is all it does
            self.transitions.append(Transition(plan, False, t_s))
            i += 1
        self.index = len(self.plans)
        self.finished = True
