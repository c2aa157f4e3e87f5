"""Limits and command-conditioning settings of the safety supervisor (``safety.py``).

A campaign's ``[limits]`` table (every key optional; a missing key takes the default below)::

    [limits]
    motor_speed    = { warn_rad_per_s = 215.0, trip_rad_per_s = 225.0, persistence_s = 0.020 }
    shaft_torque   = { warn_Nm = 620.0, trip_Nm = 720.0, persistence_s = 0.020 }
    torque_command = { warn_Nm = 620.0, trip_Nm = 740.0, persistence_s = 0.010 }
    speed_error    = { warn_rad_per_s = 30.0, trip_rad_per_s = 60.0, persistence_s = 0.200 }
    torque_slew_Nm_per_s = 200000.0
    speed_slew_rad_per_s2 = 2000.0
    stop_ramp_Nm_per_s = 50000.0
    torque_limit_Nm = 740.0          # default: torque_command.trip_Nm
    speed_limit_rad_per_s = 215.0    # default: motor_speed.warn_rad_per_s

The bench settings give the ratings (``BenchRatings(torque_Nm, speed_rad_per_s)``) and the feedback
timeout. Rules (checked for every construction, not only ``from_dict``): numbers finite; levels,
slews and limits > 0; warn < trip; a trip level or output clamp at most the bench rating; the speed
clamp at most the motor-speed trip level; persistence in [0, MAX_REACTION_S]; feedback timeout in
(0, MAX_REACTION_S]. Errors are ``ConfigError(field, reason)`` naming the dotted field, e.g.
``limits.motor_speed.trip_rad_per_s: above the bench rating 230 rad/s (got 240)``; a field that
came from the defaults says so.

The defaults suit the 510 N m / 209 rad/s swing motor of ``models/machines/excavator-20t`` on a
800 N m / 230 rad/s bench; each value's reason is commented where it is declared.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from types import SimpleNamespace
from typing import Any, Protocol

# Longest persistence or feedback timeout accepted [s]: a condition held at trip level for more
# than a second is a sustained overload; a supervisor that waits longer does not protect.
MAX_REACTION_S = 1.0
# Relative float slack of the stop-ramp bound (a ramp computed as clamp / time passes exactly).
RAMP_TOLERANCE = 1e-9

# Key suffix in the [limits] table for each limit unit (project rule: unit token in every key).
UNIT_KEY_SUFFIX = {"rad/s": "rad_per_s", "N m": "Nm"}

DEFAULT_HINT = "default value; set it in the campaign's [limits]"


class ConfigError(ValueError):
    """An invalid safety setting; ``str()`` is ``"<dotted field>: <reason>"``."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


class RatingsLike(Protocol):
    """What the supervisor needs of ``hils.bench.settings.BenchRatings``."""

    @property
    def torque_Nm(self) -> float: ...

    @property
    def speed_rad_per_s(self) -> float: ...


class StopBoundsLike(Protocol):
    """What the supervisor needs of ``hils.bench.settings.SafetyBounds`` (the bench owns them)."""

    @property
    def stop_torque_off_time_s(self) -> float: ...

    @property
    def stop_disable_time_s(self) -> float: ...


@dataclass(frozen=True)
class LimitSpec:
    """One supervised quantity: |value| above ``warn`` warns, above ``trip`` trips, each once it
    has held continuously for ``persistence_s`` (see ``safety.py`` for the exact rule).

    Attributes:
        name: identifier and [limits] key, e.g. ``"motor_speed"``.
        unit: ``"rad/s"`` or ``"N m"``; the table keys are ``warn_<suffix>``/``trip_<suffix>``.
        warn: warning level [unit], > 0.
        trip: trip level [unit], > warn.
        persistence_s: time the condition must hold before warning/tripping [s].
        description: what is measured, for the UI and the run record.
        hysteresis: a raised warning clears only once |value| <= warn - hysteresis [unit]
            (0: at warn; >= 0 and below warn); a trip latches whatever it is.
    """

    name: str
    unit: str
    warn: float
    trip: float
    persistence_s: float
    description: str
    hysteresis: float = 0.0

    @property
    def warn_key(self) -> str:
        return f"warn_{UNIT_KEY_SUFFIX[self.unit]}"

    @property
    def trip_key(self) -> str:
        return f"trip_{UNIT_KEY_SUFFIX[self.unit]}"

    @property
    def hysteresis_key(self) -> str:
        return f"hysteresis_{UNIT_KEY_SUFFIX[self.unit]}"


