"""Summary figures of a run: load torque at the shaft, swing energy per swing, losses, extremes."""

from __future__ import annotations

import numpy as np

from .model.machine import CYLINDERS

SWING_SPEED_THRESHOLD_RAD_PER_S = 1.0  # motor speed above which the upper structure is swinging
LOSS_SIGNALS = (
    ("hydraulic_throttling_power_W", "hydraulic_throttling_J"),
    ("mechanical_friction_power_W", "mechanical_friction_J"),
    ("soil_cutting_power_W", "soil_cutting_J"),
    ("motor_copper_loss_W", "motor_copper_loss_J"),
    ("motor_iron_loss_W", "motor_iron_loss_J"),
    ("inverter_loss_W", "inverter_loss_J"),
    ("motor_friction_loss_W", "motor_friction_loss_J"),
)


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def swings(signals: dict[str, np.ndarray]) -> list[tuple[int, int]]:
    """Sample ranges ``[i0, i1)`` where the motor turns faster than the threshold (one swing
    each: a forward swing and a return swing are separate, since the speed passes zero)."""
    w = signals["motor_speed_rad_per_s"]
    moving = np.abs(w) > SWING_SPEED_THRESHOLD_RAD_PER_S
    edges = np.flatnonzero(np.diff(np.concatenate([[0], moving.astype(int), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def swing_energy(signals: dict[str, np.ndarray], i0: int, i1: int) -> dict[str, float]:
    """Energy flows of one swing [J]: at the motor shaft (``T_shaft omega``: + the motor drives
    the swing, - the swing drives the motor in braking), electrically when the motor is simulated,
    and the peak kinetic energy of the upper structure (what braking can recover)."""
    t = signals["time_s"][i0:i1]
    p = (signals["shaft_torque_Nm"] * signals["motor_speed_rad_per_s"])[i0:i1]
    out = {
        "start_s": float(t[0]),
        "end_s": float(t[-1]),
        "shaft_energy_in_J": _trapz(np.maximum(p, 0.0), t),
        "shaft_energy_recovered_J": -_trapz(np.minimum(p, 0.0), t),
        "kinetic_energy_peak_J": float(np.max(signals["swing_kinetic_energy_J"][i0:i1])),
    }
    if "motor_electrical_power_W" in signals:
        pe = signals["motor_electrical_power_W"][i0:i1]
        out["electrical_energy_drawn_J"] = _trapz(np.maximum(pe, 0.0), t)
        out["electrical_energy_regenerated_J"] = -_trapz(np.minimum(pe, 0.0), t)
        out["kinetic_energy_recovered_fraction"] = out["electrical_energy_regenerated_J"] / max(
            out["kinetic_energy_peak_J"], 1e-9
        )
    return out


def summarize(signals: dict[str, np.ndarray]) -> dict[str, float]:
    """Peak and RMS shaft torque [N m], swing energy delivered and recovered at the motor
    shaft [J], per swing (``swing<k>_...``), electrical energy and losses when the motor is
    simulated, max strokes [m] and max pressures [Pa]."""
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
    if "motor_electrical_power_W" in signals:
        pe = signals["motor_electrical_power_W"]
        out["electrical_energy_drawn_J"] = _trapz(np.maximum(pe, 0.0), t)
        out["electrical_energy_regenerated_J"] = -_trapz(np.minimum(pe, 0.0), t)
    for sig, key in LOSS_SIGNALS:
        if sig in signals:
            out[key] = _trapz(signals[sig], t)
    for k, (i0, i1) in enumerate(swings(signals), start=1):
        if i1 - i0 > 1:
            for name, value in swing_energy(signals, i0, i1).items():
                out[f"swing{k}_{name}"] = value
    for c in CYLINDERS:
        out[f"{c}_stroke_max_m"] = float(np.max(signals[f"{c}_stroke_m"]))
        out[f"{c}_stroke_min_m"] = float(np.min(signals[f"{c}_stroke_m"]))
    for name, x in signals.items():
        if name.endswith("_pressure_Pa") and not name.endswith("pilot_Pa"):
            out[name.replace("_pressure_Pa", "_pressure_max_Pa")] = float(np.max(x))
    return out
