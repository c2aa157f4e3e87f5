"""Linkage kinematics in cylinder coordinates: joint angles from strokes, positions, Jacobians.

Strokes ``xi`` (from fully retracted) give the joint angles ``phi`` (boom absolute, arm relative
to the boom, bucket relative to the arm) by the law of cosines of each cylinder triangle
(pivot O, base pin A, rod pin B; ``phi = sign * acos((a^2 + b^2 - L^2) / (2ab)) + phi0``) and,
for the bucket, through the four-bar I-K-J-L-M (triangle I-K-J gives the idler angle, triangle
M-J-L the bucket). Absolute pitch angles ``theta = T phi``, ``T`` lower-triangular ones.

Each joint returns a second-order "jet" (value, d/dxi, d2/dxi2), computed analytically by the
chain rule. Every function marked complex-safe uses only holomorphic operations on the state
(``acos``, ``sqrt``, ``cos``, ``sin`` and a holomorphic ``atan2``), so complex-step
differentiation through it is exact. Parameters come in the flat array ``geo``
(:mod:`hils.physics.elements.linkage_params`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .linkage_params import (
    ARMCYL_BASE_U,
    ARMCYL_BASE_V,
    BKTCYL_BASE_U,
    BKTCYL_BASE_V,
    BOOMCYL_BASE_X,
    BOOMCYL_BASE_Z,
    C_A,
    C_B,
    C_LMIN,
    C_PHI0,
    C_SIGN,
    CYL0,
    CYL_SIZE,
    FB_BETA_L,
    FB_E,
    FB_G,
    FB_H,
    FOOT_X,
    FOOT_Z,
    IDLER_U,
    IDLER_V,
    L_CG_U,
    L_CG_V,
    L_IPITCH,
    L_IYAW,
    L_LEN,
    L_MASS,
    L_PIN_U,
    L_PIN_V,
    LINK0,
    LINK_SIZE,
    PAYLOAD_MASS,
    PAYLOAD_U,
    PAYLOAD_V,
)

# Side of the line M->J on which the bucket-link pin L lies: -1 = clockwise from M->J.
LINK_SIDE = -1.0


@njit(cache=True)
def _acos_jet(q, q1, q2):
    """acos(q(x)) and its first two derivatives from q, q', q''."""
    w = 1.0 - q * q
    rs = 1.0 / np.sqrt(w)
    return np.arccos(q), -q1 * rs, -q2 * rs - q * q1 * q1 * rs / w


@njit(cache=True)
def _atan2c(y, x):
    """atan2 extended holomorphically around the real values (complex-step safe)."""
    yr = y.real
    xr = x.real
    return np.arctan2(yr, xr) + np.arctan((y * xr - x * yr) / (x * xr + y * yr))


@njit(cache=True)
def _tri_jet(xi, c, geo):
    """Angle of the law-of-cosines triangle of cylinder c (with sign and phase) + 2 derivatives."""
    o = CYL0 + c * CYL_SIZE
    a = geo[o + C_A]
    b = geo[o + C_B]
    length = geo[o + C_LMIN] + xi
    inv = 1.0 / (2.0 * a * b)
    v, d1, d2 = _acos_jet((a * a + b * b - length * length) * inv, -2.0 * length * inv, -2.0 * inv)
    sg = geo[o + C_SIGN]
    return geo[o + C_PHI0] + sg * v, sg * d1, sg * d2


@njit(cache=True)
def _fourbar_jet(xi, geo):
    """Bucket angle relative to the arm through the four-bar I-K-J-L-M, + 2 derivatives."""
    psi, p1, p2 = _tri_jet(xi, 2, geo)  # angle of K->J in the arm frame
    e = geo[FB_E]
    h = geo[FB_H]
    k = h * h - geo[FB_G] ** 2
    cs = np.cos(psi)
    sn = np.sin(psi)
    dx = geo[IDLER_U] + e * cs - geo[LINK0 + LINK_SIZE + L_LEN]  # J - M in the arm frame
    dz = geo[IDLER_V] + e * sn
    dx1 = -e * sn * p1
    dz1 = e * cs * p1
    dx2 = -e * cs * p1 * p1 - e * sn * p2
    dz2 = -e * sn * p1 * p1 + e * cs * p2
    S = dx * dx + dz * dz
    S1 = 2.0 * (dx * dx1 + dz * dz1)
    S2 = 2.0 * (dx1 * dx1 + dz1 * dz1 + dx * dx2 + dz * dz2)
    num = dx * dz1 - dz * dx1
    delta = _atan2c(dz, dx)  # angle of M->J
    d1 = num / S
    d2 = (dx * dz2 - dz * dx2) / S - num * S1 / (S * S)
    # angle JML: cos = (S + h^2 - g^2) / (2 h sqrt(S)), as a function of S = |MJ|^2
    sq = np.sqrt(S)
    r = (S + k) / (2.0 * h * sq)
    r_s = (0.5 / sq - 0.5 * k / (S * sq)) / (2.0 * h)
    r_ss = (-0.25 / (S * sq) + 0.75 * k / (S * S * sq)) / (2.0 * h)
    eps, e1, e2 = _acos_jet(r, r_s * S1, r_ss * S1 * S1 + r_s * S2)
    return delta + LINK_SIDE * eps - geo[FB_BETA_L], d1 + LINK_SIDE * e1, d2 + LINK_SIDE * e2


