"""Parameter declarations of the ``[motor]`` and ``[inverter]`` tables and the packed rows of
the swing PMSM and inverter-control elements (``kernels_motor``).

dq scaling: amplitude-invariant (peak phase quantities; see ``kernels_motor``).

Elements built from these rows (DOF names are the caller's; the local order is fixed)::

    Element("swing_motor",  Kind.MOTOR,      (Q_q, Q_cq, theta_m),     pack_motor(m))
    Element("speed_pi",     Kind.SPEED_PI,   (z_w, theta_m),           pack_speed_pi(...))
    Element("current_pi",   Kind.CURRENT_PI, (z_i, Q_q, z_w, theta_m), pack_current_pi(...))

``read_motor(table, file)`` / ``read_inverter(table, file)`` validate the tables with
``params.read_params``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..params import Param, read_params
from . import kernels_inverter as kinv
from . import kernels_motor as kmo

# Maximums: a swing PMSM/inverter of the 20 t class (the file's motor: 510 N m, 2,000 rpm,
# 0.15 kg m2, 550 V), with room for a variant study: pole pairs, flux and inductances up to
# ~10x; rotor inertia 5 kg m2 (33x, as large as the reflected upper structure); a viscous
# coefficient of 1 N m s/rad already costs 209 N m at full speed; 1,000 V: the highest DC link of
# 1,200 V power modules; torque 1,000 N m: twice the motor, above the 800 N m bench; speed
# 400 rad/s (3,800 rpm): above any swing motor; PI gains and times two to three decades above
# the tuned values (a gain beyond that is a unit mistake).
MOTOR_PARAMS = [
    Param("pole_pairs", "1", "pole pairs P_n", positive=True, maximum=20.0),
    Param(
        "flux_linkage", "Wb", "PM flux linkage Psi_a (peak, per phase)", positive=True, maximum=2.0
    ),
    Param("d_inductance", "H", "d-axis inductance L_d", positive=True, maximum=0.1),
    Param("q_inductance", "H", "q-axis inductance L_q", positive=True, maximum=0.1),
    Param(
        "armature_resistance", "ohm", "stator resistance R_a per phase", positive=True, maximum=2.0
    ),
    Param(
        "iron_loss_resistance",
        "ohm",
        "equivalent iron-loss resistance R_c",
        positive=True,
        maximum=100000.0,
    ),
    Param(
        "current_phase",
        "deg",
        "current lead angle beta of the ideal current-phase control, i_d = -i_q tan(beta)",
        0.0,
        minimum=0.0,
        maximum=60.0,
    ),
    Param("rotor_inertia", "kg_m2", "rotor inertia J_m", positive=True, maximum=5.0),
    Param(
        "viscous_coefficient",
        "N_m_s_per_rad",
        "rotor viscous friction C_m",
        0.0,
        minimum=0.0,
        maximum=1.0,
    ),
]

INVERTER_PARAMS = [
    Param("dc_link_voltage", "V", "DC-link voltage V_dc", positive=True, maximum=1000.0),
    Param(
        "voltage_drop",
        "V",
        "conduction voltage drop V_l0 (IGBT + diode)",
        0.0,
        minimum=0.0,
        maximum=10.0,
    ),
    Param(
        "drop_smoothing_current",
        "A",
        "current over which the drop changes sign, V_l = V_l0 tanh(i_q / i_s)",
        5.0,
        positive=True,
        maximum=100.0,
    ),
    Param(
        "torque_limit",
        "N_m",
        "peak torque; sets the q-current limit",
        positive=True,
        maximum=1000.0,
    ),
    Param(
        "speed_limit",
        "rad_per_s",
        "limit of the motor-speed reference",
        positive=True,
        maximum=400.0,
    ),
    Param(
        "speed_gain",
        "A_s_per_rad",
        "speed PI proportional gain K_pw",
        positive=True,
        maximum=10000.0,
    ),
    Param(
        "speed_integral_gain",
        "A_per_rad",
        "speed PI integral gain K_iw",
        positive=True,
        maximum=1000000.0,
    ),
    Param(
        "speed_tracking_time",
        "s",
        "speed PI back-calculation time T_tw",
        positive=True,
        maximum=10.0,
    ),
    Param(
        "current_gain", "V_per_A", "current PI proportional gain K_pi", positive=True, maximum=100.0
    ),
    Param(
        "current_integral_gain",
        "V_per_A_s",
        "current PI integral gain K_ii",
        positive=True,
        maximum=100000.0,
    ),
    Param(
        "current_tracking_time",
        "s",
        "current PI back-calculation time T_ti",
        positive=True,
        maximum=10.0,
    ),
    Param(
        "emf_feedforward",
        "1",
        "fraction of the back-EMF P_n Psi_a thetad_m fed forward to V_q",
        1.0,
        0.0,
        1.0,
    ),
    Param(
        "coupling_feedforward",
        "1",
        "fraction of the d-axis coupling P_n thetad_m L_d i_d fed forward to V_q (decoupling)",
        1.0,
        0.0,
        1.0,
    ),
]


def read_motor(table: Mapping[str, Any], file: str) -> dict[str, float]:
    """Validated ``[motor]`` table, keyed by parameter name."""
    return read_params(table, MOTOR_PARAMS, file, "motor")


def read_inverter(table: Mapping[str, Any], file: str) -> dict[str, float]:
    """Validated ``[inverter]`` table, keyed by parameter name."""
    return read_params(table, INVERTER_PARAMS, file, "inverter")


def tan_current_phase(motor: Mapping[str, float]) -> float:
    """``tan(beta)`` of the current-phase law ``i_d = -tan(beta) |i_q|`` [-]."""
    return math.tan(math.radians(motor["current_phase"]))


def pack_motor(motor: Mapping[str, float], inverter: Mapping[str, float]) -> np.ndarray:
    """Row of ``kernels_motor.motor_kernel`` (layout ``MOT_*``); the drop V_l is the inverter's."""
    p = np.zeros(kmo.MOT_NPAR)
    p[kmo.MOT_PN] = motor["pole_pairs"]
    p[kmo.MOT_PSI] = motor["flux_linkage"]
    p[kmo.MOT_LD] = motor["d_inductance"]
    p[kmo.MOT_LQ] = motor["q_inductance"]
    p[kmo.MOT_RA] = motor["armature_resistance"]
    p[kmo.MOT_RC] = motor["iron_loss_resistance"]
    p[kmo.MOT_TANB] = tan_current_phase(motor)
    p[kmo.MOT_VL0] = inverter["voltage_drop"]
    p[kmo.MOT_IS] = inverter["drop_smoothing_current"]
    p[kmo.MOT_JM] = motor["rotor_inertia"]
    p[kmo.MOT_CM] = motor["viscous_coefficient"]
    return p


