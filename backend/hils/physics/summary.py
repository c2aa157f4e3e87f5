"""Summary figures of a run: load torque at the shaft, swing energy, extremes."""

from __future__ import annotations

import numpy as np

from .machine import CYLINDERS


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def summarize(signals: dict[str, np.ndarray]) -> dict[str, float]:
    """Peak and RMS shaft torque [N m], swing energy delivered and recovered at the motor
    shaft [J] (power ``T_shaft * omega_m``: positive = the motor drives the swing, negative =
    the swing drives the motor, i.e. braking energy available for regeneration), max strokes
    [m] and max pressures [Pa]."""
    t = signals["time_s"]
    tq = signals["shaft_torque_Nm"]
    w = signals["motor_speed_rad_per_s"]
    power = tq * w
    out = {
        "duration_s": float(t[-1] - t[0]),
        "shaft_torque_peak_Nm": float(np.max(np.abs(tq))),
        "shaft_torque_rms_Nm": float(np.sqrt(_trapz(tq * tq, t) / max(t[-1] - t[0], 1e-12))),
        "swing_energy_in_J": _trapz(np.maximum(power, 0.0), t),
        "swing_energy_recovered_J": -_trapz(np.minimum(power, 0.0), t),
    }
    for c in CYLINDERS:
        out[f"{c}_stroke_max_m"] = float(np.max(signals[f"{c}_stroke_m"]))
        out[f"{c}_stroke_min_m"] = float(np.min(signals[f"{c}_stroke_m"]))
    for name, x in signals.items():
        if name.endswith("_pressure_Pa") and not name.endswith("pilot_Pa"):
            out[name.replace("_pressure_Pa", "_pressure_max_Pa")] = float(np.max(x))
    return out
