"""Rigid linkage of the excavator in cylinder coordinates (SINDYS style): dynamics kernels.

Generalized coordinates ``s = (xi_boom, xi_arm, xi_bucket, psi)``: cylinder strokes from fully
retracted [m] and the swing angle [rad]. Kinematics (joint angles from strokes, positions,
Jacobians, pins) live in :mod:`hils.physics.elements.linkage_kinematics` and are re-exported here.

The element's nonlinear generalized force (left-hand side of the equations of motion) is

    g(s, sd, sdd) = M(s) sdd + h(s, sd) + dV/ds

from Lagrange's equations in ``s`` of

    T = 1/2 sum_k m_k (xdot_k^2 + zdot_k^2 + x_k^2 psidot^2) + 1/2 sum_j I_j thetadot_j^2
        + 1/2 (J_0 + sum_k I_yaw_k) psidot^2,            V = g0 sum_k m_k z_k,

with bodies k = boom, arm, bucket and the payload (a point mass fixed in the bucket frame).
Because ``xi -> theta`` is a change of coordinates, ``g_xi = G^T Q_theta`` with
``G = dtheta/dxi = T diag(dphi/dxi)`` and ``Q_theta`` the pitch-plane generalized force of the
d'Alembert forces ``m_k (a_k - x_k psidot^2 e_x + g0 e_z)`` plus ``I_j thetadd_j``; here
``thetadd = G xidd + T (d2phi/dxi2 * xid^2)`` carries the cylinder-coordinate curvature terms and
``-x psidot^2`` gives the ``-1/2 dJ_psi/dxi psidot^2`` terms. The psi row is
``J_psi psidd + (dJ_psi/ds . sd) psid``. There is no xi-psi inertia coupling, and ``g`` does not
depend on ``psi`` itself.

Parameters come as the flat float64 array ``geo``
(:mod:`hils.physics.elements.linkage_params`), never module globals. Kernels marked
complex-safe accept complex128 state arrays (complex step).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .linkage_kinematics import (
    PIN_NAMES,
    bodies_state,
    body_data,
    cg_positions,
    joint_angles,
    joint_jet,
    pin_positions,
    tip_jacobian,
    tip_position,
)
from .linkage_params import FOOT_X, J0, L_IPITCH, L_LEN, LINK0, LINK_SIZE

__all__ = [
    "G0",
    "PIN_NAMES",
    "cg_positions",
    "joint_angles",
    "kinetic_energy",
    "linkage_eval",
    "linkage_force",
    "mass_matrix",
    "pin_positions",
    "potential_energy",
    "swing_inertia",
    "tip_jacobian",
    "tip_position",
]

G0 = 9.80665  # standard gravity [m/s2]
CSTEP = 1e-30  # complex-step size for the linearization


@njit(cache=True)
def _body_force(k, ox, ovx, oax, oaz, c, s, thd, thdd, psid, psidd, geo):
    """Body k on a link with origin x ox, origin velocity x ovx, acceleration (oax, oaz).

    Returns (fx, fz, moment about the link origin incl. I thetadd, psi-row term).
    """
    _, m, u, v, ip, iy = body_data(k, geo)
    wx = u * c - v * s
    wz = u * s + v * c
    x = ox + wx
    xd = ovx - wz * thd
    fx = m * (oax - wz * thdd - wx * thd * thd - x * psid * psid)
    fz = m * (oaz + wx * thdd - wz * thd * thd + G0)
    gpsi = (m * x * x + iy) * psidd + 2.0 * m * x * xd * psid
    return fx, fz, wx * fz - wz * fx + ip * thdd, gpsi


@njit(cache=True)
def _core(p0, p1, p2, a0, a1, a2, b0, b1, b2, sd, sdd, geo):
    """g as a 4-tuple from the joint jets (p: phi, a: dphi/dxi, b: d2phi/dxi2). No allocation."""
    l0 = geo[LINK0 + L_LEN]
    l1 = geo[LINK0 + LINK_SIZE + L_LEN]
    t0 = p0
    t1 = t0 + p1
    t2 = t1 + p2
    c0, s0, c1, s1, c2, s2 = np.cos(t0), np.sin(t0), np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
    w0 = a0 * sd[0]
    w1 = w0 + a1 * sd[1]
    w2 = w1 + a2 * sd[2]
    e0 = a0 * sdd[0] + b0 * sd[0] * sd[0]
    e1 = e0 + a1 * sdd[1] + b1 * sd[1] * sd[1]
    e2 = e1 + a2 * sdd[2] + b2 * sd[2] * sd[2]
    psid = sd[3]
    psidd = sdd[3]
    # link origins: F (fixed), arm pin P, bucket pin M; velocity x, accelerations
    fx0 = geo[FOOT_X]
    px = fx0 + l0 * c0
    pvx = -l0 * s0 * w0
    pax = -l0 * (s0 * e0 + c0 * w0 * w0)
    paz = l0 * (c0 * e0 - s0 * w0 * w0)
    mx = px + l1 * c1
    mvx = pvx - l1 * s1 * w1
    max_ = pax - l1 * (s1 * e1 + c1 * w1 * w1)
    maz = paz + l1 * (c1 * e1 - s1 * w1 * w1)
    z = 0.0 * pax
    _, _, q0, g0 = _body_force(0, fx0, z, z, z, c0, s0, w0, e0, psid, psidd, geo)
    f1x, f1z, q1, g1 = _body_force(1, px, pvx, pax, paz, c1, s1, w1, e1, psid, psidd, geo)
    f2x, f2z, q2, g2 = _body_force(2, mx, mvx, max_, maz, c2, s2, w2, e2, psid, psidd, geo)
    f3x, f3z, q3, g3 = _body_force(3, mx, mvx, max_, maz, c2, s2, w2, e2, psid, psidd, geo)
    q2 = q2 + q3
    fbx = f2x + f3x  # forces of the bucket bodies, acting on the arm at M
    fbz = f2z + f3z
    q1 = q1 + l1 * (c1 * fbz - s1 * fbx)
    fax = f1x + fbx  # forces of arm + bucket bodies, acting on the boom at P
    faz = f1z + fbz
    q0 = q0 + l0 * (c0 * faz - s0 * fax)
    gpsi = geo[J0] * psidd + g0 + g1 + g2 + g3
    return a0 * (q0 + q1 + q2), a1 * (q1 + q2), a2 * q2, gpsi


@njit(cache=True)
def linkage_force(s, sd, sdd, geo):
    """Nonlinear generalized force g(s, sd, sdd) = M sdd + h + dV/ds, shape (4,).  [complex-safe]"""
    p0, a0, b0 = joint_jet(s[0], 0, geo)
    p1, a1, b1 = joint_jet(s[1], 1, geo)
    p2, a2, b2 = joint_jet(s[2], 2, geo)
    r = _core(p0, p1, p2, a0, a1, a2, b0, b1, b2, sd, sdd, geo)
    out = np.zeros_like(s[:4] + sd[:4] + sdd[:4])  # promoted dtype (float64 or complex128)
    for i in range(4):
        out[i] = r[i]
    return out


@njit(cache=True)
def _mass(p0, p1, p2, a0, a1, a2, geo, out):
    """Fill M(s) (4,4): G^T M_theta G in the xi block, J_psi at (3,3), zero coupling."""
    l0 = geo[LINK0 + L_LEN]
    l1 = geo[LINK0 + LINK_SIZE + L_LEN]
    t0 = p0
    t1 = t0 + p1
    t2 = t1 + p2
    c0, s0, c1, s1, c2, s2 = np.cos(t0), np.sin(t0), np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
    c01 = c0 * c1 + s0 * s1  # cos(t0 - t1)
    m00 = m01 = m02 = m11 = m12 = m22 = 0.0 * c0
    x1 = geo[FOOT_X] + l0 * c0  # arm pin x
    x2 = x1 + l1 * c1  # bucket pin x
    jpsi = geo[J0] + 0.0 * c0
    for k in range(4):
        j, m, u, v, ip, iy = body_data(k, geo)
        c = c0 if j == 0 else (c1 if j == 1 else c2)
        s = s0 if j == 0 else (s1 if j == 1 else s2)
        wx = u * c - v * s
        wz = u * s + v * c
        ww = m * (wx * wx + wz * wz) + ip
        if j == 0:
            m00 += ww
            xo = geo[FOOT_X] + 0.0 * c0
        elif j == 1:
            m00 += m * l0 * l0
            m01 += m * l0 * (c0 * wx + s0 * wz)
            m11 += ww
            xo = x1
        else:
            m00 += m * l0 * l0
            m01 += m * l0 * l1 * c01
            m02 += m * l0 * (c0 * wx + s0 * wz)
            m11 += m * l1 * l1
            m12 += m * l1 * (c1 * wx + s1 * wz)
            m22 += ww
            xo = x2
        jpsi += m * (xo + wx) ** 2 + iy
    # S_ab = sum_{i >= a, j >= b} M_theta_ij, then M_ab = dphi_a dphi_b S_ab
    s22 = m22
    s12 = m12 + m22
    s11 = m11 + 2.0 * m12 + m22
    s02 = m02 + m12 + m22
    s01 = m01 + m02 + m11 + 2.0 * m12 + m22
    s00 = m00 + 2.0 * (m01 + m02 + m12) + m11 + m22
    out[0, 0] = a0 * a0 * s00
    out[0, 1] = out[1, 0] = a0 * a1 * s01
    out[0, 2] = out[2, 0] = a0 * a2 * s02
    out[1, 1] = a1 * a1 * s11
    out[1, 2] = out[2, 1] = a1 * a2 * s12
    out[2, 2] = a2 * a2 * s22
    for i in range(3):
        out[i, 3] = out[3, i] = 0.0
    out[3, 3] = jpsi


@njit(cache=True)
def mass_matrix(s, geo):
    """Generalized mass matrix M(s), shape (4,4), symmetric positive definite.  [complex-safe]"""
    p0, a0, _ = joint_jet(s[0], 0, geo)
    p1, a1, _ = joint_jet(s[1], 1, geo)
    p2, a2, _ = joint_jet(s[2], 2, geo)
    out = np.zeros((4, 4), s.dtype)
    _mass(p0, p1, p2, a0, a1, a2, geo, out)
    return out


@njit(cache=True)
def kinetic_energy(s, sd, geo):
    """Kinetic energy T(s, sd) [J], from the body velocities (not from M).  [complex-safe]"""
    st, thd = bodies_state(s, sd, geo)
    psid = sd[3]
    t = 0.5 * geo[J0] * psid * psid
    for k in range(4):
        _, m, _, _, _, iy = body_data(k, geo)
        t += 0.5 * m * (st[k, 2] ** 2 + st[k, 3] ** 2 + (st[k, 0] * psid) ** 2)
        t += 0.5 * iy * psid * psid
    for j in range(3):
        t += 0.5 * geo[LINK0 + j * LINK_SIZE + L_IPITCH] * thd[j] ** 2
    return t


@njit(cache=True)
def potential_energy(s, geo):
    """Gravitational potential V(s) = g0 sum m_k z_k [J] (zero at the ground).  [complex-safe]"""
    st, _ = bodies_state(s, s, geo)
    v = 0.0 * st[0, 1]
    for k in range(4):
        v += G0 * body_data(k, geo)[1] * st[k, 1]
    return v


@njit(cache=True)
def swing_inertia(s, geo):
    """J_psi(s) = J_0 + sum_k (m_k x_k^2 + I_yaw_k) [kg m2].  [complex-safe]"""
    st, _ = bodies_state(s, s, geo)
    jp = geo[J0] + 0.0 * st[0, 0]
    for k in range(4):
        _, m, _, _, _, iy = body_data(k, geo)
        jp += m * st[k, 0] ** 2 + iy
    return jp


@njit(cache=True)
def linkage_eval(s, sd, sdd, geo, g_out, M_out, C_out, K_out):
    """Fill g (4,) and its exact linearization M = dg/dsdd, C = dg/dsd, K = dg/ds (4,4).

    Real float64 states. M is the mass matrix (g is linear in sdd); C and K by complex-step
    differentiation of the force kernel (step 1e-30, exact to rounding; no allocation).
    K[:, 3] = 0: g does not depend on the swing angle.
    """
    p0, a0, b0 = joint_jet(s[0], 0, geo)
    p1, a1, b1 = joint_jet(s[1], 1, geo)
    p2, a2, b2 = joint_jet(s[2], 2, geo)
    r = _core(p0, p1, p2, a0, a1, a2, b0, b1, b2, sd, sdd, geo)
    for i in range(4):
        g_out[i] = r[i]
        K_out[i, 3] = 0.0
    _mass(p0, p1, p2, a0, a1, a2, geo, M_out)
    ih = 1j * CSTEP
    z = 0j
    # K columns: perturb one stroke (only that joint's jet changes)
    q0, c0, d0 = joint_jet(s[0] + ih, 0, geo)
    r = _core(q0, p1 + z, p2 + z, c0, a1 + z, a2 + z, d0, b1 + z, b2 + z, sd, sdd, geo)
    for i in range(4):
        K_out[i, 0] = r[i].imag / CSTEP
    q1, c1, d1 = joint_jet(s[1] + ih, 1, geo)
    r = _core(p0 + z, q1, p2 + z, a0 + z, c1, a2 + z, b0 + z, d1, b2 + z, sd, sdd, geo)
    for i in range(4):
        K_out[i, 1] = r[i].imag / CSTEP
    q2, c2, d2 = joint_jet(s[2] + ih, 2, geo)
    r = _core(p0 + z, p1 + z, q2, a0 + z, a1 + z, c2, b0 + z, b1 + z, d2, sd, sdd, geo)
    for i in range(4):
        K_out[i, 2] = r[i].imag / CSTEP
    # C columns: perturb one velocity
    sdc = np.empty(4, np.complex128)
    for k in range(4):
        for i in range(4):
            sdc[i] = sd[i]
        sdc[k] = sd[k] + ih
        r = _core(p0, p1, p2, a0, a1, a2, b0, b1, b2, sdc, sdd, geo)
        for i in range(4):
            C_out[i, k] = r[i].imag / CSTEP