def torque_constant(motor: Mapping[str, float]) -> float:
    """Small-current torque constant ``3/2 P_n Psi_a`` [N m/A]."""
    return kmo.DQ_POWER * motor["pole_pairs"] * motor["flux_linkage"]


def torque_of_current(motor: Mapping[str, float], iq: float) -> float:
    """``T_e`` [N m] at q current ``iq`` (no iron-loss current, ``i_d = -|i_q| tan(beta)``,
    without the kernel's smoothing of ``|i_q|``, i.e. for ``|i_q| >> i_s``)."""
    tb = tan_current_phase(motor)
    dl = motor["q_inductance"] - motor["d_inductance"]
    return (torque_constant(motor) + kmo.DQ_POWER * motor["pole_pairs"] * dl * tb * abs(iq)) * iq


def current_for_torque(motor: Mapping[str, float], torque: float) -> float:
    """q current [A] giving ``torque`` (>= 0): root of ``a i^2 + b i = T``."""
    tb = tan_current_phase(motor)
    a = kmo.DQ_POWER * motor["pole_pairs"] * (motor["q_inductance"] - motor["d_inductance"]) * tb
    b = torque_constant(motor)
    if abs(a) < 1e-15 * b:
        return torque / b
    return (-b + math.sqrt(b * b + 4.0 * a * torque)) / (2.0 * a)


