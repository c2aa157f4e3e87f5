"""What a step's entry or exit does, for the worker and the offline loop of a test alike.

* every entry and exit: an event (kind ``step``: "step 2/5 'settle' (wait) started", "...
  completed", "... timed out after 5 s"), so the run's journal tells the sequence;
* a set_parameter entry: its writes into the running plant (``HilsPlant.write``) and an event
  (kind ``parameter``);
* a fault step: the fault on at its entry, off at its exit (kind ``fault`` events, their times
  the plant time at which the loop applied them). ``feedback_loss`` and ``speed_offset`` are
  the loop's own: ``sense`` holds the readings and ages the feedback from the fault's start, and
  adds the offset, for the worker and the offline loop alike;
  the bench faults go to ``bench_fault(changes)``: the virtual bench's control channel in a
  HILS run, the bench model in the offline loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .hils_plant import HilsPlant
from .sequence_player import Transition
from .sequence_steps import BENCH_FAULTS

BenchFault = Callable[[dict[str, Any]], None]


class SequenceActions:
    """The loop-side state of the faults a sequence injects, and the transitions' effects."""

    def __init__(self, plant: HilsPlant, bench_fault: BenchFault | None) -> None:
        self.plant = plant
        self.bench_fault = bench_fault
        self.n_steps = len(plant.schedule.plans)
        self.feedback_lost = False
        self.speed_offset_rad_per_s = 0.0
        self.events: list[tuple[float, str, str]] = []
        self._held: tuple[float, float, float, float] | None = None  # speed, torque, age, since

    def take_events(self) -> list[tuple[float, str, str]]:
        """The events queued since the last call."""
        out, self.events = self.events, []
        return out

    def sense(
        self, speed: float, torque: float, age_s: float, now_s: float, stale: bool = False
    ) -> tuple[float, float, float]:
        """The readings the plant and the supervisor get this period: while no feedback
        reaches the loop (a feedback_loss fault, or ``stale``: the offline bench's frozen
        counter) the readings as they were when it stopped and the feedback age growing from
        then; plus a speed_offset fault's offset [rad/s]."""
        if self.feedback_lost or stale:
            if self._held is None:
                self._held = (speed, torque, age_s, now_s)
            speed, torque, age0, since = self._held
            age_s = age0 + (now_s - since)
        else:
            self._held = None
        return speed + self.speed_offset_rad_per_s, torque, age_s

    def apply(self, transitions: list[Transition]) -> None:
        """Act on the player's transitions (queued as events in ``events``)."""
        for tr in transitions:
            p, st = tr.plan, tr.plan.step
            label = f"step {p.index + 1}/{self.n_steps} {st.name!r} ({st.kind})"
            if tr.entered:
                self.events.append((tr.t_s, "step", f"{label} started"))
                for w in p.writes:
                    self.plant.write(w)
                if p.writes:
                    self.events.append(
                        (tr.t_s, "parameter", f"{st.parameter} = {st.value:g} ({len(p.writes)} "
                         "packed entries written)")
                    )  # fmt: skip
                if st.kind == "fault":
                    self._fault(st.fault, st.value, True, tr.t_s)
                continue
            if st.kind == "fault":
                self._fault(st.fault, st.value, False, tr.t_s)
            outcome = self.plant.player.outcomes[p.index]
            if outcome == "timeout":
                self.events.append(
                    (tr.t_s, "step", f"{label} timed out after {st.timeout_s:g} s "
                     f"({st.signal} {st.op} {st.level:g} never held {st.hold_s:g} s)")
                )  # fmt: skip
            elif p.n_rows:
                self.events.append((tr.t_s, "step", f"{label} {outcome}"))

    def end(self, t_s: float) -> None:
        """The run ends: clear a fault still on (the bench's is cleared by its owner too)."""
        if self.feedback_lost or self.speed_offset_rad_per_s:
            self.events.append((t_s, "fault", "sequence faults cleared at the end of the run"))
        self.feedback_lost = False
        self.speed_offset_rad_per_s = 0.0

    def _fault(self, fault: str, value: float, on: bool, t_s: float) -> None:
        where = "virtual bench" if fault in BENCH_FAULTS else "plant input"
        if fault == "feedback_loss":
            self.feedback_lost = on
        elif fault == "speed_offset":
            self.speed_offset_rad_per_s = value if on else 0.0
        elif self.bench_fault is not None:
            self.bench_fault({fault: on})
        else:
            self.events.append((t_s, "fault", f"{fault} not injected: no bench control channel"))
            return
        what = f"{fault} {value:g} rad/s" if fault == "speed_offset" else fault
        self.events.append((t_s, "fault", f"{what} {'injected' if on else 'cleared'} ({where})"))
