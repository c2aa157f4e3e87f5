"""Compiled kernels of the swing inverter's controls (numba).

Same kernel signature as every element; the motor circuit they drive is ``kernels_motor.py``
(amplitude-invariant dq, ``DQ_POWER = 3/2`` on the circuit rows).

Inverter controls (continuous time, not sampled: the model stays A-stable at dt = 10 ms):

* speed PI (``speed_pi_kernel``), local DOFs ``(z_w, theta_m)``: ``z_w = int(e_w) dt`` [rad] with
  ``e_w = omega_ref - thetad_m``; ``i_ref = S_imax(K_pw e_w + K_iw z_w)``; anti-windup by
  back-calculation: ``zd_w = e_w + (i_ref - x_w) / (K_iw T_tw)``.
* current PI (``current_pi_kernel``), local DOFs ``(z_i, Q_q, z_w, theta_m)``: ``z_i = int(e_i)``
  [C] with ``e_i = i_ref - i_q``; ``V_q = S_vmax(K_pi e_i + K_ii z_i + K_ff thetad_m + V_dq)``
  (back-EMF feed-forward, and the decoupling term ``V_dq`` below); back-calculation
  ``zd_i = e_i + (V_q - x_i) / (K_ii T_ti)``. It recomputes ``i_ref`` from the speed-loop block
  at the head of its own parameter row (same indices as a speed-PI row), or takes it from an
  input (``CPI_IREF_INPUT >= 0``: current/torque mode).

Beyond the paper: **decoupling feed-forward** ``V_dq = K_dq thetad_m i_d(i_q)`` [V], with
``K_dq = k_dq P_n L_d`` [V s/(rad A)] (``k_dq``: ``inverter.coupling_feedforward``, 0..1; ``P_n``,
``L_d`` the motor's) and ``i_d(i_q) = -tan(beta) |i_q|`` the motor's current-phase law
(``kernels_motor.current_phase_law``, its ``tan(beta)`` and smoothing current ``i_s``) at the
measured ``i_q``. Sign: ``i_d <= 0``, so ``V_dq <= 0`` for ``thetad_m >= 0``: it is the
``omega_e L_d i_d`` share of the q back-EMF ``omega_e (L_d i_d + Psi_a)`` (``kernels_motor``),
which the paper's ``K_ff thetad_m = P_n Psi_a thetad_m`` leaves to the PI. With both fractions 1
the feed-forward is the whole q back-EMF, so the coupling's negative resistance
``omega_e L_d tan(beta)`` (``kernels_motor``, "Open-loop caution") cancels in the q row and the
PI sees the bare ``L_q s + R_a``. Without it, on a step speed demand to 209 rad/s the bare
rotor (J_m = 0.15 kg m^2) accelerates on the current limit at 3,400 rad/s^2 for 0.04 s, the
uncancelled ``omega_e L_d i_d`` ramps at -960 V/s, faster than the integrator follows, and the
current overshot its limit by 5.3 %, the torque 510 N m by 6.2 % (541.6 N m); with it the peaks
are 264.3 A and 507.6 N m (``tests/unit/test_motor.py``). The d axis has no controller in this
model (``i_d`` is imposed), so the usual d-axis term ``-omega_e L_q i_q`` has no place here.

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

from numba import njit

from .kernels_motor import DQ_POWER, current_phase_law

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


# ---------------------------------------------------------------- current PI (-> V_q)
CPI_KP = SPI_NPAR + 0  # proportional gain [V/A]
CPI_KI = SPI_NPAR + 1  # integral gain [V/(A s)] (> 0)
CPI_VMAX = SPI_NPAR + 2  # q-voltage limit [V] (V_dc / sqrt(3), amplitude-invariant)
CPI_TT = SPI_NPAR + 3  # back-calculation tracking time [s]
CPI_KFF = SPI_NPAR + 4  # back-EMF feed-forward V_ff = K_ff thetad_m [V s/rad]
CPI_IREF_INPUT = SPI_NPAR + 5  # index in u of a direct current reference [A]; -1: speed loop
CPI_KDQ = SPI_NPAR + 6  # decoupling feed-forward V_dq = K_dq thetad_m i_d [V s/(rad A)]
CPI_TANB = SPI_NPAR + 7  # the motor's tan(beta) of i_d = -tan(beta) |i_q| [-]
CPI_IS = SPI_NPAR + 8  # the motor's smoothing current of |i_q| in that law [A]
CPI_NPAR = SPI_NPAR + 9


@njit(cache=True)
def current_reference_input(p, zw, w, u):
    """Unlimited current reference [A] and its derivatives ``d/dz_w, d/dthetad_m``."""
    k = int(p[CPI_IREF_INPUT])
    if k >= 0:
        return u[k], 0.0, 0.0
    x, _ = speed_pi_input(p, zw, w, u)
    return x, p[SPI_KI], -p[SPI_KP]


@njit(cache=True)
def decoupling_feedforward(p, iq, w):
    """``V_dq = K_dq thetad_m i_d(i_q)`` [V] and its derivatives ``d/di_q``, ``d/dthetad_m``."""
    idd, did = current_phase_law(iq, p[CPI_TANB], p[CPI_IS])
    k = p[CPI_KDQ]
    return k * w * idd, k * w * did, k * idd


@njit(cache=True)
def current_pi_input(p, qe, ve, u, seg_i):
    """``(x_v, i_ref, e_i)`` of a current PI with its current limiter on segment ``seg_i``."""
    xr, _, _ = current_reference_input(p, qe[2], ve[3], u)
    iref, _ = clip_on(seg_i, xr, p[SPI_IMAX])
    e = iref - ve[1]
    vdq, _, _ = decoupling_feedforward(p, ve[1], ve[3])
    return p[CPI_KP] * e + p[CPI_KI] * qe[0] + p[CPI_KFF] * ve[3] + vdq, iref, e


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
    _, dvdq_iq, dvdq_w = decoupling_feedforward(p, ve[1], ve[3])
    v, s = clip_on(sv, x, p[CPI_VMAX])
    c = 1.0 / (ki * p[CPI_TT])
    ge[0] += wt * (ve[0] - e - c * (v - x))
    ge[1] += wt * (-DQ_POWER * v)
    # d x / d(state): z_i (K), i_q (C), z_w (K), thetad_m (C)
    dx_zi = ki
    dx_iq = -kp + dvdq_iq
    dx_zw = kp * dr_dzw
    dx_w = kp * dr_dw + p[CPI_KFF] + dvdq_w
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
    """Current PI with back-EMF and decoupling feed-forward and DC-link limit; drives the motor's
    ``Q_q`` row.

    Local DOFs ``(z_i, Q_q, z_w, theta_m)``. Rows: ``z_i``:
    ``g = zd_i - e_i - (V_q - x) / (K_i T_t)``; ``Q_q``: ``g = -3/2 V_q`` (the inverter's voltage
    on the motor's scaled circuit row), with
    ``x = K_p e_i + K_i z_i + K_ff thetad_m + K_dq thetad_m i_d(i_q)``: the paper's PI and
    back-EMF feed-forward plus the decoupling term ``V_dq`` (module docstring: not in the paper;
    volts, the sign of ``omega_e L_d i_d``). ``z_w`` and ``theta_m`` are read only (``i_ref``,
    ``K_ff``, ``V_dq``); ``V_dq`` adds ``K_dq thetad_m di_d/di_q`` to ``dx/di_q`` and
    ``K_dq i_d`` to ``dx/dthetad_m``. Both limiters are linearized on the segments of this state.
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

    The limiter twin of ``switching.switch_valve_segments``: when the solution of a step puts a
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
