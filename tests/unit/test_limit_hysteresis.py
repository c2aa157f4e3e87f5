"""The limit spec's hysteresis: a raised warning clears only below warn - hysteresis, the trip
is unchanged; declared, bounded and named like the other limit fields."""

from __future__ import annotations

import pytest

from hils.realtime.limits import WARNING_CLEARED, WARNING_RAISED, LimitTimers
from hils.realtime.safety_config import ConfigError, LimitSpec, SafetyConfig


class _Ratings:
    torque_Nm = 800.0
    speed_rad_per_s = 230.0


class _Bounds:
    stop_torque_off_time_s = 0.1
    stop_disable_time_s = 0.25


def test_a_warning_clears_only_below_its_hysteresis_band() -> None:
    spec = LimitSpec("shaft_torque", "N m", 10.0, 20.0, 0.0, "x", hysteresis=2.0)
    t = LimitTimers([spec], 0.001)
    assert t.check(0, 11.0, True) & WARNING_RAISED
    assert t.check(0, 9.0, True) == 0 and t.warnings == {"shaft_torque"}  # inside the band
    assert t.check(0, 8.5, True) == 0
    assert t.check(0, 8.0, True) == WARNING_CLEARED  # at warn - hysteresis: back
    assert t.warnings == frozenset()
    assert t.check(0, 9.5, True) == 0  # below warn: no new warning
    none = LimitTimers([LimitSpec("shaft_torque", "N m", 10.0, 20.0, 0.0, "x")], 0.001)
    none.check(0, 11.0, True)
    assert none.check(0, 9.9, True) == WARNING_CLEARED  # without hysteresis: at once


def test_hysteresis_is_read_from_the_limit_spec_and_bounded_by_the_warning_level() -> None:
    limits = {"shaft_torque": {"warn_Nm": 600.0, "trip_Nm": 700.0, "hysteresis_Nm": 50.0}}
    cfg = SafetyConfig.from_dict(limits, _Ratings(), 0.02, _Bounds())
    assert cfg.shaft_torque.hysteresis == 50.0
    assert cfg.to_dict()["limits"]["shaft_torque"]["hysteresis_Nm"] == 50.0
    again = SafetyConfig.from_dict(cfg.to_dict()["limits"], _Ratings(), 0.02, _Bounds())
    assert again.shaft_torque == cfg.shaft_torque
    with pytest.raises(ConfigError) as exc:
        SafetyConfig.from_dict(
            {"shaft_torque": {"warn_Nm": 600.0, "trip_Nm": 700.0, "hysteresis_Nm": 600.0}},
            _Ratings(), 0.02, _Bounds(),
        )  # fmt: skip
    assert exc.value.field == "limits.shaft_torque.hysteresis_Nm"
