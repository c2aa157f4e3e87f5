"""Compiled (numba) kernels of the Radau reference (``reference_ode.py``).

The state ``y = [q_free, v_massive]`` of the first-order form is mapped to the full global state
by ``full_state``: the prescribed motion at t (``set_prescribed``), the massless flows by a
scalar Newton iteration per branch (``solve_massless``) and the massive accelerations from
``M_mm a_m = -r_m``. ``rhs`` and ``jac`` give ``dy/dt`` and its analytic Jacobian;
``reactions`` the prescribed rows of g at the solved state. ``rhs``, ``jac`` and
``full_state`` take ``(t, y, pb)`` with the ``ReferenceProblem`` ``pb`` built by
``ReferenceODE``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..simulation import _interp_row
from ..solver.compiled import assemble
from ..solver.compiled_data import Groups, Local, Workspace
from ..solver.linsolve import solve_scaled

NEWTON_ABS_TOL = 1e-14  # [m^3/s] flow increment of the massless-branch Newton iteration
NEWTON_ABS_TOL_MOTOR = 1e-10  # [A], [rad/s]: motor currents and controller rates
NEWTON_REL_TOL = 1e-12  # relative to the flow
NEWTON_MAX_IT = 60


class ReferenceProblem(NamedTuple):
    """Everything the reference's kernels read or fill besides ``(t, y)``."""

    groups: Groups  # the machine's packed elements
    q: np.ndarray  # global state, filled from y (scratch)
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray  # inputs at t (scratch)
    row: np.ndarray  # the cycle's row at t (scratch)
    ws: Workspace  # assembly workspace
    le: Local  # element scratch
    free: np.ndarray  # free DOFs (their q are in y)
    heavy: np.ndarray  # free DOFs with mass (their v are in y)
    light: np.ndarray  # massless free DOFs (flows solved by Newton), triangular order
    cyc_t: np.ndarray  # cycle time axis [s]
    cyc_u: np.ndarray  # cycle inputs and, in column motor_col, the motor speed target
    motor_col: int
    motor_cum: np.ndarray  # cumulative integral of the motor speed target [rad]
    motor_i: int  # theta_m's DOF when prescribed (HILS plant), else -1
    theta_ref: float  # motor angle at the cycle's angle 0 [rad]
    pump_i: np.ndarray  # pump displacement DOFs
    pump_q0: np.ndarray  # their values at t0 [m^3]
    pump_flow: np.ndarray  # [m^3/s]
    t0: float  # start time [s]
    Mmm: np.ndarray  # mass block of the heavy DOFs (scratch)
    bm: np.ndarray  # its right-hand side (scratch)
    scale: np.ndarray  # its row scaling (scratch)
    stats: np.ndarray  # state evaluations, Newton iterations, max, failures, Jacobians
    ltol: np.ndarray  # Newton tolerance of each light DOF
    lrow2: np.ndarray  # second row summed into a light DOF's row (-1: none)
    ltied: np.ndarray  # DOF whose rate moves with a light flow (-1: none)
    hadd: np.ndarray  # light DOF added to a heavy DOF's rate (-1: none)


@njit(cache=True)
def cumulative_integral(ts, s):
    """Exact integral of the piecewise-linear ``s(t)`` at every sample time (from ts[0])."""
    out = np.zeros(ts.shape[0])
    for k in range(1, ts.shape[0]):
        out[k] = out[k - 1] + 0.5 * (ts[k] - ts[k - 1]) * (s[k] + s[k - 1])
    return out


@njit(cache=True)
def speed_and_angle(ts, s, cum, t):
    """Motor speed at t (linear interpolation, ends held) and its integral from ts[0]."""
    n = ts.shape[0]
    if t <= ts[0]:
        return s[0], (t - ts[0]) * s[0]
    if t >= ts[n - 1]:
        return s[n - 1], cum[n - 1] + (t - ts[n - 1]) * s[n - 1]
    k = np.searchsorted(ts, t) - 1
    if k < 0:
        k = 0
    w = (t - ts[k]) / (ts[k + 1] - ts[k])
    sp = (1.0 - w) * s[k] + w * s[k + 1]
    return sp, cum[k] + 0.5 * (t - ts[k]) * (s[k] + sp)


