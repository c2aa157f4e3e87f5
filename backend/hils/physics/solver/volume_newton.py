"""Newton passes on the volume nodes within a step (numba).

The Newmark step linearizes every element once, at step n. That is second order while the
elements are smooth on the scale of a step, which the fluid law of a volume is not near the
cavitation floor: its stiffness ``beta = dp/deps`` falls four decades (``kappa`` to ``air s0``)
over a few kPa (``kernels_fluid``). A chamber that leaves a
cavity within a step is then solved with the cavity's stiffness and overshoots.

So after each solve, every volume whose stiffness at n+1 differs from the one it was
linearized with by more than ``BETA_RATIO`` is linearized again at the new state (a Newton
iteration restricted to the volumes): its contribution to the assembled model, written at step
n as ``g_e(l) + K_e(l) (q_n - l)`` and ``K_e(l)`` for a linearization point ``l``, is replaced by
the one at ``l = q_{n+1}``, and ``compiled.newmark_step`` solves again. With the liquid law
(no air) the stiffness is nearly constant and no pass is taken.
"""

from __future__ import annotations

from numba import njit

from ..elements.kernels_fluid import fluid_pressure
from ..elements.kernels_hydraulic import (
    VOL_AIR,
    VOL_KAPPA,
    VOL_S0,
    volume_compressed,
    volume_kernel,
)
from .scatter import gather_local

BETA_RATIO = 1.25  # re-linearize a volume whose stiffness changed by more than this factor


@njit(cache=True)
def volume_stiffness(p, qe):
    """``beta = dp/deps`` [Pa] of a volume at local state ``qe``."""
    e, V = volume_compressed(p, qe)
    return fluid_pressure(e / V, p[VOL_KAPPA], p[VOL_AIR], p[VOL_S0])[1]


@njit(cache=True)
def note_linearization(groups, q, ws, le):
    """Record each volume's linearization point (local q) and stiffness at step n."""
    P, D = groups.volume
    nloc = D.shape[1]
    for e in range(P.shape[0]):
        if P[e, VOL_AIR] <= 0.0:  # the liquid law: constant stiffness, never re-linearized
            continue
        for i in range(nloc):
            k = D[e, i]
            le.qe[i] = q[k] if k >= 0 else 0.0
            ws.vlin[e, i] = le.qe[i]
        ws.vbeta[e] = volume_stiffness(P[e], le.qe)


@njit(cache=True)
def _add_contribution(P, D, e, ws, le, sign):
    """``sign`` x the element's linear model at the point in ``le.qe``, written at step n
    (``le.ve`` holds the local q of step n): ``g += g_e + K_e (q_n - l)``, ``K += K_e``."""
    nloc = D.shape[1]
    qe, ve, ae, ge, Me, Ce, Ke = le.qe, le.ve, le.ae, le.ge, le.Me, le.Ce, le.Ke
    for i in range(nloc):
        ge[i] = 0.0
        for j in range(nloc):
            Ke[i, j] = 0.0
    volume_kernel(P[e], qe, ae, ae, ae, ge, Me, Ce, Ke)
    for i in range(nloc):
        gi = D[e, i]
        if gi < 0:
            continue
        acc = ge[i]
        for j in range(nloc):
            if D[e, j] >= 0:
                acc += Ke[i, j] * (ve[j] - qe[j])
                ws.K[gi, D[e, j]] += sign * Ke[i, j]
        ws.g[gi] += sign * acc


@njit(cache=True)
def relinearize_volumes(groups, ws, q_new, le):
    """Re-linearize at ``q_new`` the volumes whose stiffness moved by more than
    ``BETA_RATIO`` since their linearization; True if any did (then solve again)."""
    P, D = groups.volume
    nloc = D.shape[1]
    changed = False
    for e in range(P.shape[0]):
        if P[e, VOL_AIR] <= 0.0:
            continue
        gather_local(D, e, q_new, ws.qn, ws.qn, le, False, False, True)
        b_new = volume_stiffness(P[e], le.qe)
        b_old = ws.vbeta[e]
        if b_new < BETA_RATIO * b_old:
            continue
        for i in range(nloc):  # take out the old linear model (at l = vlin)
            le.qe[i] = ws.vlin[e, i]
        _add_contribution(P, D, e, ws, le, -1.0)
        gather_local(D, e, q_new, ws.qn, ws.qn, le, False, False, True)
        _add_contribution(P, D, e, ws, le, 1.0)  # and put in the new one (at l = q_new)
        for i in range(nloc):
            ws.vlin[e, i] = le.qe[i]
        ws.vbeta[e] = b_new
        changed = True
    return changed
