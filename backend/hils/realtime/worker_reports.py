"""What the HILS worker reports: misses, bench fault details, events, the final statistics.

A mixin of ``worker.HilsLoop`` (it uses the loop's attributes: ``plant``, ``safety``,
``link``, ``journal``, ``cfg``...), kept apart so the loop itself stays readable. Every method
here runs only when something happens (a miss, a fault, an event) or once at the end.
"""

from __future__ import annotations

import contextlib
import time
from typing import Any

from hils.bench.fault_codes import describe
from hils.timing.clock import PeriodicClock

from .worker_journal import write_tail

NS_PER_S = 1_000_000_000
MISS_EVENTS_PER_S = 20  # misses reported one by one up to this rate, then only counted
PHASES = ("receive", "plant", "safety", "send", "telemetry")


class WorkerReports:
    link_errors: tuple[type[BaseException], ...] = ()  # set by the loop: a lost bench link
    # the loop's attributes this mixin reads (set by ``HilsLoop.__init__``)
    plant: Any
    safety: Any
    link: Any
    journal: Any
    cfg: Any
    bus: Any
    ring: Any
    dt_s: float
    columns: list[str]
    fault_names: dict[int, str]
    fault_codes_seen: tuple[int, int]
    pending_events: list[tuple[float, str, str]]
    lateness_us: Any
    step_time_us: Any
    realtime: dict[str, Any]
    link_lost: str
    parent_lost: bool
    start_refused: str
    last_recorded_loop_s: float
    misses_reported: int
    poller: Any
    actions: Any
    fault_channel: Any
    misses_this_second: int
    miss_second: int

    def _send(self, msg: tuple) -> None:
        raise NotImplementedError  # the loop's pipe to its parent

    def _lose_bench(self, exc: BaseException) -> None:
        raise NotImplementedError  # the loop's bench-link-lost trip

    def _miss(
        self,
        t_ns: int,
        skipped: int,
        lateness_ns: int,
        step_ns: int,
        phases: list[int],
        clock: PeriodicClock,
    ) -> None:
        """A skipped period or a late wake: what the worker saw, to the parent (which adds what
        the host did, ``HostMonitor``) and into the journal. Rate limited."""
        self.misses_reported += 1
        second = t_ns // NS_PER_S
        if second != self.miss_second:
            self.miss_second, self.misses_this_second = second, 0
        self.misses_this_second += 1
        if self.misses_this_second > MISS_EVENTS_PER_S:
            return
        info = {
            "t_ns": t_ns,
            "t_s": self.plant.time_s,
            "loop_time_s": clock.deadline_index * self.dt_s,
            "skipped": skipped,
            "lateness_us": lateness_ns / 1000.0,
            "step_us": step_ns / 1000.0,
            "phases_us": {n: p / 1000.0 for n, p in zip(PHASES, phases, strict=True)},
            "period_us": clock.period_ns / 1000.0,
        }
        text = (
            f"{skipped} period(s) skipped, woke {lateness_ns / 1000:.0f} us late, previous "
            f"step {step_ns / 1000:.0f} us"
        )
        self.journal.events([(self.plant.time_s, "miss", text)], t_ns)
        self._send(("miss", info))

    def _fault_details(self) -> None:
        """The bench's fault codes, their meaning and recovery step, for the trip texts."""
        codes = self.link.fault_codes
        if codes == self.fault_codes_seen:
            return
        self.fault_codes_seen = codes
        details = self.safety.fault_details
        for key, code in zip(("inverter_fault", "dyno_fault"), codes, strict=True):
            details[key] = describe(code, self.fault_names).text() if code else ""

    def _flush_events(self, plant_error: str) -> None:
        events = self.pending_events  # first: a command's origin precedes what it caused
        events += [(e.t_s, e.kind, e.text) for e in self.safety.drain_events()]
        self.pending_events = []
        if plant_error and any(e[1] == "trip" and "solver" in e[2] for e in events):
            events.append((self.plant.time_s, "solver", plant_error))
        self.journal.events(events, time.monotonic_ns())
        self._send(("events", events))

    def _shutdown(self, clock: PeriodicClock) -> None:
        """Disabled zero commands are the last frames; then the statistics go to the parent."""
        now = time.monotonic_ns()
        if not self.link_lost:
            try:
                self.link.send_commands(0.0, 0.0, False, now)
                self.link.next_heartbeat_ns = 0
                self.link.send_heartbeat_if_due(int(self.safety.state), now)
            except self.link_errors as exc:
                self._lose_bench(exc)
        self.plant.player.end()
        self.actions.end(self.plant.time_s)
        self.pending_events += self.actions.take_events()
        self._flush_events(self.plant.error)
        trip = self.safety.first_trip
        stats = {
            "state": self.safety.state.name.lower(),
            "first_trip": trip.to_dict() if trip else None,
            "trips": [t.to_dict() for t in self.safety.trips],
            "plant_steps": self.plant.steps,
            "plant_time_s": self.plant.time_s,
            "plant_error": self.plant.error,
            "start_refused": self.start_refused,
            "periods": clock.periods,
            "missed_periods": clock.misses,
            "overruns": clock.overruns,
            "lateness_us": self.lateness_us.to_dict(),
            "step_time_us": self.step_time_us.to_dict(),
            "can_round_trip_us": self.link.round_trip_us.to_dict(),
            "can": self.link.counters(),
            "realtime": self.realtime,
            "safety": self.safety.config.to_dict(),
            "link_lost": self.link_lost,
            "parent_lost": self.parent_lost,
            "last_recorded_loop_time_s": self.last_recorded_loop_s,
            "miss_reports": self.misses_reported,
            "sequence": {"outcomes": list(self.plant.player.outcomes)},
            "bench_faults": {
                drive: describe(code, self.fault_names).to_dict()
                for drive, code in zip(("inverter", "dyno"), self.fault_codes_seen, strict=True)
                if code
            },
        }
        if self.parent_lost:  # nobody records the ring any more: keep its rows ourselves
            stats["tail_rows"] = write_tail(
                self.cfg.run_dir, self.ring.rows_since(self.ring.durable), self.columns
            )
        if self.fault_channel is not None:
            stats["bench_fault_channel"] = {
                "sent": self.fault_channel.sent,
                "send_errors": self.fault_channel.send_errors,
            }
            self.fault_channel.close()
        self.journal.final(stats)
        self._send(("final", stats))
        if self.poller is not None:
            self.poller.stop()
        try:
            with contextlib.suppress(*self.link_errors):
                self.bus.shutdown()
        finally:
            self.ring.close()
            self.journal.close()