@njit(cache=True)
def joint_jet(xi, c, geo):
    """(phi_c, dphi_c/dxi_c, d2phi_c/dxi_c2), joint c = 0 boom, 1 arm, 2 bucket.  [complex-safe]"""
    if c == 2:
        return _fourbar_jet(xi, geo)
    return _tri_jet(xi, c, geo)


@njit(cache=True)
def joint_angles(xi, geo):
    """phi[3] (boom abs., arm rel., bucket rel.) and dphi/dxi, d2phi/dxi2.  [complex-safe]"""
    phi = np.empty(3, xi.dtype)
    d1 = np.empty(3, xi.dtype)
    d2 = np.empty(3, xi.dtype)
    for c in range(3):
        phi[c], d1[c], d2[c] = joint_jet(xi[c], c, geo)
    return phi, d1, d2


@njit(cache=True)
def body_data(k, geo):
    """Body k = 0 boom, 1 arm, 2 bucket, 3 payload (point mass in the bucket frame):
    (link index, mass, cg along, cg offset, pitch inertia, yaw inertia)."""
    if k == 3:
        return 2, geo[PAYLOAD_MASS], geo[PAYLOAD_U], geo[PAYLOAD_V], 0.0, 0.0
    o = LINK0 + k * LINK_SIZE
    return k, geo[o + L_MASS], geo[o + L_CG_U], geo[o + L_CG_V], geo[o + L_IPITCH], geo[o + L_IYAW]


@njit(cache=True)
def frames(phi, geo):
    """theta[3], cos, sin, and the link origins F, P, M plus the tooth tip, shape (4,2)."""
    th = np.empty(3, phi.dtype)
    th[0] = phi[0]
    th[1] = th[0] + phi[1]
    th[2] = th[1] + phi[2]
    cs = np.cos(th)
    sn = np.sin(th)
    org = np.empty((4, 2), phi.dtype)
    org[0, 0] = geo[FOOT_X]
    org[0, 1] = geo[FOOT_Z]
    for j in range(3):
        ln = geo[LINK0 + j * LINK_SIZE + L_LEN]
        org[j + 1, 0] = org[j, 0] + ln * cs[j]
        org[j + 1, 1] = org[j, 1] + ln * sn[j]
    return th, cs, sn, org


@njit(cache=True)
def bodies_state(s, sd, geo):
    """Per body k: (x, z, xdot, zdot) in the attachment plane, shape (4,4); thetadot (3,).

    Straight from the chain geometry (independent of the force kernel; used for the energies).
    """
    dt = (s[:4] + sd[:4]).dtype
    phi, d1, _ = joint_angles(s[:3], geo)
    _, cs, sn, org = frames(phi, geo)
    thd = np.empty(3, dt)
    acc = 0.0 * sd[0] * d1[0]
    for j in range(3):
        acc = acc + d1[j] * sd[j]
        thd[j] = acc
    out = np.empty((4, 4), dt)
    for k in range(4):
        j, _, u, v, _, _ = body_data(k, geo)
        wx = u * cs[j] - v * sn[j]
        wz = u * sn[j] + v * cs[j]
        vx = -wz * thd[j]
        vz = wx * thd[j]
        for i in range(j):
            ln = geo[LINK0 + i * LINK_SIZE + L_LEN]
            vx -= ln * sn[i] * thd[i]
            vz += ln * cs[i] * thd[i]
        out[k, 0] = org[j, 0] + wx
        out[k, 1] = org[j, 1] + wz
        out[k, 2] = vx
        out[k, 3] = vz
    return out, thd


