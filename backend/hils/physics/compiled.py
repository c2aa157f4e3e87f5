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
    line_kernel,
    orifice_kernel,
    pwd_kernel,
    pwd_segment_of_pressure,
    volume_kernel,
    volume_pressure,
)
from .kernels_inverter import (
    current_pi_kernel,
    current_pi_segment,
    speed_pi_kernel,
    speed_pi_segment,
)
from .kernels_linkage import linkage_kernel
from .kernels_mech import bearing_kernel, cylinder_mech_kernel, reducer_kernel
from .kernels_motor import motor_kernel
from .kernels_soil import soil_kernel
from .linsolve import solve_sparse_static
from .scatter import gather_local, scatter_local
from .switching import (
    node_pressure_difference,
    node_pressures,
    switch_limiter_segments,
    switch_valve_segments,
)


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
def assemble(groups, q, v, a, u, g, M, C, K, le, pn, ctx):
    """Global ``g, M, C, K`` (zeroed here) from all element groups."""
    g[:] = 0.0
    M[:, :] = 0.0
    C[:, :] = 0.0
    K[:, :] = 0.0
    seg = np.zeros(groups[8].shape[0], dtype=np.int64)
    lseg = np.zeros(groups[20].shape[0] + groups[22].shape[0], dtype=np.int64)
    add_elements(groups, q, v, a, u, g, M, C, K, le, pn, ctx, seg, lseg)


@njit(cache=True)
def add_elements(groups, q, v, a, u, g, M, C, K, le, pn, ctx, seg, lseg):
    """Add every element group into ``g, M, C, K``, in ``Kind`` order.

    One explicit loop per kind (numba cannot cache a function that receives kernels as
    first-class function values). ``pn`` receives every node's pressure at step n, which the
    check and relief valves read (through ``ctx``) to know their segment; ``seg`` receives the
    segment each valve used, ``lseg`` the limiter segments of the inverter controllers.
    """
    qe, ve, ae, ge, Me, Ce, Ke = le
    P, D = groups[0], groups[1]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, True, True, True)
        linkage_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, True, True, True)
    P, D = groups[2], groups[3]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, False, True)
        volume_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        pn[e] = volume_pressure(P[e], qe)
        scatter_local(D, e, le, g, M, C, K, False, False, True)
    P, D = groups[4], groups[5]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, True, True, False)
        line_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, True, True, False)
    P, D = groups[6], groups[7]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, True, False)
        orifice_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, False, True, False)
    P, D = groups[8], groups[9]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, True, False)
        ctx[0] = node_pressure_difference(P[e], pn)
        seg[e] = pwd_segment_of_pressure(P[e], ctx[0])
        pwd_kernel(P[e], qe, ve, ae, ctx, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, False, True, False)
    P, D = groups[10], groups[11]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, True, True)
        cylinder_mech_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, False, True, True)
    P, D = groups[12], groups[13]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, True, True)
        reducer_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, False, True, True)
    P, D = groups[14], groups[15]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, True, False)
        bearing_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, False, True, False)
    P, D = groups[16], groups[17]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, True, True)
        soil_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, False, True, True)
    P, D = groups[18], groups[19]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, True, True, False)
        motor_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, True, True, False)
    P, D = groups[20], groups[21]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, True, True)
        lseg[e] = speed_pi_segment(P[e], qe, ve, u)
        speed_pi_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, False, True, True)
    ns = groups[20].shape[0]
    P, D = groups[22], groups[23]
    for e in range(P.shape[0]):
        gather_local(D, e, q, v, a, le, False, True, True)
        lseg[ns + e] = current_pi_segment(P[e], qe, ve, u)
        current_pi_kernel(P[e], qe, ve, ae, u, ge, Me, Ce, Ke)
        scatter_local(D, e, le, g, M, C, K, False, True, True)


