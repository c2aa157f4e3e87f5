"""Units of the model and of measured logs (hils.physics.units): factors, aliases, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hils.physics.units import UNITS, UnitError, convert, lookup, token_of_name


@pytest.mark.parametrize(
    ("value", "unit", "token", "si"),
    [
        (2.5, "bar", "Pa", 2.5e5),
        (3.2, "MPa", "Pa", 3.2e6),
        (600.0, "kPa", "Pa", 6e5),
        (100.0, "psi", "Pa", 689475.7293168361),  # 100 lbf/in^2 (NIST SP 811: 6.894757 kPa)
        (1250.0, "mm", "m", 1.25),
        (12.0, "cm", "m", 0.12),
        (250.0, "ms", "s", 0.25),
        (1500.0, "us", "s", 1.5e-3),
        (2.0, "min", "s", 120.0),
        (180.0, "deg", "rad", math.pi),
        (2000.0, "rpm", "rad_per_s", 209.43951023931956),
        (2000.0, "1/min", "rad_per_s", 209.43951023931956),
        (90.0, "deg/s", "rad_per_s", math.pi / 2),
        (3.0, "rad/s", "rad_per_s", 3.0),
        (70.0, "kN_m", "Nm", 7e4),
        (70.0, "kNm", "Nm", 7e4),
        (510.0, "N_m", "Nm", 510.0),
        (510.0, "N m", "Nm", 510.0),
        (12.0, "kN", "N", 1.2e4),
        (60.0, "L/min", "m3_per_s", 1e-3),
        (60.0, "l/min", "m3_per_s", 1e-3),
        (60.0, "L_per_min", "m3_per_s", 1e-3),
        (45.0, "percent", "1", 0.45),
        (45.0, "%", "1", 0.45),
        (25.0, "degC", "K", 298.15),  # the one offset
    ],
)
def test_conversions(value, unit, token, si):
    assert convert(np.array([value]), unit, token)[0] == pytest.approx(si, rel=1e-14)


def test_every_entry_converts_to_an_si_token_and_says_where_its_factor_comes_from():
    for u in UNITS.values():
        assert UNITS[u.si_token].factor == 1.0 and UNITS[u.si_token].offset == 0.0, u
        assert u.source, u.token
        assert u.factor > 0


def test_psi_is_exactly_the_pound_force_per_square_inch():
    assert lookup("psi").factor == pytest.approx(0.45359237 * 9.80665 / 0.0254**2, rel=1e-15)


def test_a_unit_of_another_quantity_is_refused_naming_both():
    with pytest.raises(UnitError, match=r"unit 'psi' is a pressure, motor_speed_target_rad_per_s"):
        convert([1.0], "psi", "rad_per_s", "motor_speed_target_rad_per_s")


def test_wrong_quantity_message_exactly():
    with pytest.raises(UnitError) as exc:
        convert([1.0], "rpm", "Pa", "boom_pilot_Pa")
    assert str(exc.value) == "unit 'rpm' is an angular speed, boom_pilot_Pa needs Pa"


def test_an_unknown_unit_is_refused_listing_the_known():
    with pytest.raises(UnitError, match=r"unknown unit 'furlong' \(known: Pa, kPa"):
        convert([1.0], "furlong", "m")


@pytest.mark.parametrize(
    ("name", "token"),
    [
        ("boom_stroke_m", "m"),
        ("motor_speed_rad_per_s", "rad_per_s"),
        ("shaft_torque_Nm", "Nm"),
        ("pump1_flow_m3_per_s", "m3_per_s"),
        ("boom_velocity_m_per_s", "m_per_s"),
        ("p1_pressure_Pa", "Pa"),
        ("boom_cylinder_force_N", "N"),
        ("time_s", "s"),
        ("displacement_fraction", None),
    ],
)
def test_token_of_a_model_name(name, token):
    assert token_of_name(name) == token