def mtpa_phase_deg(motor: Mapping[str, float], current: float) -> float:
    """Current phase beta [deg] of maximum torque per ampere at current magnitude ``current``."""
    psi = motor["flux_linkage"]
    dl = motor["q_inductance"] - motor["d_inductance"]
    if dl <= 0.0:
        return 0.0
    s = (-psi + math.sqrt(psi * psi + 8.0 * dl * dl * current * current)) / (4.0 * dl * current)
    return math.degrees(math.asin(s))


def pack_speed_pi(
    motor: Mapping[str, float],
    inverter: Mapping[str, float],
    omega_ref_index: int,
    reference_scale: float = 1.0,
) -> np.ndarray:
    """Row of ``speed_pi_kernel`` (layout ``SPI_*``).

    ``omega_ref_index`` is the index in the input vector ``u`` of the speed reference; the motor
    speed reference is ``reference_scale * u[index]`` (1 if u holds the motor speed [rad/s], the
    reducer ratio if it holds the swing speed). The current limit is the q current of the
    declared peak torque.
    """
    p = np.zeros(kinv.SPI_NPAR)
    p[kinv.SPI_KP] = inverter["speed_gain"]
    p[kinv.SPI_KI] = inverter["speed_integral_gain"]
    p[kinv.SPI_IMAX] = current_for_torque(motor, inverter["torque_limit"])
    p[kinv.SPI_TT] = inverter["speed_tracking_time"]
    p[kinv.SPI_WREF] = float(omega_ref_index)
    p[kinv.SPI_WSCALE] = reference_scale
    p[kinv.SPI_WMAX] = inverter["speed_limit"]
    return p


def pack_current_pi(
    motor: Mapping[str, float],
    inverter: Mapping[str, float],
    omega_ref_index: int,
    reference_scale: float = 1.0,
    current_ref_index: int = -1,
) -> np.ndarray:
    """Row of ``current_pi_kernel`` (layout ``CPI_*``, headed by the speed-PI block).

    ``current_ref_index >= 0`` takes the current reference [A] from ``u`` instead of the speed
    loop (torque mode; the ``z_w`` and speed slots are then unused). The voltage limit is the
    SVPWM linear range ``V_dc / sqrt(3)`` (amplitude-invariant peak phase voltage). The
    feed-forwards take ``P_n``, ``Psi_a``, ``L_d`` and the current-phase law from ``motor``.
    """
    p = np.zeros(kinv.CPI_NPAR)
    p[: kinv.SPI_NPAR] = pack_speed_pi(motor, inverter, omega_ref_index, reference_scale)
    p[kinv.CPI_KP] = inverter["current_gain"]
    p[kinv.CPI_KI] = inverter["current_integral_gain"]
    p[kinv.CPI_VMAX] = inverter["dc_link_voltage"] / math.sqrt(3.0)
    p[kinv.CPI_TT] = inverter["current_tracking_time"]
    p[kinv.CPI_KFF] = inverter["emf_feedforward"] * motor["pole_pairs"] * motor["flux_linkage"]
    p[kinv.CPI_IREF_INPUT] = float(current_ref_index)
    # decoupling: the motor's P_n L_d and current-phase law (the same numbers as pack_motor's)
    p[kinv.CPI_KDQ] = inverter["coupling_feedforward"] * motor["pole_pairs"] * motor["d_inductance"]
    p[kinv.CPI_TANB] = tan_current_phase(motor)
    p[kinv.CPI_IS] = inverter["drop_smoothing_current"]
    return p
