"""Compiled kernels of the mechanical elements other than the linkage (numba).

Same signature as the hydraulic kernels: ``kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke)`` adds the
element's generalized force ``g`` (left-hand side of ``g = f``) and its linearization.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# ---------------------------------------------------------------- cylinder seal friction + ends
CYL_FC = 0  # Coulomb seal friction [N]
CYL_VS = 1  # smoothing speed of the Coulomb term [m/s]
CYL_CV = 2  # viscous friction [N s/m]
CYL_STROKE = 3  # full stroke [m]
CYL_LCUSH = 4  # cushion length at each end [m]
CYL_CCUSH = 5  # cushion damping at full cushion depth [N s/m]
CYL_KSTOP = 6  # end-stop stiffness beyond the stroke [N/m]
CYL_NPAR = 7


@njit(cache=True)
def cushion_depth(p, x):
    """Depth into the end cushions as a fraction 0..1 (0 in mid-stroke), and d depth / dx."""
    lc = p[CYL_LCUSH]
    if x < lc:
        return min((lc - x) / lc, 1.0), (-1.0 / lc if x > 0.0 else 0.0)
    top = p[CYL_STROKE] - lc
    if x > top:
        return min((x - top) / lc, 1.0), (1.0 / lc if x < p[CYL_STROKE] else 0.0)
    return 0.0, 0.0


@njit(cache=True)
def stop_overrun(p, x):
    """Overrun beyond the stroke ends [m] (negative below 0, positive above the stroke)."""
    if x < 0.0:
        return x
    if x > p[CYL_STROKE]:
        return x - p[CYL_STROKE]
    return 0.0


STOP_BELOW = -1  # in the stop below 0 (retracted past the stroke's start)
STOP_FREE = 0
STOP_ABOVE = 1  # in the stop beyond the full stroke


@njit(cache=True)
def stop_segment(p, x):
    """Which line of the piecewise-linear end-stop spring the stroke ``x`` is on."""
    if x < 0.0:
        return STOP_BELOW
    if x > p[CYL_STROKE]:
        return STOP_ABOVE
    return STOP_FREE


@njit(cache=True)
def stop_law(p, x, seg):
    """End-stop force [N] and stiffness [N/m] on segment ``seg``, its line extended to ``x``
    (``k (x - 0)`` below, ``k (x - stroke)`` above, 0 free): the switching pass moves a
    cylinder that enters or leaves a stop within a step onto the other line."""
    k = p[CYL_KSTOP]
    if seg == STOP_BELOW:
        return k * x, k
    if seg == STOP_ABOVE:
        return k * (x - p[CYL_STROKE]), k
    return 0.0, 0.0


@njit(cache=True)
def cylinder_mech_force(p, x, v):
    """Friction, cushion damping and end-stop force on the stroke [N] (opposes motion/overrun)."""
    th = np.tanh(v / p[CYL_VS])
    depth, _ = cushion_depth(p, x)
    return (
        p[CYL_FC] * th
        + p[CYL_CV] * v
        + p[CYL_CCUSH] * depth * v
        + p[CYL_KSTOP] * stop_overrun(p, x)
    )


@njit(cache=True)
def cylinder_mech_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """Seal friction, end cushions and end stops of a double-acting cylinder (DOF: stroke xi).

    ``F = Fc tanh(v / v_s) + c_v v + c_cush d(xi) v + k_stop overrun(xi)``, where ``d`` rises
    linearly from 0 to 1 over the cushion length at each end (an optional rod damper: the
    shipped machine's cushions are throttles of the chambers' outlets, ``cushion_kernel``,
    and its ``c_cush`` is 0), and the stop spring acts only beyond the stroke. Positive F
    opposes extension.
    The stop is piecewise linear (``stop_segment``): linearized on the segment of step n and
    switched within the step like the valves (``switching.switch_stop_segments``).
    """
    x = qe[0]
    v = ve[0]
    th = np.tanh(v / p[CYL_VS])
    depth, ddepth = cushion_depth(p, x)
    _, k_stop = stop_law(p, x, stop_segment(p, x))
    ge[0] += cylinder_mech_force(p, x, v)
    Ce[0, 0] += p[CYL_FC] * (1.0 - th * th) / p[CYL_VS] + p[CYL_CV] + p[CYL_CCUSH] * depth
    Ke[0, 0] += p[CYL_CCUSH] * ddepth * v + k_stop


@njit(cache=True)
def cylinder_mech_energy(p, x):
    """Energy stored in the end-stop springs [J]."""
    o = stop_overrun(p, x)
    return 0.5 * p[CYL_KSTOP] * o * o


@njit(cache=True)
def cylinder_mech_dissipation(p, x, v):
    """Power dissipated by friction and cushions [W]."""
    depth, _ = cushion_depth(p, x)
    th = np.tanh(v / p[CYL_VS])
    return (p[CYL_FC] * th + p[CYL_CV] * v + p[CYL_CCUSH] * depth * v) * v


# ---------------------------------------------------------------- swing reducer
RED_N = 0  # ratio motor / ring [-]
RED_K = 1  # torsional stiffness referred to the ring [N m/rad]
RED_C = 2  # torsional damping referred to the ring [N m s/rad]
RED_LOSS = 3  # mesh loss fraction 1 - eta [-]
RED_TS = 4  # torque smoothing of |T| [N m]
RED_WS = 5  # speed smoothing of the loss direction [rad/s]
RED_NPAR = 6


@njit(cache=True)
def reducer_torque(p, qe, ve):
    """Ring torque ``T_r = k (theta_m/N - psi) + c (thetad_m/N - psid)`` [N m]."""
    n = p[RED_N]
    return p[RED_K] * (qe[0] / n - qe[1]) + p[RED_C] * (ve[0] / n - ve[1])


@njit(cache=True)
def reducer_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """Reducer (planetary + pinion/ring) between motor angle and swing angle.

    ::

        theta_m ──[ 1:N ]──┬─ k_t ─┬── psi      (twist delta = theta_m / N - psi, at the ring)
                           └─ c_t ─┘

    Local DOFs ``(theta_m, psi)``. ``g_theta_m = T_r / N`` (the torque the motor shaft must
    deliver), ``g_psi = -T_r + L`` with the mesh loss ``L = (1 - eta) sqrt(T_r^2 + T_s^2)
    tanh(psid / w_s)``: a load-proportional friction at the ring that always dissipates.
    """
    n = p[RED_N]
    k = p[RED_K]
    c = p[RED_C]
    eta_l = p[RED_LOSS]
    tr = reducer_torque(p, qe, ve)
    s = np.sqrt(tr * tr + p[RED_TS] * p[RED_TS])
    h = np.tanh(ve[1] / p[RED_WS])
    loss = eta_l * s * h
    ge[0] += tr / n
    ge[1] += -tr + loss
    dtr_q0 = k / n
    dtr_q1 = -k
    dtr_v0 = c / n
    dtr_v1 = -c
    dl_dtr = eta_l * (tr / s) * h
    Ke[0, 0] += dtr_q0 / n
    Ke[0, 1] += dtr_q1 / n
    Ke[1, 0] += -dtr_q0 + dl_dtr * dtr_q0
    Ke[1, 1] += -dtr_q1 + dl_dtr * dtr_q1
    Ce[0, 0] += dtr_v0 / n
    Ce[0, 1] += dtr_v1 / n
    Ce[1, 0] += -dtr_v0 + dl_dtr * dtr_v0
    Ce[1, 1] += -dtr_v1 + dl_dtr * dtr_v1 + eta_l * s * (1.0 - h * h) / p[RED_WS]


@njit(cache=True)
def reducer_energy(p, qe):
    """Torsional spring energy [J]."""
    d = qe[0] / p[RED_N] - qe[1]
    return 0.5 * p[RED_K] * d * d


@njit(cache=True)
def reducer_dissipation(p, qe, ve):
    """Power lost in torsional damping and gear mesh [W]."""
    n = p[RED_N]
    dd = ve[0] / n - ve[1]
    tr = reducer_torque(p, qe, ve)
    s = np.sqrt(tr * tr + p[RED_TS] * p[RED_TS])
    return p[RED_C] * dd * dd + p[RED_LOSS] * s * np.tanh(ve[1] / p[RED_WS]) * ve[1]


# ---------------------------------------------------------------- slewing bearing friction
BRG_TC = 0  # Coulomb friction torque [N m]
BRG_WS = 1  # smoothing speed [rad/s]
BRG_CV = 2  # viscous coefficient [N m s/rad]
BRG_NPAR = 3


@njit(cache=True)
def bearing_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """Slewing-bearing friction on psi: ``T = T_c tanh(psid / w_s) + c_v psid``."""
    h = np.tanh(ve[0] / p[BRG_WS])
    ge[0] += p[BRG_TC] * h + p[BRG_CV] * ve[0]
    Ce[0, 0] += p[BRG_TC] * (1.0 - h * h) / p[BRG_WS] + p[BRG_CV]


@njit(cache=True)
def bearing_dissipation(p, ve):
    """Power lost in the bearing [W]."""
    return (p[BRG_TC] * np.tanh(ve[0] / p[BRG_WS]) + p[BRG_CV] * ve[0]) * ve[0]
