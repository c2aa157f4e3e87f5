"""Digging reaction at the bucket tip (paper 2.1), compiled.

The soil acts on the bucket tooth tip only while the tip is below the ground line ``z_g``.
With penetration ``d = z_g - z_tip > 0`` and the tip velocity ``v = (xd, zd, x psid)``
(radial, vertical, tangential: swinging with the bucket in the ground is resisted too):

* bearing: ``F_bear = k_b d`` upward (the soil carries the bucket; conservative, ``1/2 k_b d^2``);
* cutting: ``F_cut = -k_cut d v / sqrt(|v|^2 + v_s^2)``: opposes the tip's motion, grows with
  the depth of cut ("a function of bucket angle and trajectory" in the paper), purely dissipative.

Generalized force on ``s = (xi_1, xi_2, xi_3, psi)`` (left-hand side): ``g = -J^T F`` with the tip
Jacobian ``J``. The linearization is exact by complex-step differentiation (step 1e-30).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .linkage import tip_jacobian, tip_position

SOIL_ZG = 0  # ground height [m]
SOIL_KCUT = 1  # cutting resistance per metre of penetration [N/m]
SOIL_KBEAR = 2  # bearing stiffness [N/m]
SOIL_VS = 3  # smoothing speed of the cutting direction [m/s]
SOIL_GEO = 4  # the linkage geometry array follows
CSTEP = 1e-30


@njit(cache=True)
def soil_force(p, s, sd):
    """Generalized soil force g (4,) at state (s, sd); complex-safe."""
    geo = p[SOIL_GEO:]
    g = np.zeros(4, dtype=s.dtype)
    tip = tip_position(s, geo)
    d = p[SOIL_ZG] - tip[1]
    if d.real <= 0.0:
        return g
    J = tip_jacobian(s, geo)
    vx = J[0, 0] * sd[0] + J[0, 1] * sd[1] + J[0, 2] * sd[2]
    vz = J[1, 0] * sd[0] + J[1, 1] * sd[1] + J[1, 2] * sd[2]
    vt = tip[0] * sd[3]
    w = p[SOIL_KCUT] * d / np.sqrt(vx * vx + vz * vz + vt * vt + p[SOIL_VS] ** 2)
    fx = -w * vx
    fz = -w * vz + p[SOIL_KBEAR] * d
    ft = -w * vt
    for j in range(3):
        g[j] = -(J[0, j] * fx + J[1, j] * fz)
    g[3] = -tip[0] * ft
    return g


@njit(cache=True)
def soil_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """Digging reaction: adds g, C = dg/dsd, K = dg/ds (complex step) when the tip is in soil."""
    s = qe[:4]
    sd = ve[:4]
    geo = p[SOIL_GEO:]
    tip = tip_position(s, geo)
    if p[SOIL_ZG] - tip[1] <= 0.0:
        return
    g0 = soil_force(p, s, sd)
    for i in range(4):
        ge[i] += g0[i]
    sc = s.astype(np.complex128)
    sdc = sd.astype(np.complex128)
    for j in range(4):
        sc[j] += 1j * CSTEP
        gk = soil_force(p, sc, sdc)
        sc[j] -= 1j * CSTEP
        sdc[j] += 1j * CSTEP
        gc = soil_force(p, sc, sdc)
        sdc[j] -= 1j * CSTEP
        for i in range(4):
            Ke[i, j] += gk[i].imag / CSTEP
            Ce[i, j] += gc[i].imag / CSTEP


@njit(cache=True)
def soil_energy(p, s):
    """Bearing spring energy [J]."""
    tip = tip_position(s, p[SOIL_GEO:])
    d = p[SOIL_ZG] - tip[1]
    return 0.5 * p[SOIL_KBEAR] * d * d if d > 0.0 else 0.0


@njit(cache=True)
def soil_dissipation(p, s, sd):
    """Power dissipated by cutting [W] (bearing power excluded: it is stored)."""
    geo = p[SOIL_GEO:]
    tip = tip_position(s, geo)
    d = p[SOIL_ZG] - tip[1]
    if d <= 0.0:
        return 0.0
    J = tip_jacobian(s, geo)
    vx = J[0, 0] * sd[0] + J[0, 1] * sd[1] + J[0, 2] * sd[2]
    vz = J[1, 0] * sd[0] + J[1, 1] * sd[1] + J[1, 2] * sd[2]
    vt = tip[0] * sd[3]
    v2 = vx * vx + vz * vz + vt * vt
    return p[SOIL_KCUT] * d * v2 / np.sqrt(v2 + p[SOIL_VS] ** 2)
