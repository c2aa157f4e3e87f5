"""Compiled kernels of the swing PMSM and its inverter controls (numba).

Same signature as every other kernel: ``kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke)`` *adds* the
element's generalized force ``g(q, qd, qdd)`` (left-hand side of ``g = f``) and its
linearization ``M = dg/dqdd``, ``C = dg/dqd``, ``K = dg/dq``.

**dq scaling: amplitude-invariant.** ``i_d, i_q, v_d, v_q`` are peak phase quantities and
``Psi_a`` is the peak flux linkage per phase (as in docs/parameters-20t.md, "Swing motor and
inverter"), so the three-phase power is ``P = 3/2 (v_d i_d + v_q i_q)`` and the torque
``T_e = 3/2 P_n (Psi_a i_oq + (L_d - L_q) i_d i_oq)``. The motor element's two circuit rows are
the circuit equations (docs/physics.md, "Motor") multiplied by ``DQ_POWER = 3/2``; a row's
generalized force times its DOF's rate (a current) is then a true three-phase power [W], so the
coupling between the circuit rows and the shaft row is power-consistent inside the one implicit
equation and the energy balance closes (see ``motor_electrical_power``). Scaling a row changes
no solution: the circuit equations hold in volts exactly as written in docs/physics.md. The
SVPWM linear range is ``|v| <= V_dc / sqrt(3)`` in this scaling (peak phase voltage).

Motor element (``motor_kernel``), local DOFs ``(Q_q, Q_cq, theta_m)``::

      V_q ──[V_l(i_q)]──[R_a]──┬──────────────┬──          i_q  = dQ_q/dt   (terminal)
        (inverter)   i_q →     │ i_oq         │ i_cq       i_cq = dQ_cq/dt  (iron loss)
                               L_q            R_c          i_oq = i_q - i_cq (magnetizing)
                      e = omega_e (L_d i_d + Psi_a)
                               └──────────────┴──

    3/2 [L_q (Qdd_q - Qdd_cq) + R_a Qd_q + omega_e Psi' + V_l(Qd_q)] = 3/2 V_q   (V_q: inverter)
    3/2 [L_q (Qdd_cq - Qdd_q) + R_c Qd_cq - omega_e Psi'] = 0
    J_m thetadd_m + C_m thetad_m - T_e = -T_shaft                  (T_shaft from the reducer)

with ``Psi' = L_d i_d + Psi_a``, ``i_d = -|i_q| tan(beta)`` (ideal current-phase control, paper
eq. 12, extended to braking: ``i_d <= 0`` for both torque signs, ``|i_q|`` smoothed as
``i_q tanh(i_q / i_s)``; with the paper's literal ``-i_q tan(beta)`` a braking ``i_q < 0`` would
magnetize and the reluctance torque would oppose braking, 284 instead of 510 N m at the current
limit), ``omega_e = P_n thetad_m``, ``V_l = V_l0 tanh(i_q / i_s)`` (smooth sign). The inverter's
``-3/2 V_q`` on the ``Q_q`` row is added by the current-PI element.

Electrical facts the tests check: the mass matrix of ``(Q_q, Q_cq)`` is ``L_q [[1,-1],[-1,1]]``
(singular: only ``i_oq`` has inductance; ``i_cq`` is algebraic, ``R_c i_cq = L_q di_oq/dt + e``).
With the rotor locked and a voltage step the one electrical time constant is
``tau = L_q (R_a + R_c) / (R_a R_c) = L_q / R_a + L_q / R_c``, and ``i_q`` jumps at once to
``V / (R_a + R_c)`` (the step flows through R_c first).

Open-loop caution: with ``i_d`` tied to ``i_q`` the q back-EMF falls as ``|i_q|`` rises, a
negative resistance ``omega_e L_d tan(beta)`` that exceeds ``R_a`` above
``omega_m = R_a / (P_n L_d tan(beta)) = 18.6 rad/s``: the voltage-fed motor without its current
loop is unstable there (a property of eq. 12, not of the numerics); the current PI's
coupling feed-forward ``P_n thetad_m L_d i_d`` (``kernels_inverter.py``) cancels it exactly, and
its ``K_p = 2.0 ohm`` would dominate it without.

The d-axis is ideal (``i_d`` imposed); its voltage, needed for the inverter's power, is
``v_d = R_a i_d + L_d di_d/dt - omega_e L_q i_oq`` (the d-axis has no iron-loss branch and no
inverter drop in this model: both are neglected there, as in the paper's q-axis circuit).

The inverter controls that drive this circuit are in ``kernels_inverter.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

DQ_POWER = 1.5  # amplitude-invariant dq: three-phase power = 3/2 (v_d i_d + v_q i_q)

# ---------------------------------------------------------------- PMSM (q-axis circuit + rotor)
MOT_PN = 0  # pole pairs P_n [-]
MOT_PSI = 1  # PM flux linkage Psi_a (peak, per phase) [Wb]
MOT_LD = 2  # d-axis inductance [H]
MOT_LQ = 3  # q-axis inductance [H]
MOT_RA = 4  # armature (stator) resistance [ohm]
MOT_RC = 5  # equivalent iron-loss resistance [ohm]
MOT_TANB = 6  # tan(beta), current lead angle: i_d = -i_q tan(beta) [-]
MOT_VL0 = 7  # inverter voltage drop V_l0 [V]
MOT_IS = 8  # smoothing current of the drop's sign, V_l = V_l0 tanh(i_q / i_s) [A]
MOT_JM = 9  # rotor inertia [kg m^2]
MOT_CM = 10  # rotor viscous friction [N m s/rad]
MOT_NPAR = 11


@njit(cache=True)
def current_phase_law(iq, tan_beta, i_s):
    """``i_d = -tan(beta) |i_q|`` [A] (smooth ``|i_q| ~ i_q tanh(i_q / i_s)``) and ``di_d/di_q``.

    The current-phase control holds ``i_d <= 0`` for motoring and braking alike (MTPA of a
    salient machine); the paper's ``i_d = -i_q tan(beta)`` is its motoring half. ``i_s`` [A] is
    the smoothing current. Shared by the motor and the current PI's decoupling feed-forward.
    """
    th = np.tanh(iq / i_s)
    return -tan_beta * iq * th, -tan_beta * (th + iq / i_s * (1.0 - th * th))


@njit(cache=True)
def d_current(p, iq):
    """The motor's ``i_d`` [A] and ``di_d/di_q`` at ``iq`` (``current_phase_law`` on its row)."""
    return current_phase_law(iq, p[MOT_TANB], p[MOT_IS])


