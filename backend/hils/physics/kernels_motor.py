"""Compiled kernels of the swing PMSM and its inverter controls (numba), DESIGN.md 2.4.

Same signature as every other kernel: ``kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke)`` *adds* the
element's generalized force ``g(q, qd, qdd)`` (left-hand side of ``g = f``) and its
linearization ``M = dg/dqdd``, ``C = dg/dqd``, ``K = dg/dq``.

**dq scaling: amplitude-invariant.** ``i_d, i_q, v_d, v_q`` are peak phase quantities and
``Psi_a`` is the peak flux linkage per phase (the parameter notes' convention), so the
three-phase power is ``P = 3/2 (v_d i_d + v_q i_q)`` and the torque
``T_e = 3/2 P_n (Psi_a i_oq + (L_d - L_q) i_d i_oq)``. The motor element's two circuit rows are
the circuit equations of DESIGN 2.4 multiplied by ``DQ_POWER = 3/2``; a row's generalized force
times its DOF's rate (a current) is then a true three-phase power [W], so the coupling between
the circuit rows and the shaft row is power-consistent inside the one implicit equation and the
energy balance closes (see ``motor_electrical_power``). Scaling a row changes no solution: the
circuit equations hold in volts exactly as written in DESIGN 2.4. The SVPWM linear range is
``|v| <= V_dc / sqrt(3)`` in this scaling (peak phase voltage).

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
``K_p = 10 ohm`` dominates it.

The d-axis is ideal (``i_d`` imposed); its voltage, needed for the inverter's power, is
``v_d = R_a i_d + L_d di_d/dt - omega_e L_q i_oq`` (the d-axis has no iron-loss branch and no
inverter drop in this model: both are neglected there, as in the paper's q-axis circuit).

Inverter controls (continuous time, not sampled: the model stays A-stable at dt = 10 ms):

* speed PI (``speed_pi_kernel``), local DOFs ``(z_w, theta_m)``: ``z_w = int(e_w) dt`` [rad] with
  ``e_w = omega_ref - thetad_m``; ``i_ref = S_imax(K_pw e_w + K_iw z_w)``; anti-windup by
  back-calculation: ``zd_w = e_w + (i_ref - x_w) / (K_iw T_tw)``.
* current PI (``current_pi_kernel``), local DOFs ``(z_i, Q_q, z_w, theta_m)``: ``z_i = int(e_i)``
  [C] with ``e_i = i_ref - i_q``; ``V_q = S_vmax(K_pi e_i + K_ii z_i + K_ff thetad_m)`` (back-EMF
  feed-forward); back-calculation ``zd_i = e_i + (V_q - x_i) / (K_ii T_ti)``. It recomputes
  ``i_ref`` from the speed-loop block at the head of its own parameter row (same indices as a
  speed-PI row), or takes it from an input (``CPI_IREF_INPUT >= 0``: current/torque mode).

Each integrator row is first order (C and K terms, no mass). ``S_Y`` is the hard limiter
``clip(x, -Y, Y)``, piecewise linear like the check and relief valves: an element is linearized
on the segment (low / linear / high) its state at step n puts it in, and if the step's solution
lands in another segment the element is re-linearized there and the step solved again
(``switch_delta``; at most a couple of extra solves, only on switching steps). A smooth limiter
(``x / (1 + (x/Y)^8)^(1/8)``, tanh...) was tried and rejected: linearized once at step n with
slope ~1 it lets a 10 ms step overshoot the current limit by the full linear prediction (430 A
against 265 A), the resulting current error saturates the voltage limit, where the slope is ~0,
so the next step runs the motor open-loop at +-V_max and the loop falls into a +-1,800 A
bang-bang limit cycle. With the switch pass (moving each limiter one segment toward the one the
solution lands in) a 10 ms run tracks the 0.1 ms one within 2.3 rad/s of 150 (1 ms: 0.002).

Voltage limit: ``|V_q| <= V_dc/sqrt(3)`` is applied to the q-axis voltage alone; the d-axis share
(``|v|^2 = v_d^2 + v_q^2``) is neglected. At the estimated set's corners (2,000 rpm, 190 N m)
``v_q = 188 V, v_d = -152 V``: the true q limit 279 V would not be reached either.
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
def d_current(p, iq):
    """``i_d = -tan(beta) |i_q|`` [A] (smooth ``|i_q| ~ i_q tanh(i_q / i_s)``) and ``di_d/di_q``.

    The current-phase control holds ``i_d <= 0`` for motoring and braking alike (MTPA of a
    salient machine); the paper's ``i_d = -i_q tan(beta)`` is its motoring half.
    """
    th = np.tanh(iq / p[MOT_IS])
    tb = p[MOT_TANB]
    return -tb * iq * th, -tb * (th + iq / p[MOT_IS] * (1.0 - th * th))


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


# ---------------------------------------------------------------- piecewise-linear limiter
SEG_LOW = -1  # output held at -Y
SEG_LINEAR = 0  # output = input
SEG_HIGH = 1  # output held at +Y


@njit(cache=True)
def clip_segment(x, ymax):
    """Segment of the hard limiter ``clip(x, -Y, Y)`` at input ``x``."""
    if x > ymax:
        return SEG_HIGH
    if x < -ymax:
        return SEG_LOW
    return SEG_LINEAR


@njit(cache=True)
def clip_on(seg, x, ymax):
    """The limiter's line on segment ``seg``: ``(y, dy/dx)``."""
    if seg == SEG_HIGH:
        return ymax, 0.0
    if seg == SEG_LOW:
        return -ymax, 0.0
    return x, 1.0