@dataclass(frozen=True)
class _LimitDeclaration:
    """Declaration of one limit: unit, which bench rating bounds it, defaults, description."""

    name: str
    unit: str
    rating: str  # "torque" or "speed": the bench rating the trip level must not exceed
    warn: float
    trip: float
    persistence_s: float
    description: str


LIMIT_DECLARATIONS = (
    # Motor speed: warn 215 rad/s is 3 % above the motor's 209.44 rad/s (2,000 rpm) maximum, which
    # the inverter's own speed limit holds; trip 225 rad/s leaves 5 rad/s to the bench's 230 rad/s.
    # 20 ms (20 periods) rejects one stale or corrupted resolver sample, not a real overspeed.
    _LimitDeclaration(
        "motor_speed", "rad/s", "speed", 215.0, 225.0, 0.020, "measured motor speed |resolver|"
    ),
    # Shaft torque: the reducer's torque exceeds the motor's 510 N m peak while the swing brakes
    # (the rotor's own inertia torque adds to it): 575 N m in the offline digging cycle (565
    # before the current PI's decoupling feed-forward, issue 14) and ~600 N m in HILS (the loop
    # delay lightly excites the reducer's torsion mode). Warn 620 N m is 7.8 % above the offline
    # peak; trip 720 N m leaves 80 N m (10 %) to the 800 N m rating for
    # torque-meter error. 20 ms spans the dyno torque-lag overshoot and meter noise.
    _LimitDeclaration(
        "shaft_torque", "N m", "torque", 620.0, 720.0, 0.020, "measured shaft torque |meter|"
    ),
    # Torque command: warn 620 N m as the shaft torque; trip 740 N m, 60 N m below the 800 N m
    # rating. 10 ms, shorter than the measured-torque persistence, so a runaway request is cut
    # before the dyno has followed it.
    _LimitDeclaration(
        "torque_command",
        "N m",
        "torque",
        620.0,
        740.0,
        0.010,
        "load torque requested by the plant, before clamping",
    ),
    # Speed error: the swing's reflected inertia (5.48 kg m2) limits the plant to ~100 rad/s2 at
    # the motor, which the bench's 10 Hz speed loop follows within a few rad/s; 30/60 rad/s held
    # 200 ms (two speed-loop periods) means the motor does not follow: current limit, slipping
    # coupling, wrong sign. Reversal transients of tens of ms do not reach it.
    _LimitDeclaration(
        "speed_error",
        "rad/s",
        "speed",
        30.0,
        60.0,
        0.200,
        "speed target sent minus measured speed",
    ),
)
LIMIT_NAMES = tuple(d.name for d in LIMIT_DECLARATIONS)
_DECLARATION_BY_NAME = {d.name: d for d in LIMIT_DECLARATIONS}