@njit(cache=True)
def newmark_step(
    groups, pat, q, v, a, u_next, f_next, qp, vp, ap, dt, beta, gamma, ws, le, reaction
):
    """One Newmark step in place (equations in ``newmark.py``), walking the sparsity pattern.

    ``pat = (row_ptr, col, free, pres, pos, l_ptr, l_row, u_ptr, u_col)`` from
    ``sparsity.build_pattern``. ``q, v, a`` are overwritten with step n+1; ``reaction`` receives
    the prescribed rows' reactions and ``ws[11]`` the node pressures at n+1. Returns False if a
    pivot vanished or the state is not finite.

    Valve segments: each check/relief valve is linearized on the segment its pressure puts it in
    at step n. If the solution puts it in another segment at n+1 (a valve crossing its cracking
    pressure within the step), its line is switched and the same linear system, with only that
    valve's row changed, is solved again: at most ``MAX_VALVE_PASSES`` extra solves, and only on
    the steps where a valve switches (no re-assembly). Without this, a valve that sits at its
    cracking pressure between two stiff small volumes alternates between its closed and open
    lines every step and passes spurious reverse flow. The current and voltage limiters of the
    inverter controllers (simulation mode) are switched the same way, one segment at a time.
    """
    g, M, C, K, fbar, w, z, y, A, b, scale, pn, ctx, seg, qn, vn, an, lseg = ws
    row_ptr, col = pat[0], pat[1]
    n = q.shape[0]
    g[:] = 0.0
    for i in range(n):
        for p in range(row_ptr[i], row_ptr[i + 1]):
            j = col[p]
            M[i, j] = 0.0
            C[i, j] = 0.0
            K[i, j] = 0.0
        qn[i] = q[i]
        vn[i] = v[i]
        an[i] = a[i]
    add_elements(groups, q, v, a, u_next, g, M, C, K, le, pn, ctx, seg, lseg)
    ok = linear_update(
        pat, g, M, C, K, qn, vn, an, f_next, qp, vp, ap, dt, beta, gamma, ws, q, v, a
    )
    for k in range(MAX_VALVE_PASSES + 1):
        node_pressures(groups, q, pn, le[0])
        if k == MAX_VALVE_PASSES or not ok:
            break
        switched_valves = switch_valve_segments(groups, vn, g, C, ws)
        switched_limiters = switch_limiter_segments(
            groups, qn, vn, an, q, v, u_next, g, C, K, le, lseg, k
        )
        if not (switched_valves or switched_limiters):
            break
        ok = linear_update(
            pat, g, M, C, K, qn, vn, an, f_next, qp, vp, ap, dt, beta, gamma, ws, q, v, a
        )
    pres = pat[3]
    for k in range(pres.shape[0]):
        i = pres[k]
        acc = fbar[i] - f_next[i]
        for p in range(row_ptr[i], row_ptr[i + 1]):
            j = col[p]
            acc += M[i, j] * a[j] + C[i, j] * v[j] + K[i, j] * q[j]
        reaction[k] = acc
    for i in range(n):
        if not (np.isfinite(q[i]) and np.isfinite(v[i])):
            return False
    return ok


MAX_VALVE_PASSES = 4


@njit(cache=True)
def linear_update(pat, g, M, C, K, qn, vn, an, f_next, qp, vp, ap, dt, beta, gamma, ws, q, v, a):
    """Corrective force, predictors, effective system and its solve: state n -> n+1."""
    row_ptr, col, free, pres, pos, l_ptr, l_row, u_ptr, u_col = pat
    fbar, w, z, y, A, b, scale = ws[4], ws[5], ws[6], ws[7], ws[8], ws[9], ws[10]
    n = qn.shape[0]
    nf = free.shape[0]
    for i in range(n):
        z[i] = qn[i] + dt * vn[i] + dt * dt * (0.5 - beta) * an[i]
        w[i] = vn[i] + dt * (1.0 - gamma) * an[i]
        y[i] = 0.0
    for k in range(pres.shape[0]):
        i = pres[k]
        z[i] = qp[k]
        w[i] = vp[k]
        y[i] = ap[k]
    c1 = gamma * dt
    c2 = beta * dt * dt
    # fbar = g - M a - C v - K q at step n
    for i in range(n):
        acc = g[i]
        for p in range(row_ptr[i], row_ptr[i + 1]):
            j = col[p]
            acc -= M[i, j] * an[j] + C[i, j] * vn[j] + K[i, j] * qn[j]
        fbar[i] = acc
    for kk in range(nf):
        A[kk, kk] = 0.0
        for p in range(l_ptr[kk], l_ptr[kk + 1]):
            A[l_row[p], kk] = 0.0
        for p in range(u_ptr[kk], u_ptr[kk + 1]):
            A[kk, u_col[p]] = 0.0
    for ii in range(nf):
        i = free[ii]
        acc = f_next[i] - fbar[i]
        for p in range(row_ptr[i], row_ptr[i + 1]):
            j = col[p]
            acc -= C[i, j] * w[j] + K[i, j] * z[j] + M[i, j] * y[j]
            jj = pos[j]
            if jj >= 0:
                A[ii, jj] = M[i, j] + c1 * C[i, j] + c2 * K[i, j]
        b[ii] = acc
    ok = solve_sparse_static(A, b, scale, nf, row_ptr, col, free, pos, l_ptr, l_row, u_ptr, u_col)
    for i in range(n):
        a[i] = y[i]
        q[i] = z[i]
        v[i] = w[i]
    for ii in range(nf):
        i = free[ii]
        a[i] = b[ii]
        q[i] = z[i] + c2 * b[ii]
        v[i] = w[i] + c1 * b[ii]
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
            np.zeros(n, dtype=np.int64),  # segment of each valve
            np.zeros(n),  # q, v, a at step n
            np.zeros(n),
            np.zeros(n),
            np.zeros(n, dtype=np.int64),  # limiter segments of the inverter controllers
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
