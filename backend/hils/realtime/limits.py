"""Supervised conditions of ``safety.SafetySupervisor``: names and precedence, the ``Trip``
record, and the persistence timers of the limits.

Persistence rule: a condition must be continuously true for persistence_s; it warns/trips on the
first update at which the accumulated time >= persistence_s. Each update at which the condition
is true adds dt_s (the first true update already counts one dt_s); an update at which it is
false resets the timer to 0. Time is counted in updates:

    n = max(1, ceil(persistence_s / dt_s - PERSISTENCE_TOLERANCE_STEPS))

consecutive true updates. The tolerance absorbs float error: 50 ms at dt 1 ms gives
0.05 / 0.001 = 50.000000000000004, which trips at step 50, not 51. A persistence that is not a
multiple of dt_s rounds up (2.5 ms at 1 ms: step 3); persistence 0 trips at the first true update.

Warn and trip have one timer each, both with the limit's persistence: the warn timer runs while
NOT (|value| <= warn), the trip timer while NOT (|value| <= trip), so a NaN value counts as
exceeded and the warning is raised at the latest at the trip update. Counters saturate at n.

Hysteresis (``LimitSpec.hysteresis``, the limit spec's ``hysteresis_<unit>``): once raised, a
warning stays while NOT (|value| <= warn - hysteresis), so a value hovering at the warning
level does not raise and clear it every few periods (each raise is an alarm on the console).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from .safety_config import LimitSpec

# Float tolerance of the persistence count, in periods (see the module docstring).
PERSISTENCE_TOLERANCE_STEPS = 1e-6

# Bits of the code ``LimitTimers.check`` returns (0: nothing to report, the steady case).
WARNING_RAISED = 1  # the warn timer reached n at this update
WARNING_CLEARED = 2  # the value is back at or below warn after a raised warning
AT_TRIP = 4  # the trip timer is at n (returned at every update while it stays there)

# Non-limit conditions in precedence order: (name, cause); the limits follow, index 4 + i.
FLAG_CONDITIONS = (
    ("feedback_timeout", "feedback timeout"),
    ("inverter_fault", "inverter fault"),
    ("dyno_fault", "dynamometer fault"),
    ("solver_health", "solver health"),
)
LIMIT_BASE = len(FLAG_CONDITIONS)
ESTOP_NAME = "estop"


class Trip(NamedTuple):
    """A condition that reached its trip level.

    ``cause``: human text ("feedback timeout", "motor_speed limit", "estop"); ``limit_name``: the
    condition id (a limit name, a FLAG_CONDITIONS name, "estop" or an external name); ``value``
    and ``level`` in the condition's unit (flags: 1.0 and 0.0); ``t_s``: update time.
    """

    cause: str
    limit_name: str
    value: float
    level: float
    t_s: float

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly (a non-finite value becomes None)."""

        def finite(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {
            "cause": self.cause,
            "limit_name": self.limit_name,
            "value": finite(self.value),
            "level": finite(self.level),
            "t_s": finite(self.t_s),
        }


def flag_detail(
    name: str,
    value: float,
    level: float,
    solver_ok: bool,
    torque_ok: bool,
    speed_ok: bool,
    good_torque_Nm: float,
    good_speed_rad_per_s: float,
) -> str:
    """Event text of a FLAG_CONDITIONS trip (``value``/``level``: feedback age/timeout [s])."""
    details = []
    if name == "feedback_timeout":
        details.append(f"feedback age {value * 1e3:.1f} ms > {level * 1e3:g} ms")
    if not solver_ok:
        details.append("solver_ok false")
    if not torque_ok:
        details.append(f"non-finite torque request, last good {good_torque_Nm:g} N m")
    if not speed_ok:
        details.append(f"non-finite speed request, last good {good_speed_rad_per_s:g} rad/s")
    return "; ".join(details)


def persistence_steps(persistence_s: float, dt_s: float) -> int:
    """Consecutive true updates a condition needs to warn/trip (rule: module docstring)."""
    return max(1, math.ceil(persistence_s / dt_s - PERSISTENCE_TOLERANCE_STEPS))


class LimitTimers:
    """Warn/trip timers of ``specs`` (index i = position in ``specs``); preallocated lists."""

    def __init__(self, specs: Sequence[LimitSpec], dt_s: float) -> None:
        self.specs = tuple(specs)
        self.steps = [persistence_steps(s.persistence_s, dt_s) for s in self.specs]
        self._warn_levels = [s.warn for s in self.specs]
        self._clear_levels = [s.warn - s.hysteresis for s in self.specs]
        self._trip_levels = [s.trip for s in self.specs]
        self._warn_counts = [0] * len(self.specs)
        self._trip_counts = [0] * len(self.specs)
        self._warning_on = [False] * len(self.specs)
        self.mask = 0  # bit i set while limit i warns

    @property
    def warnings(self) -> frozenset[str]:
        return frozenset(s.name for s, on in zip(self.specs, self._warning_on, strict=True) if on)

    def check(self, i: int, value: float, active: bool) -> int:
        """Advance the timers of limit i with ``value`` (already absolute); ``active`` False
        counts as a false condition. Returns WARNING_RAISED | AT_TRIP bits or WARNING_CLEARED."""
        level = self._clear_levels[i] if self._warning_on[i] else self._warn_levels[i]
        if active and not value <= level:
            code = 0
            steps = self.steps[i]
            n = self._warn_counts[i]
            if n < steps:
                n += 1
                self._warn_counts[i] = n
                if n == steps:
                    self._warning_on[i] = True
                    self.mask |= 1 << i
                    code = WARNING_RAISED
            if not value <= self._trip_levels[i]:
                n = self._trip_counts[i]
                if n < steps:
                    n += 1
                    self._trip_counts[i] = n
                if n == steps:
                    code |= AT_TRIP
            else:
                self._trip_counts[i] = 0
            return code
        if self._warn_counts[i]:
            self._warn_counts[i] = 0
            self._trip_counts[i] = 0
            if self._warning_on[i]:
                self._warning_on[i] = False
                self.mask &= ~(1 << i)
                return WARNING_CLEARED
        return 0

    def warning_text(self, i: int, value: float) -> str:
        s = self.specs[i]
        return (
            f"{s.name}: {value:.6g} {s.unit} above warn {s.warn:g} {s.unit} "
            f"for {s.persistence_s * 1e3:g} ms"
        )

    def cleared_text(self, i: int) -> str:
        s = self.specs[i]
        return f"{s.name}: back at or below {s.warn - s.hysteresis:g} {s.unit}"

    def trip_text(self, i: int, value: float) -> str:
        s = self.specs[i]
        return (
            f"|{s.name}| {value:.6g} {s.unit} above trip {s.trip:g} {s.unit} "
            f"for {s.persistence_s * 1e3:g} ms"
        )
