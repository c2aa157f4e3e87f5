"""The campaign's ``[limits]`` fields as a form shows them: default, range and unit of each,
for one bench (its ratings and stop bounds are the bounds; a campaign can only tighten them).

Derived from the declarations of ``safety_config`` (nothing is restated here): the trip and
warning levels are at most the bench rating of their quantity, persistences in
[0, MAX_REACTION_S], the clamps at most the rating (the speed clamp at most the motor-speed trip
level), the stop ramp and the speed slew at least what brings the default clamp to zero within
the bench's stop bounds. The server enforces the same rules (``SafetyConfig``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .safety_config import (
    LIMIT_DECLARATIONS,
    MAX_REACTION_S,
    UNIT_KEY_SUFFIX,
    RatingsLike,
    SafetyConfig,
    StopBoundsLike,
)


@dataclass(frozen=True)
class LimitField:
    """One ``[limits]`` number: dotted ``path`` (``limits.motor_speed.trip_rad_per_s``), its
    ``unit``, ``description``, the supervisor's ``default`` on this bench, the inclusive range
    (``minimum``/``maximum``; None: unbounded on that side), ``positive`` (must be > 0) and
    ``rule``: the range in words, with the cross-field rules the numbers do not show."""

    path: str
    unit: str
    description: str
    default: float
    minimum: float | None
    maximum: float | None
    positive: bool
    rule: str


def limit_fields(
    ratings: RatingsLike, feedback_timeout_s: float, bounds: StopBoundsLike
) -> list[LimitField]:
    """Every ``[limits]`` number with its default and bounds on a bench."""
    cfg = SafetyConfig.default_for(ratings, feedback_timeout_s, bounds)
    rating = {
        "torque": (ratings.torque_Nm, "N m"),
        "speed": (ratings.speed_rad_per_s, "rad/s"),
    }
    out: list[LimitField] = []
    for d in LIMIT_DECLARATIONS:
        spec = getattr(cfg, d.name)
        top, unit = rating[d.rating]
        sfx = UNIT_KEY_SUFFIX[d.unit]
        base = f"limits.{d.name}"
        out += [
            LimitField(
                f"{base}.warn_{sfx}", d.unit, f"{d.description}: warning level", spec.warn,
                None, top, True, f"> 0, below the trip level, at most the rating {top:g} {unit}",
            ),
            LimitField(
                f"{base}.trip_{sfx}", d.unit, f"{d.description}: trip level", spec.trip, None,
                top, True, f"> 0 and at most the bench rating {top:g} {unit}",
            ),
            LimitField(
                f"{base}.persistence_s", "s", f"{d.description}: time held before it acts",
                spec.persistence_s, 0.0, MAX_REACTION_S, False,
                f"between 0 and {MAX_REACTION_S:g} s",
            ),
            LimitField(
                f"{base}.hysteresis_{sfx}", d.unit,
                f"{d.description}: a raised warning clears this far below its level",
                spec.hysteresis, 0.0, None, False, ">= 0 and below the warning level",
            ),
        ]  # fmt: skip
    ramp_min = cfg.torque_limit_Nm / bounds.stop_torque_off_time_s
    slew_min = cfg.speed_limit_rad_per_s / bounds.stop_disable_time_s
    torque_top = ratings.torque_Nm
    out += [
        LimitField(
            "limits.torque_slew_Nm_per_s", "N m/s", "rate limit of the torque command sent",
            cfg.torque_slew_Nm_per_s, None, None, True, "> 0",
        ),
        LimitField(
            "limits.speed_slew_rad_per_s2", "rad/s^2",
            "rate limit of the speed target sent, also its stop ramp", cfg.speed_slew_rad_per_s2,
            slew_min, None, True,
            f"at least speed clamp / the bench's stop_disable_time_s "
            f"{bounds.stop_disable_time_s * 1e3:g} ms ({slew_min:.6g} with the default clamp)",
        ),
        LimitField(
            "limits.stop_ramp_Nm_per_s", "N m/s", "ramp of the torque command to 0 on a stop",
            cfg.stop_ramp_Nm_per_s, ramp_min, None, True,
            f"at least torque clamp / the bench's stop_torque_off_time_s "
            f"{bounds.stop_torque_off_time_s * 1e3:g} ms ({ramp_min:.6g} with the default clamp)",
        ),
        LimitField(
            "limits.torque_limit_Nm", "N m", "clamp of the torque command sent",
            cfg.torque_limit_Nm, None, torque_top, True,
            f"> 0 and at most the bench rating {torque_top:g} N m; default: the torque-command "
            "trip level",
        ),
        LimitField(
            "limits.speed_limit_rad_per_s", "rad/s", "clamp of the speed target sent",
            cfg.speed_limit_rad_per_s, None, cfg.motor_speed.trip, True,
            "> 0 and at most the motor-speed trip level; default: the motor-speed warning level",
        ),
    ]  # fmt: skip
    return out
