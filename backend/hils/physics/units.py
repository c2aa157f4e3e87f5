"""Units: the model's SI unit tokens and the units a measured log uses, converted by factor.

A unit token is the spelling used at the end of a model name (``boom_pilot_Pa``,
``motor_speed_rad_per_s``, ``shaft_torque_Nm``). A log's unit (``bar``, ``mm``, ``rpm``,
``L/min``...) converts to the SI token of its quantity as ``si = value * factor + offset``;
``offset`` is non-zero only for a temperature in degrees Celsius. Each entry of ``UNITS`` is one
unit with its quantity, SI token, factor and where the factor comes from: every factor is an
exact definition (SI brochure, 9th edition, tables 8 and 9; NIST SP 811 appendix B for the
pound-force per square inch), nothing is a measured constant.

``convert(values, unit, to_si_token, name=...)`` refuses an unknown unit and a unit of another
quantity with a message that names both: ``unit 'psi' is a pressure, boom_pilot_Pa needs Pa``.
Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_INCH_M = 0.0254  # international inch, exact (1959)
_LBF_N = 4.4482216152605  # pound-force = 0.45359237 kg x 9.80665 m/s^2, exact


@dataclass(frozen=True)
class Unit:
    """One unit: ``si = value * factor + offset`` in ``si_token`` of ``quantity``."""

    token: str
    quantity: str
    si_token: str
    factor: float
    offset: float
    source: str


def _u(token: str, quantity: str, si: str, factor: float, source: str, offset: float = 0.0) -> Unit:
    return Unit(token, quantity, si, factor, offset, source)


_SI = "SI base or coherent derived unit"
#: Every unit known, by its canonical token.
UNITS: dict[str, Unit] = {
    u.token: u
    for u in (
        # pressure
        _u("Pa", "pressure", "Pa", 1.0, _SI),
        _u("kPa", "pressure", "Pa", 1e3, "SI prefix kilo"),
        _u("MPa", "pressure", "Pa", 1e6, "SI prefix mega"),
        _u("bar", "pressure", "Pa", 1e5, "1 bar = 100 kPa (SI brochure, table 8)"),
        _u("mbar", "pressure", "Pa", 1e2, "1 mbar = 100 Pa (SI brochure, table 8)"),
        _u("psi", "pressure", "Pa", _LBF_N / _INCH_M**2, "lbf/in^2, NIST SP 811 B.8 (exact)"),
        # length
        _u("m", "length", "m", 1.0, _SI),
        _u("mm", "length", "m", 1e-3, "SI prefix milli"),
        _u("cm", "length", "m", 1e-2, "SI prefix centi"),
        _u("in", "length", "m", _INCH_M, "international inch (1959), exact"),
        # time
        _u("s", "time", "s", 1.0, _SI),
        _u("ms", "time", "s", 1e-3, "SI prefix milli"),
        _u("us", "time", "s", 1e-6, "SI prefix micro"),
        _u("ns", "time", "s", 1e-9, "SI prefix nano"),
        _u("min", "time", "s", 60.0, "1 min = 60 s (SI brochure, table 8)"),
        _u("h", "time", "s", 3600.0, "1 h = 3600 s (SI brochure, table 8)"),
        # angle
        _u("rad", "angle", "rad", 1.0, _SI),
        _u("deg", "angle", "rad", math.pi / 180.0, "1 deg = pi/180 rad (SI brochure, table 8)"),
        # angular speed
        _u("rad_per_s", "angular speed", "rad_per_s", 1.0, _SI),
        _u("rpm", "angular speed", "rad_per_s", 2.0 * math.pi / 60.0, "1 rev/min = 2 pi/60 rad/s"),
        _u("deg_per_s", "angular speed", "rad_per_s", math.pi / 180.0, "pi/180 rad per s"),
        # velocity
        _u("m_per_s", "velocity", "m_per_s", 1.0, _SI),
        _u("mm_per_s", "velocity", "m_per_s", 1e-3, "SI prefix milli"),
        # torque
        _u("Nm", "torque", "Nm", 1.0, _SI),
        _u("kN_m", "torque", "Nm", 1e3, "SI prefix kilo"),
        # force
        _u("N", "force", "N", 1.0, _SI),
        _u("kN", "force", "N", 1e3, "SI prefix kilo"),
        # volume flow
        _u("m3_per_s", "volume flow", "m3_per_s", 1.0, _SI),
        _u("L_per_min", "volume flow", "m3_per_s", 1e-3 / 60.0, "1 L = 1 dm^3 (SI brochure, t. 8)"),
        # power, energy, electrical
        _u("W", "power", "W", 1.0, _SI),
        _u("kW", "power", "W", 1e3, "SI prefix kilo"),
        _u("J", "energy", "J", 1.0, _SI),
        _u("kJ", "energy", "J", 1e3, "SI prefix kilo"),
        _u("A", "current", "A", 1.0, _SI),
        _u("V", "voltage", "V", 1.0, _SI),
        # temperature (the one offset)
        _u("K", "temperature", "K", 1.0, _SI),
        _u("degC", "temperature", "K", 1.0, "T/K = t/degC + 273.15 (SI brochure 2.3.1)", 273.15),
        # dimensionless
        _u("1", "dimensionless", "1", 1.0, "ratio"),
        _u("percent", "dimensionless", "1", 1e-2, "1 % = 0.01"),
    )
}

#: Other spellings found in logs -> the canonical token (compared after ``strip``).
ALIASES: dict[str, str] = {
    "N_m": "Nm",
    "N m": "Nm",
    "N.m": "Nm",
    "N*m": "Nm",
    "N·m": "Nm",
    "kNm": "kN_m",
    "kN m": "kN_m",
    "kN.m": "kN_m",
    "rad/s": "rad_per_s",
    "1/min": "rpm",
    "U/min": "rpm",
    "r/min": "rpm",
    "deg/s": "deg_per_s",
    "°/s": "deg_per_s",
    "°": "deg",
    "m/s": "m_per_s",
    "mm/s": "mm_per_s",
    "L/min": "L_per_min",
    "l/min": "L_per_min",
    "l_per_min": "L_per_min",
    "m^3/s": "m3_per_s",
    "m3/s": "m3_per_s",
    "%": "percent",
    "µs": "us",
    "°C": "degC",
    "sec": "s",
    "": "1",
    "-": "1",
}
#: SI tokens a model name can end with, longest first (``_m3_per_s`` before ``_s``).
SI_TOKENS: tuple[str, ...] = tuple(
    sorted({u.si_token for u in UNITS.values()} - {"1"}, key=len, reverse=True)
)


class UnitError(ValueError):
    """An unknown unit, or a unit of another quantity than the target's."""