# ---------------------------------------------------------------- speed PI
SPI_KP = 0  # proportional gain [A s/rad]
SPI_KI = 1  # integral gain [A/rad] (> 0)
SPI_IMAX = 2  # current-reference limit [A]
SPI_TT = 3  # back-calculation tracking time [s]
SPI_WREF = 4  # index of the speed reference in u (-1: zero reference)
SPI_WSCALE = 5  # omega_ref = scale * u[index] (1 if u holds the motor speed, N for swing speed)
SPI_WMAX = 6  # speed-reference limit [rad/s] (clip of the input)
SPI_NPAR = 7


@njit(cache=True)
def speed_reference(p, u):
    """Motor-speed reference [rad/s] from the input vector (clipped to +-SPI_WMAX)."""
    k = int(p[SPI_WREF])
    if k < 0:
        return 0.0
    w = p[SPI_WSCALE] * u[k]
    wm = p[SPI_WMAX]
    return min(max(w, -wm), wm)


@njit(cache=True)
def speed_pi_input(p, zw, w, u):
    """Unlimited speed-PI output ``x = K_p e + K_i z_w`` [A] and the error ``e`` [rad/s]."""
    e = speed_reference(p, u) - w
    return p[SPI_KP] * e + p[SPI_KI] * zw, e


@njit(cache=True)
def speed_pi_segment(p, qe, ve, u):
    """Limiter segment of a speed-PI element (local DOFs ``(z_w, theta_m)``)."""
    x, _ = speed_pi_input(p, qe[0], ve[1], u)
    return clip_segment(x, p[SPI_IMAX])


@njit(cache=True)
def speed_pi_on(p, qe, ve, ae, u, seg, wt, ge, Me, Ce, Ke):
    """Speed-PI integrator row on limiter segment ``seg``, times ``wt`` (``speed_pi_kernel``)."""
    x, e = speed_pi_input(p, qe[0], ve[1], u)
    y, s = clip_on(seg, x, p[SPI_IMAX])
    c = 1.0 / (p[SPI_KI] * p[SPI_TT])
    ge[0] += wt * (ve[0] - e - c * (y - x))
    Ce[0, 0] += wt
    Ke[0, 0] += wt * (-c * (s - 1.0) * p[SPI_KI])
    Ce[0, 1] += wt * (1.0 + c * (s - 1.0) * p[SPI_KP])


@njit(cache=True)
def speed_pi_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """Speed PI integrator row. Local DOFs ``(z_w, theta_m)``; only the ``z_w`` row is written.

    ``g = zd_w - e_w - (clip(x) - x) / (K_i T_t)``, ``x = K_p e_w + K_i z_w``,
    ``e_w = omega_ref - thetad_m``; linearized on the limiter segment of this state.
    """
    speed_pi_on(p, qe, ve, ae, u, speed_pi_segment(p, qe, ve, u), 1.0, ge, Me, Ce, Ke)