# 200 N m per 1 ms period: the full 0..740 N m range in 4 periods (the plant's digging and impact
# torques rise in a few ms and the dyno's torque lag filters anyway), but a one-sample solver
# spike cannot reach the dynamometer as a full-scale step.
DEFAULT_TORQUE_SLEW_NM_PER_S = 200_000.0
# 2 rad/s per period: 20x the ~100 rad/s2 the reflected swing inertia allows at full motor torque,
# and below the ~3,400 rad/s2 the bare 0.15 kg m2 rotor reaches at 510 N m, so every target sent
# is one the motor can follow; only a solver jump is limited.
DEFAULT_SPEED_SLEW_RAD_PER_S2 = 2000.0
# Controlled-stop torque ramp: 50 N m per period, 740 N m to zero in 15 ms. A stop or trip must
# unload the shaft quickly (a lost link must leave no torque on it within the watchdog timeout
# plus 20 ms) yet not as a step: over 15 ms the motor's 10 Hz speed loop takes the load change
# without a speed jolt (the bench's own watchdog also removes torque at its command timeout).
DEFAULT_STOP_RAMP_NM_PER_S = 50_000.0

_SCALAR_KEYS = (
    "torque_slew_Nm_per_s",
    "speed_slew_rad_per_s2",
    "stop_ramp_Nm_per_s",
    "torque_limit_Nm",
    "speed_limit_rad_per_s",
)