@njit(cache=True)
def speed_slope(ts, s, t):
    """d speed / dt at t (right-sided at the samples; 0 outside the cycle)."""
    n = ts.shape[0]
    if t < ts[0] or t >= ts[n - 1]:
        return 0.0
    k = np.searchsorted(ts, t, side="right") - 1
    if k > n - 2:
        k = n - 2
    return (s[k + 1] - s[k]) / (ts[k + 1] - ts[k])


@njit(cache=True)
def set_prescribed(t, pb):
    """Inputs u(t) and the prescribed motion at t (pumps linear; motor angle = integral of the
    cycle's speed if ``motor_i >= 0``, i.e. HILS plant; in simulation mode it is free)."""
    q, v, u, row, cyc_t, cyc_u = pb.q, pb.v, pb.u, pb.row, pb.cyc_t, pb.cyc_u
    motor_col, motor_cum, motor_i, theta_ref = pb.motor_col, pb.motor_cum, pb.motor_i, pb.theta_ref
    pump_i, pump_q0, pump_flow, t0 = pb.pump_i, pb.pump_q0, pb.pump_flow, pb.t0
    _interp_row(cyc_t, cyc_u, t, row)
    for j in range(u.shape[0]):
        u[j] = row[j]
    for m in range(pump_i.shape[0]):
        i = pump_i[m]
        q[i] = pump_q0[m] + pump_flow[m] * (t - t0)
        v[i] = pump_flow[m]
    if motor_i >= 0:  # HILS plant: the motor shaft follows the cycle's speed
        sp, ang = speed_and_angle(cyc_t, cyc_u[:, motor_col], motor_cum, t)
        q[motor_i] = theta_ref + ang
        v[motor_i] = sp


@njit(cache=True)
def solve_massless(groups, q, v, a, u, ws, le, light, stats, ltol, lrow2, ltied):
    """Newton on every massless row ``r_l(q, v_l) = 0``, one ordered sweep per assembly; warm
    start in v.

    Light DOF ``l`` solves row ``l`` (plus row ``lrow2[l]`` if >= 0: the algebraic sum of the
    q-axis circuit rows, in which the inductance cancels) for its flow ``v_l``; a DOF
    ``ltied[l] >= 0`` moves with it (``v_q = i_oq + v_cq`` at fixed ``i_oq``). The rows may
    depend on the flows of earlier light DOFs (``light`` is in triangular order: the current
    PI's row reads ``i_q``): their residual is corrected by the earlier increments within the
    sweep, so each sweep is a full Newton step. The limiters' and valves' segments are re-chosen
    by every assembly, so they are consistent with the converged flows. Converged when every
    increment is below ``ltol[l]`` or ``NEWTON_REL_TOL`` of its flow.

    Leaves ``g, M, C, K`` assembled at the final flows (the last increment is below tolerance).
    Returns the number of iterations, or -1 if it did not converge.
    """
    g, M, C, K = ws.g, ws.M, ws.C, ws.K
    pn, ctx = ws.pn, ws.ctx
    nl = light.shape[0]
    coupled = False
    for k in range(nl):
        if ltied[k] >= 0:
            coupled = True
    dvs = np.zeros(nl)
    for it in range(NEWTON_MAX_IT):
        assemble(groups, q, v, a, u, g, M, C, K, le, pn, ctx)
        done = True
        for k in range(nl):
            i = light[k]
            i2 = lrow2[k]
            it2 = ltied[k]
            r = g[i]
            c = C[i, i]
            if it2 >= 0:
                c += C[i, it2]
            if i2 >= 0:
                r += g[i2]
                c += C[i2, i]
                if it2 >= 0:
                    c += C[i2, it2]
            if coupled:  # (simulation mode) rows after the flows they read: residual moved
                for l2 in range(k):
                    if dvs[l2] != 0.0:
                        j, j2 = light[l2], ltied[l2]
                        cc = C[i, j] + (C[i, j2] if j2 >= 0 else 0.0)
                        if i2 >= 0:
                            cc += C[i2, j] + (C[i2, j2] if j2 >= 0 else 0.0)
                        r += cc * dvs[l2]
            dv = -r / c
            dvs[k] = dv
            v[i] += dv
            if it2 >= 0:
                v[it2] += dv
            if abs(dv) > ltol[k] and abs(dv) > NEWTON_REL_TOL * abs(v[i]):
                done = False
        if done:
            stats[1] += it + 1
            if it + 1 > stats[2]:
                stats[2] = it + 1
            return it + 1
    return -1


