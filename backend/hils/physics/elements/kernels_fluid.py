"""The fluid law of a volume node (numba): liquid with entrained air, cavitating at the
vapour pressure. Pure functions of the strain and three fluid constants, used by the volume
kernel (``kernels_hydraulic``), the piston-force signal, the initial state and the Newton
passes on volumes (``solver/volume_newton.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


# The fluid law of a volume: liquid with entrained air, cavitating at the vapour pressure.
#
# The strain ``eps = e / V`` (``e`` the compressed volume, ``V`` the chamber volume) measures the
# fluid in the node: ``V (1 + eps)`` is its volume at 0 Pa gauge. The liquid alone follows the
# linear law ``p = kappa eps``; a volume fraction ``air`` of the mixture at 0 Pa gauge is
# undissolved air, compressed isothermally above the vapour pressure ``p_v`` (its partial
# pressure ``p - p_v``; the vapour fills the cavity at ``p_v``). One unit of the mixture at 0 Pa
# then occupies, at gauge pressure ``p`` (``s = p + s0`` its pressure above the floor,
# ``s0 = p_atm - p_v``)::
#
#     r(p) = (1 - air) kappa / (kappa + p) + air s0 / s        and    1 + eps = 1 / r(p)
#
# With ``air = 0`` this is ``p = kappa eps`` (the law of the first version). As the chamber is
# pulled apart (eps -> -1) the air expands without bound and ``s -> 0+``: the absolute pressure
# tends to the vapour pressure and never goes below it; near the floor ``s ~ air s0 (1 + eps)``.
# Solving ``r(p) = R = 1 / (1 + eps)`` is a quadratic in ``s`` (``k' = kappa - s0``)::
#
#     R s^2 + B s - air s0 k' = 0,   B = R k' - (1 - air) kappa - air s0
#
# whose one positive root is taken (``2 air s0 k' / (B + sqrt(B^2 + 4 R air s0 k'))`` when
# ``B > 0``, to avoid cancellation). The tangent ``beta = dp/deps = r^2 / (-dr/dp)`` is the
# effective bulk modulus of the mixture: ``kappa`` at high pressure, ``~ s0 / air`` (20 MPa
# for 0.5 % air) at 0 Pa gauge, ``air s0`` (500 Pa) in a cavity. The stored energy per unit
# volume ``W(eps) = int_0^eps p deps`` is closed-form (``volume_energy_density``), so the
# element stays conservative: ``U = V W(e / V)`` gives the port forces ``dU/dq_i = lambda_i p``
# and the piston force ``dU/dxi = -V_slope F`` with the chamber force per unit area
# ``F = p (1 + eps) - W`` (``p + p^2 / (2 kappa)`` without air).
@njit(cache=True)
def fluid_pressure(eps, kappa, air, s0):
    """Gauge pressure ``p(eps)`` [Pa] and effective bulk modulus ``beta = dp/deps`` [Pa]."""
    if air <= 0.0:
        return kappa * eps, kappa
    one_eps = 1.0 + eps
    if one_eps < 1e-12:  # no fluid left (a numerical guard: a cavity holds it above 0)
        one_eps = 1e-12
    R = 1.0 / one_eps
    kp = kappa - s0
    B = R * kp - (1.0 - air) * kappa - air * s0
    c = air * s0 * kp
    root = np.sqrt(B * B + 4.0 * R * c)
    if B > 0.0:
        s = 2.0 * c / (B + root)
    else:
        s = (root - B) / (2.0 * R)
    pr = s - s0
    kl = kappa + pr
    drdp = (1.0 - air) * kappa / (kl * kl) + air * s0 / (s * s)  # -dr/dp
    return pr, R * R / drdp


@njit(cache=True)
def fluid_strain(pr, kappa, air, s0):
    """The inverse law ``eps(p)`` [1] (``pr`` gauge pressure [Pa], above ``-s0``)."""
    if air <= 0.0:
        return pr / kappa
    r = (1.0 - air) * kappa / (kappa + pr) + air * s0 / (pr + s0)
    return 1.0 / r - 1.0


@njit(cache=True)
def volume_energy_density(pr, eps, kappa, air, s0):
    """``W = int_0^eps p deps = p eps - int_0^p eps(p') dp'`` [J/m^3] at pressure ``pr``.

    ``1 + eps(p) = (kappa + p)(s0 + p) / (D1 p + D0)`` with ``D1 = (1 - air) kappa + air s0``,
    ``D0 = kappa s0``: its integral is ``p^2 / (2 D1) + c1 p + (c2 / D1) ln(1 + D1 p / D0)``
    with ``c1 = (kappa + s0 - D0 / D1) / D1``, ``c2 = kappa s0 (1 - c1)``.
    """
    if air <= 0.0:
        return 0.5 * pr * eps
    d1 = (1.0 - air) * kappa + air * s0
    d0 = kappa * s0
    c1 = (kappa + s0 - d0 / d1) / d1
    c2 = kappa * s0 * (1.0 - c1)
    integral = pr * pr / (2.0 * d1) + (c1 - 1.0) * pr + (c2 / d1) * np.log1p(d1 * pr / d0)
    return pr * eps - integral


@njit(cache=True)
def chamber_force_per_area(pr, kappa, air, s0):
    """``F = p (1 + eps) - W`` [Pa]: the force of a chamber at gauge pressure ``pr`` on its
    piston per unit area (``dU/dxi = -V_slope F``); ``p + p^2 / (2 kappa)`` without air."""
    eps = fluid_strain(pr, kappa, air, s0)
    return pr * (1.0 + eps) - volume_energy_density(pr, eps, kappa, air, s0)