@njit(cache=True)
def motor_currents(p, ve):
    """``(i_q, i_cq, i_oq, i_d)`` [A] from the local rates ``ve = (Qd_q, Qd_cq, thetad_m)``."""
    iq = ve[0]
    icq = ve[1]
    idd, _ = d_current(p, iq)
    return iq, icq, iq - icq, idd


@njit(cache=True)
def inverter_drop(p, iq):
    """Inverter voltage drop ``V_l = V_l0 tanh(i_q / i_s)`` [V] and ``dV_l / di_q``."""
    th = np.tanh(iq / p[MOT_IS])
    return p[MOT_VL0] * th, p[MOT_VL0] * (1.0 - th * th) / p[MOT_IS]


@njit(cache=True)
def motor_torque(p, ve):
    """Electromagnetic torque ``T_e = 3/2 P_n i_oq (Psi_a + (L_d - L_q) i_d)`` [N m]."""
    iq, icq, ioq, idd = motor_currents(p, ve)
    return DQ_POWER * p[MOT_PN] * ioq * (p[MOT_PSI] + (p[MOT_LD] - p[MOT_LQ]) * idd)


@njit(cache=True)
def motor_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """PMSM q-axis circuit with iron-loss branch and inverter drop, plus the rotor.

    Local DOFs ``(Q_q, Q_cq, theta_m)``; equations in the module docstring. No K terms (nothing
    depends on the charges or the angle themselves).
    """
    k = DQ_POWER
    pn = p[MOT_PN]
    psi = p[MOT_PSI]
    ld = p[MOT_LD]
    lq = p[MOT_LQ]
    iq, icq, ioq, idd = motor_currents(p, ve)
    _, did = d_current(p, iq)
    w = ve[2]
    we = pn * w
    flux = ld * idd + psi  # Psi' = L_d i_d + Psi_a
    vl, dvl = inverter_drop(p, iq)
    tflux = psi + (ld - lq) * idd  # T_e = k P_n i_oq tflux
    te = k * pn * ioq * tflux
    dioq = ae[0] - ae[1]
    ge[0] += k * (lq * dioq + p[MOT_RA] * iq + we * flux + vl)
    ge[1] += k * (-lq * dioq + p[MOT_RC] * icq - we * flux)
    ge[2] += p[MOT_JM] * ae[2] + p[MOT_CM] * w - te
    Me[0, 0] += k * lq
    Me[0, 1] += -k * lq
    Me[1, 0] += -k * lq
    Me[1, 1] += k * lq
    Me[2, 2] += p[MOT_JM]
    Ce[0, 0] += k * (p[MOT_RA] + we * ld * did + dvl)
    Ce[0, 2] += k * pn * flux
    Ce[1, 0] += -k * we * ld * did
    Ce[1, 1] += k * p[MOT_RC]
    Ce[1, 2] += -k * pn * flux
    dte_diq = k * pn * (tflux + ioq * (ld - lq) * did)
    dte_dicq = -k * pn * tflux
    Ce[2, 0] += -dte_diq
    Ce[2, 1] += -dte_dicq
    Ce[2, 2] += p[MOT_CM]