@njit(cache=True)
def cg_positions(s, geo):
    """CG (x, z) of boom, arm and bucket (bucket incl. payload), shape (3,2).  [complex-safe]"""
    st, _ = bodies_state(s, s, geo)
    out = np.empty((3, 2), st.dtype)
    for k in range(2):
        out[k, 0] = st[k, 0]
        out[k, 1] = st[k, 1]
    mb = body_data(2, geo)[1]
    mp = body_data(3, geo)[1]
    for c in range(2):
        out[2, c] = (mb * st[2, c] + mp * st[3, c]) / (mb + mp)
    return out


@njit(cache=True)
def tip_position(s, geo):
    """Bucket tooth tip (x, z) [m], shape (2,).  [complex-safe]"""
    phi, _, _ = joint_angles(s[:3], geo)
    return frames(phi, geo)[3][3].copy()


@njit(cache=True)
def tip_jacobian(s, geo):
    """d(tip x, tip z)/ds, shape (2,4) (psi column zero: plane coordinates).  [complex-safe]"""
    phi, d1, _ = joint_angles(s[:3], geo)
    _, cs, sn, _ = frames(phi, geo)
    out = np.zeros((2, 4), s.dtype)
    px = 0.0 * s[0]
    pz = 0.0 * s[0]
    for j in range(2, -1, -1):
        ln = geo[LINK0 + j * LINK_SIZE + L_LEN]
        px = px - ln * sn[j]
        pz = pz + ln * cs[j]
        out[0, j] = d1[j] * px
        out[1, j] = d1[j] * pz
    return out


#: Order of the rows of pin_positions.
PIN_NAMES = (
    "boom_foot",
    "boom_cylinder_base",
    "boom_cylinder_rod",
    "arm_cylinder_base",
    "arm_pin",
    "arm_cylinder_rod",
    "bucket_cylinder_base",
    "idler_pivot",
    "bucket_cylinder_rod",
    "bucket_pin",
    "bucket_link_pin",
    "tooth_tip",
)


@njit(cache=True)
def pin_positions(s, geo):
    """Named points (x, z) for drawing, shape (12,2), rows in the order of PIN_NAMES:

    0 boom foot F, 1 boom-cyl base A1, 2 boom-cyl rod B1, 3 arm-cyl base C2, 4 arm pin P,
    5 arm-cyl rod D2, 6 bucket-cyl base I, 7 idler pivot K, 8 bucket-cyl rod = idler/link pin J,
    9 bucket pin M, 10 bucket-link pin L on the bucket, 11 tooth tip.
    """
    phi, _, _ = joint_angles(s[:3], geo)
    _, cs, sn, org = frames(phi, geo)
    psi, _, _ = _tri_jet(s[2], 2, geo)  # idler angle K->J, arm frame
    e = geo[FB_E]
    b0, b1, b2 = LINK0, LINK0 + LINK_SIZE, LINK0 + 2 * LINK_SIZE
    spec = (  # (frame: -1 plane, 0 boom, 1 arm, 2 bucket; along; offset)
        (-1, geo[FOOT_X], geo[FOOT_Z]),
        (-1, geo[BOOMCYL_BASE_X], geo[BOOMCYL_BASE_Z]),
        (0, geo[b0 + L_PIN_U], geo[b0 + L_PIN_V]),
        (0, geo[ARMCYL_BASE_U], geo[ARMCYL_BASE_V]),
        (0, geo[b0 + L_LEN], 0.0),
        (1, geo[b1 + L_PIN_U], geo[b1 + L_PIN_V]),
        (1, geo[BKTCYL_BASE_U], geo[BKTCYL_BASE_V]),
        (1, geo[IDLER_U], geo[IDLER_V]),
        (1, geo[IDLER_U] + e * np.cos(psi), geo[IDLER_V] + e * np.sin(psi)),
        (1, geo[b1 + L_LEN], 0.0),
        (2, geo[b2 + L_PIN_U], geo[b2 + L_PIN_V]),
        (2, geo[b2 + L_LEN], 0.0),
    )
    out = np.empty((12, 2), s.dtype)
    for n in range(12):
        j, u, v = spec[n]
        if j < 0:
            out[n, 0] = u
            out[n, 1] = v
        else:
            out[n, 0] = org[j, 0] + u * cs[j] - v * sn[j]
            out[n, 1] = org[j, 1] + u * sn[j] + v * cs[j]
    return out
