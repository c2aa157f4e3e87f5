"""The compiled path: packed element groups, assembly and the Newmark step in numba.

``pack(model)`` turns a Model into one group per element kind: a parameter matrix ``P`` (one row
per element) and a DOF-index matrix ``D`` (global index per local slot, -1 unused). The step
function takes everything as arguments (never module globals, so numba's cache cannot freeze a
stale parameter) and allocates nothing: the workspace is preallocated by ``Workspace``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .assembly import Model
from .element import Kind
from .kernels_hydraulic import (
    PWD_FROM,
    PWD_TO,
    line_kernel,
    orifice_kernel,
    pwd_kernel,
    volume_kernel,
    volume_pressure,
)
from .kernels_linkage import linkage_kernel
from .kernels_mech import bearing_kernel, cylinder_mech_kernel, reducer_kernel
from .kernels_soil import soil_kernel
from .linsolve import solve_scaled


def pack(model: Model) -> tuple[np.ndarray, ...]:
    """Packed groups ``(P_0, D_0, P_1, D_1, ...)`` in ``Kind`` order."""
    out: list[np.ndarray] = []
    for kind in Kind:
        els = [e for e in model.elements if e.kind == kind]
        if not els:
            out += [np.zeros((0, 1)), np.full((0, 1), -1, dtype=np.int64)]
            continue
        npar = max(len(e.params) for e in els)
        nloc = max(len(e.dofs) for e in els)
        P = np.zeros((len(els), npar))
        D = np.full((len(els), nloc), -1, dtype=np.int64)
        for i, e in enumerate(els):
            P[i, : len(e.params)] = e.params
            D[i, : len(e.dofs)] = model.local_index(e)
        out += [np.ascontiguousarray(P), np.ascontiguousarray(D)]
    return tuple(out)


@njit(cache=True)
def gather_local(D, e, q, v, a, le):
    """Local state of element ``e`` of a group into the scratch ``le``; zero its outputs."""
    nloc = D.shape[1]
    qe, ve, ae, ge, Me, Ce, Ke = le
    for i in range(nloc):
        k = D[e, i]
        if k >= 0:
            qe[i] = q[k]
            ve[i] = v[k]
            ae[i] = a[k]
        else:
            qe[i] = 0.0
            ve[i] = 0.0
            ae[i] = 0.0
        ge[i] = 0.0
        for j in range(nloc):
            Me[i, j] = 0.0
            Ce[i, j] = 0.0
            Ke[i, j] = 0.0


@njit(cache=True)
def scatter_local(D, e, le, g, M, C, K):
    """Add element ``e``'s local result from ``le`` into the global arrays."""
    nloc = D.shape[1]
    _, _, _, ge, Me, Ce, Ke = le
    for i in range(nloc):
        gi = D[e, i]
        if gi < 0:
            continue
        g[gi] += ge[i]
        for j in range(nloc):
            gj = D[e, j]
            if gj < 0:
                continue
            M[gi, gj] += Me[i, j]
            C[gi, gj] += Ce[i, j]
            K[gi, gj] += Ke[i, j]


@njit(cache=True)
def node_pressure_difference(p, pn):
    """``p_from - p_to`` across a valve's branch at step n (the tank is at 0)."""
    i = int(p[PWD_FROM])
    j = int(p[PWD_TO])
    return (pn[i] if i >= 0 else 0.0) - (pn[j] if j >= 0 else 0.0)