@njit(cache=True)
def motor_d_voltage(p, ve, did_dt):
    """d-axis voltage ``v_d = R_a i_d + L_d di_d/dt - omega_e L_q i_oq`` [V] (ideal d-axis)."""
    iq, icq, ioq, idd = motor_currents(p, ve)
    return p[MOT_RA] * idd + p[MOT_LD] * did_dt - p[MOT_PN] * ve[2] * p[MOT_LQ] * ioq


@njit(cache=True)
def motor_electrical_power(p, ve, vq, did_dt):
    """Power drawn by the inverter from the DC link ``3/2 (V_q i_q + v_d i_d)`` [W].

    ``vq`` is the inverter's q voltage (``current_pi_voltage``; the drop V_l is inside it), and
    ``did_dt`` the rate of ``i_d`` (``d_current`` slope times ``di_q/dt``). With ``did_dt = 0``
    this is the quasi-static power, short of ``d/dt (3/4 L_d i_d^2)``
    (``motor_magnetic_energy_d``); the Newmark acceleration of ``Q_q`` is not a reliable
    ``di_q/dt`` (``i_cq`` is algebraic, its acceleration rings), so difference ``i_d`` over a
    step or count the d-axis energy instead.
    Balance: ``P = dW_mag/dt + P_cu + P_fe + P_inv + T_e thetad_m``.
    """
    iq, icq, ioq, idd = motor_currents(p, ve)
    return DQ_POWER * (vq * iq + motor_d_voltage(p, ve, did_dt) * idd)


@njit(cache=True)
def motor_copper_loss(p, ve):
    """Stator copper loss ``3/2 R_a (i_q^2 + i_d^2)`` [W]."""
    iq, icq, ioq, idd = motor_currents(p, ve)
    return DQ_POWER * p[MOT_RA] * (iq * iq + idd * idd)


@njit(cache=True)
def motor_iron_loss(p, ve):
    """Iron loss ``3/2 R_c i_cq^2`` [W] (q-axis branch)."""
    return DQ_POWER * p[MOT_RC] * ve[1] * ve[1]


@njit(cache=True)
def inverter_loss(p, ve):
    """Inverter conduction loss ``3/2 V_l(i_q) i_q`` [W] (>= 0)."""
    vl, _ = inverter_drop(p, ve[0])
    return DQ_POWER * vl * ve[0]


@njit(cache=True)
def motor_friction_loss(p, ve):
    """Rotor viscous loss ``C_m thetad_m^2`` [W]."""
    return p[MOT_CM] * ve[2] * ve[2]


@njit(cache=True)
def motor_magnetic_energy_q(p, ve):
    """Energy in the q-axis inductance ``3/2 * 1/2 L_q i_oq^2`` [J] (PM flux excluded)."""
    ioq = ve[0] - ve[1]
    return 0.5 * DQ_POWER * p[MOT_LQ] * ioq * ioq


@njit(cache=True)
def motor_magnetic_energy_d(p, ve):
    """Energy in the d-axis inductance ``3/2 * 1/2 L_d i_d^2`` [J]."""
    idd, _ = d_current(p, ve[0])
    return 0.5 * DQ_POWER * p[MOT_LD] * idd * idd


@njit(cache=True)
def motor_magnetic_energy(p, ve):
    """Stored magnetic energy of both axes [J] (PM co-energy constant, excluded)."""
    return motor_magnetic_energy_q(p, ve) + motor_magnetic_energy_d(p, ve)


@njit(cache=True)
def motor_kinetic_energy(p, ve):
    """Rotor kinetic energy ``1/2 J_m thetad_m^2`` [J]."""
    return 0.5 * p[MOT_JM] * ve[2] * ve[2]