@njit(cache=True)
def full_state(t, y, pb):
    """Full state at (t, y): prescribed motion, massless flows, massive accelerations in ``a``.

    The y slot of a heavy DOF with ``hadd[k] >= 0`` is the differential part of its rate (the
    q-axis circuit's ``i_oq``; ``v_q = i_oq + v[hadd[k]]``) and its ``a`` is ``di_oq/dt``
    (the light ``a`` are zero, so the row's ``-L_q a_cq`` vanishes). Returns False if the
    Newton iteration or the mass solve failed.
    """
    groups, q, v, a, u, ws = pb.groups, pb.q, pb.v, pb.a, pb.u, pb.ws
    le, free, heavy, light, Mmm, bm = pb.le, pb.free, pb.heavy, pb.light, pb.Mmm, pb.bm
    scale, stats, ltol, lrow2, ltied, hadd = (
        pb.scale,
        pb.stats,
        pb.ltol,
        pb.lrow2,
        pb.ltied,
        pb.hadd,
    )
    nf = free.shape[0]
    nh = heavy.shape[0]
    set_prescribed(t, pb)
    for k in range(nf):
        q[free[k]] = y[k]
    for k in range(nh):
        v[heavy[k]] = y[nf + k]
        if hadd[k] >= 0:  # v_q = i_oq + i_cq (i_cq warm from the last call)
            v[heavy[k]] += v[hadd[k]]
    for i in range(a.shape[0]):
        a[i] = 0.0
    stats[0] += 1
    if solve_massless(groups, q, v, a, u, ws, le, light, stats, ltol, lrow2, ltied) < 0:
        stats[3] += 1
        return False
    g, M = ws.g, ws.M
    for ii in range(nh):
        i = heavy[ii]
        bm[ii] = -g[i]
        for jj in range(nh):
            Mmm[ii, jj] = M[i, heavy[jj]]
    ok = solve_scaled(Mmm, bm, scale)
    for ii in range(nh):
        a[heavy[ii]] = bm[ii]
    return ok


@njit(cache=True)
def rhs(t, y, pb):
    """``dy/dt = [v_free, a_massive]`` at (t, y)."""
    v, a, free, heavy = pb.v, pb.a, pb.free, pb.heavy
    nf = free.shape[0]
    nh = heavy.shape[0]
    ok = full_state(t, y, pb)
    dy = np.empty(nf + nh)
    if not ok:
        dy[:] = np.nan
        return dy
    for k in range(nf):
        dy[k] = v[free[k]]
    for k in range(nh):
        dy[nf + k] = a[heavy[k]]
    return dy