@dataclass(frozen=True)
class SafetyConfig:
    """Validated supervisor settings (construction validates; see the module docstring).

    Attributes:
        motor_speed, shaft_torque, torque_command, speed_error: the limits, in declared order.
        torque_slew_Nm_per_s: max rate of change of the torque command sent [N m/s].
        speed_slew_rad_per_s2: max rate of change of the speed target sent, also its stop ramp
            [rad/s^2].
        stop_ramp_Nm_per_s: rate at which a stop or a trip ramps the torque command to 0 [N m/s].
        torque_limit_Nm: clamp of the torque command sent [N m].
        speed_limit_rad_per_s: clamp of the speed target sent [rad/s].
        feedback_timeout_s: bench feedback older than this trips "feedback timeout" [s].
        bench_torque_rating_Nm, bench_speed_rating_rad_per_s: bench ratings the levels obey.
        stop_torque_off_time_s: the bench's bound from a stop or trip to a zero torque command
            [s]; the ramp from the torque clamp must fit in it, and the supervisor forces the
            command to zero when it is reached.
        stop_disable_time_s: the bench's bound from a stop or trip to both drives disabled [s]
            (stop category 1); the speed ramp from the speed clamp must fit in it, and the
            supervisor disables the drives when it is reached.
        defaulted: dotted fields taken from the defaults (for the run record and error hints).
    """

    motor_speed: LimitSpec
    shaft_torque: LimitSpec
    torque_command: LimitSpec
    speed_error: LimitSpec
    torque_slew_Nm_per_s: float
    speed_slew_rad_per_s2: float
    stop_ramp_Nm_per_s: float
    torque_limit_Nm: float
    speed_limit_rad_per_s: float
    feedback_timeout_s: float
    bench_torque_rating_Nm: float
    bench_speed_rating_rad_per_s: float
    stop_torque_off_time_s: float
    stop_disable_time_s: float
    defaulted: tuple[str, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def limits(self) -> tuple[LimitSpec, ...]:
        """The limits in declared order (the order that decides first-cause precedence)."""
        return tuple(getattr(self, name) for name in LIMIT_NAMES)

    @classmethod
    def from_dict(
        cls,
        limits: Mapping[str, Any] | None,
        ratings: RatingsLike,
        feedback_timeout_s: float,
        bounds: StopBoundsLike,
    ) -> SafetyConfig:
        """Config from a campaign's ``[limits]`` table (None or {} = all defaults), the bench
        ratings, the bench feedback timeout [s] and the bench's stop bounds; errors name
        ``limits.<key>...`` (the first one found; ``problems`` lists them all)."""
        return cls(**_gather(limits, ratings, feedback_timeout_s, bounds, _raise))

    @classmethod
    def problems(
        cls,
        limits: Mapping[str, Any] | None,
        ratings: RatingsLike,
        feedback_timeout_s: float,
        bounds: StopBoundsLike,
    ) -> list[ConfigError]:
        """Every rule the ``[limits]`` table breaks (empty: ``from_dict`` succeeds), at most one
        per field, in declaration order. A key that is not a number is checked as its default
        so the rules of the other fields still run."""
        found: list[ConfigError] = []
        seen: set[str] = set()

        def report(err: ConfigError) -> None:
            if err.field not in seen:
                seen.add(err.field)
                found.append(err)

        kwargs = _gather(limits, ratings, feedback_timeout_s, bounds, report)
        if kwargs:
            _validate(SimpleNamespace(**kwargs), report)  # type: ignore[arg-type]
        return found

    @classmethod
    def default_for(
        cls, ratings: RatingsLike, feedback_timeout_s: float, bounds: StopBoundsLike
    ) -> SafetyConfig:
        """All-default config for a bench (campaign without a ``[limits]`` table)."""
        return cls.from_dict(None, ratings, feedback_timeout_s, bounds)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly record; ``from_dict(d["limits"], ratings, d["feedback_timeout_s"])``
        rebuilds an equal config (``defaulted`` aside)."""
        table: dict[str, Any] = {}
        for spec in self.limits:
            table[spec.name] = {
                spec.warn_key: spec.warn,
                spec.trip_key: spec.trip,
                "persistence_s": spec.persistence_s,
            }
            if spec.hysteresis:
                table[spec.name][spec.hysteresis_key] = spec.hysteresis
        for key in _SCALAR_KEYS:
            table[key] = getattr(self, key)
        return {
            "limits": table,
            "limit_units": {s.name: s.unit for s in self.limits},
            "limit_descriptions": {s.name: s.description for s in self.limits},
            "feedback_timeout_s": self.feedback_timeout_s,
            "bench_ratings": {
                "torque_Nm": self.bench_torque_rating_Nm,
                "speed_rad_per_s": self.bench_speed_rating_rad_per_s,
            },
            "stop_bounds": {
                "stop_torque_off_time_s": self.stop_torque_off_time_s,
                "stop_disable_time_s": self.stop_disable_time_s,
            },
            "defaulted": list(self.defaulted),
        }


def _raise(err: ConfigError) -> None:
    raise err


def _gather(
    limits: Mapping[str, Any] | None,
    ratings: RatingsLike,
    feedback_timeout_s: float,
    bounds: StopBoundsLike,
    report: Callable[[ConfigError], None],
) -> dict[str, Any]:
    """The ``SafetyConfig`` fields of a ``[limits]`` table (defaults filled in, not yet
    validated); structural errors go to ``report`` (which raises, or records and goes on with
    the default). Empty when the table itself is not a table."""
    prefix = "limits"
    table: Any = {} if limits is None else limits
    if not isinstance(table, Mapping):
        report(ConfigError(prefix, f"must be a table (got {table!r})"))
        return {}
    known = (*LIMIT_NAMES, *_SCALAR_KEYS)
    for key in table:
        if key not in known:
            report(ConfigError(f"{prefix}.{key}", f"unknown key (known: {', '.join(known)})"))
    defaulted: list[str] = []

    def pick(sub: Mapping[str, Any], key: str, default: float, path: str) -> float:
        if key not in sub:
            defaulted.append(path)
            return default
        try:
            return _number(sub[key], path)
        except ConfigError as exc:
            report(exc)
            return default

    specs: dict[str, Any] = {}
    for d in LIMIT_DECLARATIONS:
        path = f"{prefix}.{d.name}"
        sub = table.get(d.name, {})
        if not isinstance(sub, Mapping):
            report(ConfigError(path, f"must be a table (got {sub!r})"))
            sub = {}
        sfx = UNIT_KEY_SUFFIX[d.unit]
        keys = (f"warn_{sfx}", f"trip_{sfx}", "persistence_s", f"hysteresis_{sfx}")
        for key in sub:
            if key not in keys:
                report(ConfigError(f"{path}.{key}", f"unknown key (known: {', '.join(keys)})"))
        specs[d.name] = LimitSpec(
            d.name,
            d.unit,
            pick(sub, keys[0], d.warn, f"{path}.{keys[0]}"),
            pick(sub, keys[1], d.trip, f"{path}.{keys[1]}"),
            pick(sub, keys[2], d.persistence_s, f"{path}.{keys[2]}"),
            d.description,
            pick(sub, keys[3], 0.0, f"{path}.{keys[3]}") if keys[3] in sub else 0.0,
        )
    defaults = {
        "torque_slew_Nm_per_s": DEFAULT_TORQUE_SLEW_NM_PER_S,
        "speed_slew_rad_per_s2": DEFAULT_SPEED_SLEW_RAD_PER_S2,
        "stop_ramp_Nm_per_s": DEFAULT_STOP_RAMP_NM_PER_S,
        # the clamp follows the trip level: the output never exceeds what would trip if held
        "torque_limit_Nm": specs["torque_command"].trip,
        # never ask for a speed that would raise the motor-speed warning
        "speed_limit_rad_per_s": specs["motor_speed"].warn,
    }
    scalars = {k: pick(table, k, defaults[k], f"{prefix}.{k}") for k in _SCALAR_KEYS}
    return {
        **specs,
        **scalars,
        "feedback_timeout_s": _number(feedback_timeout_s, "bench.feedback_timeout_s"),
        "bench_torque_rating_Nm": _number(ratings.torque_Nm, "bench.ratings.torque_Nm"),
        "bench_speed_rating_rad_per_s": _number(
            ratings.speed_rad_per_s, "bench.ratings.speed_rad_per_s"
        ),
        "stop_torque_off_time_s": _number(
            bounds.stop_torque_off_time_s, "bench.safety.stop_torque_off_time_s"
        ),
        "stop_disable_time_s": _number(
            bounds.stop_disable_time_s, "bench.safety.stop_disable_time_s"
        ),
        "defaulted": tuple(defaulted),
    }


def _number(value: Any, path: str) -> float:
    """``value`` as a finite float, else ConfigError naming the dotted ``path``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(path, f"must be a number (got {value!r})")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(path, f"must be finite (got {v})")
    return v


def _validate(c: SafetyConfig, report: Callable[[ConfigError], None] = _raise) -> None:
    """Give ``report`` each rule ``c`` breaks (fields in declaration order); the default
    ``report`` raises the first. ``c`` may be any object with ``SafetyConfig``'s attributes."""

    def fail(path: str, reason: str) -> None:
        hint = f" ({DEFAULT_HINT})" if path in c.defaulted else ""
        report(ConfigError(path, reason + hint))

    def positive(value: Any, path: str) -> float:
        try:
            v = _number(value, path)
        except ConfigError as exc:
            report(exc)
            return math.nan
        if v <= 0.0:
            fail(path, f"must be > 0 (got {v:g})")
        return v

    torque_rating = positive(c.bench_torque_rating_Nm, "bench.ratings.torque_Nm")
    speed_rating = positive(c.bench_speed_rating_rad_per_s, "bench.ratings.speed_rad_per_s")
    ratings = {"torque": (torque_rating, "N m"), "speed": (speed_rating, "rad/s")}
    timeout = positive(c.feedback_timeout_s, "bench.feedback_timeout_s")
    if timeout > MAX_REACTION_S:
        fail("bench.feedback_timeout_s", f"must be <= {MAX_REACTION_S:g} s (got {timeout:g})")
    for name in LIMIT_NAMES:
        spec = getattr(c, name)
        d = _DECLARATION_BY_NAME[name]
        if not isinstance(spec, LimitSpec) or spec.name != name or spec.unit != d.unit:
            report(ConfigError(f"limits.{name}", f"must be a LimitSpec named {name!r} in {d.unit}"))
            continue
        path = f"limits.{name}"
        warn = positive(spec.warn, f"{path}.{spec.warn_key}")
        trip = positive(spec.trip, f"{path}.{spec.trip_key}")
        if warn >= trip:
            fail(
                f"{path}.{spec.warn_key}", f"must be below {spec.trip_key} {trip:g} (got {warn:g})"
            )
        rating, unit = ratings[d.rating]
        if trip > rating:
            fail(
                f"{path}.{spec.trip_key}",
                f"above the bench rating {rating:g} {unit} (got {trip:g})",
            )
        persistence = 0.0
        try:
            persistence = _number(spec.persistence_s, f"{path}.persistence_s")
        except ConfigError as exc:
            report(exc)
        if not 0.0 <= persistence <= MAX_REACTION_S:
            fail(
                f"{path}.persistence_s",
                f"must be in [0, {MAX_REACTION_S:g}] s (got {persistence:g})",
            )
        hyst = getattr(spec, "hysteresis", 0.0)
        if not (isinstance(hyst, int | float) and 0.0 <= hyst < warn):
            fail(
                f"{path}.{spec.hysteresis_key}",
                f"must be >= 0 and below {spec.warn_key} {warn:g} (got {hyst!r})",
            )
    for key in _SCALAR_KEYS[:3]:
        positive(getattr(c, key), f"limits.{key}")
    torque_limit = positive(c.torque_limit_Nm, "limits.torque_limit_Nm")
    if torque_limit > torque_rating:
        fail(
            "limits.torque_limit_Nm",
            f"above the bench rating {torque_rating:g} N m (got {torque_limit:g})",
        )
    speed_limit = positive(c.speed_limit_rad_per_s, "limits.speed_limit_rad_per_s")
    if speed_limit > c.motor_speed.trip:
        fail(
            "limits.speed_limit_rad_per_s",
            f"above limits.motor_speed.trip_rad_per_s {c.motor_speed.trip:g} rad/s, a target the "
            f"supervisor would trip on (got {speed_limit:g})",
        )
    _validate_stop_ramps(c, torque_limit, speed_limit, fail)


def _validate_stop_ramps(
    c: SafetyConfig, torque_limit: float, speed_limit: float, fail: Callable[[str, str], None]
) -> None:
    """The campaign's stop ramps fit inside the bench's stop bounds (a campaign can only make a
    stop faster): from the torque clamp to zero within ``stop_torque_off_time_s``, from the
    speed clamp to zero within ``stop_disable_time_s``."""
    torque_off = _number(c.stop_torque_off_time_s, "bench.safety.stop_torque_off_time_s")
    disable = _number(c.stop_disable_time_s, "bench.safety.stop_disable_time_s")
    if not 0.0 < torque_off <= disable <= MAX_REACTION_S:
        fail(
            "bench.safety",
            f"need 0 < stop_torque_off_time_s {torque_off:g} <= stop_disable_time_s {disable:g}"
            f" <= {MAX_REACTION_S:g} s",
        )
        return
    ramp_min = torque_limit / torque_off
    if c.stop_ramp_Nm_per_s < ramp_min * (1.0 - RAMP_TOLERANCE):
        fail(
            "limits.stop_ramp_Nm_per_s",
            f"must be at least {ramp_min:.6g} N m/s: a stop from the {torque_limit:g} N m torque "
            f"clamp must reach zero within the bench's stop_torque_off_time_s "
            f"{torque_off * 1e3:g} ms (got {c.stop_ramp_Nm_per_s:g})",
        )
    slew_min = speed_limit / disable
    if c.speed_slew_rad_per_s2 < slew_min * (1.0 - RAMP_TOLERANCE):
        fail(
            "limits.speed_slew_rad_per_s2",
            f"must be at least {slew_min:.6g} rad/s^2: a stop from the {speed_limit:g} rad/s "
            f"speed clamp must reach zero within the bench's stop_disable_time_s "
            f"{disable * 1e3:g} ms (got {c.speed_slew_rad_per_s2:g})",
        )


assert [f.name for f in fields(SafetyConfig)][:4] == list(LIMIT_NAMES)  # declared order