def lookup(unit: str) -> Unit:
    """The ``Unit`` of a spelling (canonical token or alias); ``UnitError`` if unknown."""
    text = unit.strip()
    token = ALIASES.get(text, text)
    if token not in UNITS:
        raise UnitError(f"unknown unit {unit!r} (known: {', '.join(UNITS)})")
    return UNITS[token]


def is_known(unit: str) -> bool:
    try:
        lookup(unit)
    except UnitError:
        return False
    return True


def quantity_of_token(si_token: str) -> str:
    """The quantity an SI token measures (``Pa`` -> pressure)."""
    for u in UNITS.values():
        if u.token == si_token:
            return u.quantity
    raise UnitError(f"{si_token!r} is not an SI unit token")


def token_of_name(name: str) -> str | None:
    """The SI unit token a model name carries (``boom_stroke_m`` -> ``m``); None if none."""
    for token in SI_TOKENS:
        if name.endswith("_" + token) and len(name) > len(token) + 1:
            return token
    return None


def check_unit(unit: str, to_si_token: str, name: str | None = None) -> Unit:
    """The ``Unit`` of ``unit`` if it converts to ``to_si_token``, else ``UnitError``:
    ``unit 'psi' is a pressure, boom_pilot_Pa needs Pa``."""
    u = lookup(unit)
    if u.si_token != to_si_token:
        what = name or f"the target ({quantity_of_token(to_si_token)})"
        article = "an" if u.quantity[0] in "aeiou" else "a"
        raise UnitError(f"unit {unit!r} is {article} {u.quantity}, {what} needs {to_si_token}")
    return u


def convert(
    values: np.ndarray | float, unit: str, to_si_token: str, name: str | None = None
) -> np.ndarray:
    """``values`` in ``unit`` -> float64 array in ``to_si_token`` (``value * factor + offset``).

    ``name`` (the column or signal) goes into the error message of a wrong quantity.
    """
    u = check_unit(unit, to_si_token, name)
    x = np.asarray(values, dtype=np.float64)
    if u.factor == 1.0 and u.offset == 0.0:
        return x.copy()
    return x * u.factor + u.offset