@njit(cache=True)
def speed_pi_current(p, zw, w, u):
    """Current reference ``i_ref = clip(x, +-I_max)`` [A] of a speed PI."""
    x, _ = speed_pi_input(p, zw, w, u)
    y, _ = clip_on(clip_segment(x, p[SPI_IMAX]), x, p[SPI_IMAX])
    return y


# ---------------------------------------------------------------- current PI (-> V_q)
CPI_KP = SPI_NPAR + 0  # proportional gain [V/A]
CPI_KI = SPI_NPAR + 1  # integral gain [V/(A s)] (> 0)
CPI_VMAX = SPI_NPAR + 2  # q-voltage limit [V] (V_dc / sqrt(3), amplitude-invariant)
CPI_TT = SPI_NPAR + 3  # back-calculation tracking time [s]
CPI_KFF = SPI_NPAR + 4  # back-EMF feed-forward V_ff = K_ff thetad_m [V s/rad]
CPI_IREF_INPUT = SPI_NPAR + 5  # index in u of a direct current reference [A]; -1: speed loop
CPI_NPAR = SPI_NPAR + 6


@njit(cache=True)
def current_reference_input(p, zw, w, u):
    """Unlimited current reference [A] and its derivatives ``d/dz_w, d/dthetad_m``."""
    k = int(p[CPI_IREF_INPUT])
    if k >= 0:
        return u[k], 0.0, 0.0
    x, _ = speed_pi_input(p, zw, w, u)
    return x, p[SPI_KI], -p[SPI_KP]


@njit(cache=True)
def current_pi_input(p, qe, ve, u, seg_i):
    """``(x_v, i_ref, e_i)`` of a current PI with its current limiter on segment ``seg_i``."""
    xr, _, _ = current_reference_input(p, qe[2], ve[3], u)
    iref, _ = clip_on(seg_i, xr, p[SPI_IMAX])
    e = iref - ve[1]
    return p[CPI_KP] * e + p[CPI_KI] * qe[0] + p[CPI_KFF] * ve[3], iref, e


@njit(cache=True)
def current_pi_segment(p, qe, ve, u):
    """Segment code ``3 (seg_i + 1) + (seg_v + 1)`` of both limiters of a current PI."""
    xr, _, _ = current_reference_input(p, qe[2], ve[3], u)
    si = clip_segment(xr, p[SPI_IMAX])
    xv, _, _ = current_pi_input(p, qe, ve, u, si)
    return 3 * (si + 1) + (clip_segment(xv, p[CPI_VMAX]) + 1)