@njit(cache=True)
def jac(t, y, pb):
    """Analytic ``d(dy/dt)/dy`` from the assembled C and K (re-assembled with the solved a, so
    the linkage's dM/dq a term is in K). The massless flows' sensitivities solve the light
    block (diagonal in HILS-plant mode; triangular with the motor's circuit and controllers)."""
    groups, q, v, a, u = pb.groups, pb.q, pb.v, pb.a, pb.u
    ws, le, free, heavy, light = pb.ws, pb.le, pb.free, pb.heavy, pb.light
    Mmm, stats, lrow2, ltied, hadd = pb.Mmm, pb.stats, pb.lrow2, pb.ltied, pb.hadd
    nf = free.shape[0]
    nh = heavy.shape[0]
    nl = light.shape[0]
    n = nf + nh
    J = np.zeros((n, n))
    ok = full_state(t, y, pb)
    if not ok:
        J[:, :] = np.nan
        return J
    g, M, C, K = ws.g, ws.M, ws.C, ws.K
    assemble(groups, q, v, a, u, g, M, C, K, le, ws.pn, ws.ctx)
    stats[4] += 1
    pos = np.full(q.shape[0], -1, dtype=np.int64)
    for k in range(nf):
        pos[free[k]] = k
    lpos = np.full(q.shape[0], -1, dtype=np.int64)
    for ll in range(nl):
        lpos[light[ll]] = ll
    # massless flows: A dv_l/dy = -B, A = dR_l/dv_l and B = dR_l/dy at fixed v_l (R_l: the
    # light rows, the circuit's pair summed; a tied DOF's rate moves with its light flow)
    A = np.zeros((nl, nl))
    B = np.zeros((nl, n))
    for ll in range(nl):
        for rr in range(2):
            i = light[ll] if rr == 0 else lrow2[ll]
            if i < 0:
                continue
            for k in range(nf):
                B[ll, k] += K[i, free[k]]
            for h in range(nh):
                B[ll, nf + h] += C[i, heavy[h]]
            for l2 in range(nl):
                A[ll, l2] += C[i, light[l2]]
                if ltied[l2] >= 0:
                    A[ll, l2] += C[i, ltied[l2]]
    D = np.linalg.solve(A, -B) if nl > 0 else np.zeros((0, n))
    # V = d v_free / dy: unit for the heavy slots (plus the light flow added to it), D for light
    V = np.zeros((nf, n))
    for ll in range(nl):
        for k in range(n):
            V[pos[light[ll]], k] = D[ll, k]
    for h in range(nh):
        r = pos[heavy[h]]
        V[r, nf + h] = 1.0
        if hadd[h] >= 0:
            for k in range(n):
                V[r, k] += D[lpos[hadd[h]], k]
    for r in range(nf):
        for k in range(n):
            J[r, k] = V[r, k]
    # massive accelerations: M_mm da = -(dr_m/dy), dr_m/dy = K_mf [I 0] + C_mf V
    R = np.zeros((nh, n))
    for hh in range(nh):
        i = heavy[hh]
        for k in range(nf):
            R[hh, k] = -K[i, free[k]]
        for j in range(nf):
            cj = C[i, free[j]]
            if cj != 0.0:
                for k in range(n):
                    R[hh, k] -= cj * V[j, k]
        for jj in range(nh):
            Mmm[hh, jj] = M[i, heavy[jj]]
    X = np.linalg.solve(Mmm, R)
    for hh in range(nh):
        for k in range(n):
            J[nf + hh, k] = X[hh, k]
    return J


@njit(cache=True)
def reactions(t, groups, q, v, a, u, ws, le, pres, cyc_t, cyc_u, motor_col, motor_i, reaction):
    """Prescribed rows of g at the solved state (free rows are satisfied): the reactions."""
    if motor_i >= 0:
        a[motor_i] = speed_slope(cyc_t, cyc_u[:, motor_col], t)
    g, M, C, K = ws.g, ws.M, ws.C, ws.K
    assemble(groups, q, v, a, u, g, M, C, K, le, ws.pn, ws.ctx)
    for k in range(pres.shape[0]):
        reaction[k] = g[pres[k]]