@njit(cache=True)
def assemble(groups, q, v, a, u, g, M, C, K, le, pn, ctx):
    """Global ``g, M, C, K`` (zeroed here) from all element groups, in ``Kind`` order.

    One explicit loop per kind (numba cannot cache a function that receives kernels as
    first-class function values). ``pn`` receives every node's pressure at step n, which the
    check and relief valves read (through ``ctx``) to know their segment.
    """
    g[:] = 0.0
    M[:, :] = 0.0
    C[:, :] = 0.0
    K[:, :] = 0.0
    qe, ve, ae, ge, Me, Ce, Ke = le
    P, D = groups[0], groups[1]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        linkage_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K)
    P, D = groups[2], groups[3]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        volume_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        pn[e] = volume_pressure(P[e], qe)
        scatter_local(D, e, le, g, M, C, K)
    P, D = groups[4], groups[5]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        line_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K)
    P, D = groups[6], groups[7]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        orifice_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K)
    P, D = groups[8], groups[9]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        ctx[0] = node_pressure_difference(P[e], pn)
        pwd_kernel(P[e], qe, ve, ae, ctx, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K)
    P, D = groups[10], groups[11]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        cylinder_mech_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K)
    P, D = groups[12], groups[13]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        reducer_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K)
    P, D = groups[14], groups[15]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        bearing_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K)
    P, D = groups[16], groups[17]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le)
        soil_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K)


@njit(cache=True)
def newmark_step(
    groups, q, v, a, u_next, f_next, free, pres, qp, vp, ap, dt, beta, gamma, ws, le, reaction
):
    """One Newmark step in place (see ``newmark.py`` for the equations).

    ``q, v, a`` are overwritten with step n+1; ``reaction`` receives the prescribed rows'
    reactions. Returns False if the system was singular or the new state is not finite.
    """
    g, M, C, K, fbar, w, z, y, A, b, scale, pn, ctx = ws
    n = q.shape[0]
    nf = free.shape[0]
    assemble(groups, q, v, a, u_next, g, M, C, K, le, pn, ctx)
    for i in range(n):
        acc = g[i]
        for j in range(n):
            acc -= M[i, j] * a[j] + C[i, j] * v[j] + K[i, j] * q[j]
        fbar[i] = acc
        z[i] = q[i] + dt * v[i] + dt * dt * (0.5 - beta) * a[i]
        w[i] = v[i] + dt * (1.0 - gamma) * a[i]
        y[i] = 0.0
    for k in range(pres.shape[0]):
        i = pres[k]
        z[i] = qp[k]
        w[i] = vp[k]
        y[i] = ap[k]
    c1 = gamma * dt
    c2 = beta * dt * dt
    for ii in range(nf):
        i = free[ii]
        acc = f_next[i] - fbar[i]
        for j in range(n):
            acc -= C[i, j] * w[j] + K[i, j] * z[j] + M[i, j] * y[j]
        b[ii] = acc
        for jj in range(nf):
            j = free[jj]
            A[ii, jj] = M[i, j] + c1 * C[i, j] + c2 * K[i, j]
    ok = solve_scaled(A[:nf, :nf], b[:nf], scale[:nf])
    for i in range(n):
        a[i] = y[i]
        q[i] = z[i]
        v[i] = w[i]
    for ii in range(nf):
        i = free[ii]
        a[i] = b[ii]
        q[i] = z[i] + c2 * b[ii]
        v[i] = w[i] + c1 * b[ii]
    for k in range(pres.shape[0]):
        i = pres[k]
        acc = fbar[i] - f_next[i]
        for j in range(n):
            acc += M[i, j] * a[j] + C[i, j] * v[j] + K[i, j] * q[j]
        reaction[k] = acc
    for i in range(n):
        if not (np.isfinite(q[i]) and np.isfinite(v[i])):
            return False
    return ok


@dataclass
class Workspace:
    """Preallocated arrays of the compiled step for a model of n DOFs."""

    n: int

    def __post_init__(self) -> None:
        n = self.n
        nl = 16
        self.ws = (
            np.zeros(n),
            np.zeros((n, n)),
            np.zeros((n, n)),
            np.zeros((n, n)),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),
            np.zeros((n, n)),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),  # node pressures at step n (at most one node per DOF)
            np.zeros(1),  # valve context
        )
        self.f = np.zeros(n)  # external forces at n+1 (none in the excavator model)
        self.le = (
            np.zeros(nl),
            np.zeros(nl),
            np.zeros(nl),
            np.zeros(nl),
            np.zeros((nl, nl)),
            np.zeros((nl, nl)),
            np.zeros((nl, nl)),
        )