@njit(cache=True)
def current_pi_voltage(p, qe, ve, u):
    """Inverter q voltage ``V_q`` [V] at the local state of a current-PI element."""
    code = current_pi_segment(p, qe, ve, u)
    xv, _, _ = current_pi_input(p, qe, ve, u, code // 3 - 1)
    y, _ = clip_on(code % 3 - 1, xv, p[CPI_VMAX])
    return y


@njit(cache=True)
def current_pi_reference(p, qe, ve, u):
    """Current reference ``i_ref`` [A] the current PI tracks at its local state."""
    code = current_pi_segment(p, qe, ve, u)
    _, iref, _ = current_pi_input(p, qe, ve, u, code // 3 - 1)
    return iref


@njit(cache=True)
def current_pi_on(p, qe, ve, ae, u, code, wt, ge, Me, Ce, Ke):
    """Current-PI rows on the limiter segments ``code``, times ``wt`` (``current_pi_kernel``)."""
    si = code // 3 - 1
    sv = code % 3 - 1
    kp = p[CPI_KP]
    ki = p[CPI_KI]
    xr, dxr_dzw, dxr_dw = current_reference_input(p, qe[2], ve[3], u)
    _, si_slope = clip_on(si, xr, p[SPI_IMAX])
    dr_dzw = si_slope * dxr_dzw
    dr_dw = si_slope * dxr_dw
    x, _, e = current_pi_input(p, qe, ve, u, si)
    v, s = clip_on(sv, x, p[CPI_VMAX])
    c = 1.0 / (ki * p[CPI_TT])
    ge[0] += wt * (ve[0] - e - c * (v - x))
    ge[1] += wt * (-DQ_POWER * v)
    # d x / d(state): z_i (K), i_q (C), z_w (K), thetad_m (C)
    dx_zi = ki
    dx_iq = -kp
    dx_zw = kp * dr_dzw
    dx_w = kp * dr_dw + p[CPI_KFF]
    a = c * (s - 1.0)
    Ce[0, 0] += wt
    Ke[0, 0] += wt * (-a * dx_zi)
    Ce[0, 1] += wt * (1.0 - a * dx_iq)
    Ke[0, 2] += wt * (-dr_dzw - a * dx_zw)
    Ce[0, 3] += wt * (-dr_dw - a * dx_w)
    ks = -DQ_POWER * s * wt
    Ke[1, 0] += ks * dx_zi
    Ce[1, 1] += ks * dx_iq
    Ke[1, 2] += ks * dx_zw
    Ce[1, 3] += ks * dx_w


@njit(cache=True)
def current_pi_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """Current PI with back-EMF feed-forward and DC-link limit; drives the motor's ``Q_q`` row.

    Local DOFs ``(z_i, Q_q, z_w, theta_m)``. Rows: ``z_i``:
    ``g = zd_i - e_i - (V_q - x) / (K_i T_t)``; ``Q_q``: ``g = -3/2 V_q`` (the inverter's voltage
    on the motor's scaled circuit row). ``z_w`` and ``theta_m`` are read only (``i_ref``, ``K_ff``).
    Both limiters are linearized on the segments of this state.
    """
    current_pi_on(p, qe, ve, ae, u, current_pi_segment(p, qe, ve, u), 1.0, ge, Me, Ce, Ke)


@njit(cache=True)
def limiter_segment(kind_is_current, p, qe, ve, u):
    """Segment code of a speed-PI (``kind_is_current`` False) or current-PI element."""
    if kind_is_current:
        return current_pi_segment(p, qe, ve, u)
    return speed_pi_segment(p, qe, ve, u)


@njit(cache=True)
def segment_toward(kind_is_current, old, new):
    """The segment code one switch from ``old`` toward ``new``: each limiter moves by at most one
    segment (high -> linear -> low), so a step that starts saturated and ends saturated on the
    other side is first tried on the linear line (the limiter left saturation within the step).
    """
    if not kind_is_current:
        return old + max(-1, min(1, new - old))
    oi, ov = old // 3, old % 3
    ni, nv = new // 3, new % 3
    return 3 * (oi + max(-1, min(1, ni - oi))) + ov + max(-1, min(1, nv - ov))


@njit(cache=True)
def segment_linear(kind_is_current, old, new):
    """The segment code with every limiter that wants to switch put on its linear segment.

    Used from the second switching pass of a step on: when the speed and current limiters
    flip together (the reference leaves one limit while the voltage saturates), moving each one
    segment toward its wish can cycle between two inconsistent assignments (measured at 10 ms
    when a swing starts braking); the linear lines between them are the consistent middle.
    """
    if not kind_is_current:
        return 0 if new != old else old
    oi, ov = old // 3, old % 3
    ni, nv = new // 3, new % 3
    return 3 * (1 if ni != oi else oi) + (1 if nv != ov else ov)


@njit(cache=True)
def switch_delta(kind_is_current, p, qe, ve, ae, u, old, new, ge, Me, Ce, Ke):
    """Add ``(line on segment new) - (line on segment old)`` at the local state ``qe, ve``.

    The limiter twin of ``compiled.switch_valve_segments``: when the solution of a step puts a
    limiter in another segment than the one it was linearized on (at step n), its element is
    re-linearized at step n on the new segment and the step's system is solved again. ``ge, Ce,
    Ke`` receive the change (``Me`` is untouched: the controllers have no mass). Allocates
    nothing.
    """
    if kind_is_current:
        current_pi_on(p, qe, ve, ae, u, new, 1.0, ge, Me, Ce, Ke)
        current_pi_on(p, qe, ve, ae, u, old, -1.0, ge, Me, Ce, Ke)
    else:
        speed_pi_on(p, qe, ve, ae, u, new, 1.0, ge, Me, Ce, Ke)
        speed_pi_on(p, qe, ve, ae, u, old, -1.0, ge, Me, Ce, Ke)
