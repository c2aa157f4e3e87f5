"""Compiled (numba) kernels of the Radau reference (``reference_ode.py``).

The state ``y = [q_free, v_massive]`` of the first-order form is mapped to the full global state
by ``full_state``: the prescribed motion at t (``set_prescribed``), the massless flows by a
scalar Newton iteration per branch (``solve_massless``) and the massive accelerations from
``M_mm a_m = -r_m``. ``rhs`` and ``jac`` give ``dy/dt`` and its analytic Jacobian;
``reactions`` the prescribed rows of g at the solved state. All kernels share one argument
list after ``(t, y)``, built by ``ReferenceODE._args``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .compiled import assemble
from .linsolve import solve_scaled
from .simulation import _interp_row

NEWTON_ABS_TOL = 1e-14  # [m^3/s] flow increment of the massless-branch Newton iteration
NEWTON_REL_TOL = 1e-12  # relative to the flow
NEWTON_MAX_IT = 60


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
def set_prescribed(
    t,
    q,
    v,
    u,
    row,
    cyc_t,
    cyc_u,
    motor_col,
    motor_cum,
    motor_i,
    theta_ref,
    pump_i,
    pump_q0,
    pump_flow,
    t0,
):
    """Inputs u(t) and the prescribed motion at t (pumps linear, motor angle = integral)."""
    _interp_row(cyc_t, cyc_u, t, row)
    for j in range(u.shape[0]):
        u[j] = row[j]
    for m in range(pump_i.shape[0]):
        i = pump_i[m]
        q[i] = pump_q0[m] + pump_flow[m] * (t - t0)
        v[i] = pump_flow[m]
    sp, ang = speed_and_angle(cyc_t, cyc_u[:, motor_col], motor_cum, t)
    q[motor_i] = theta_ref + ang
    v[motor_i] = sp


@njit(cache=True)
def solve_massless(groups, q, v, a, u, ws, le, light, stats):
    """Newton on every massless branch row ``r_l(q, v_l) = 0`` (diagonal C); warm start in v.

    Leaves ``g, M, C, K`` assembled at the final flows (the last increment is below tolerance).
    Returns the number of iterations, or -1 if it did not converge.
    """
    g, M, C, K = ws[0], ws[1], ws[2], ws[3]
    pn, ctx = ws[11], ws[12]
    for it in range(NEWTON_MAX_IT):
        assemble(groups, q, v, a, u, g, M, C, K, le, pn, ctx)
        done = True
        for k in range(light.shape[0]):
            i = light[k]
            dv = -g[i] / C[i, i]
            v[i] += dv
            if abs(dv) > NEWTON_ABS_TOL and abs(dv) > NEWTON_REL_TOL * abs(v[i]):
                done = False
        if done:
            stats[1] += it + 1
            if it + 1 > stats[2]:
                stats[2] = it + 1
            return it + 1
    return -1


@njit(cache=True)
def full_state(
    t,
    y,
    groups,
    q,
    v,
    a,
    u,
    row,
    ws,
    le,
    free,
    heavy,
    light,
    cyc_t,
    cyc_u,
    motor_col,
    motor_cum,
    motor_i,
    theta_ref,
    pump_i,
    pump_q0,
    pump_flow,
    t0,
    Mmm,
    bm,
    scale,
    stats,
):
    """Full state at (t, y): prescribed motion, massless flows, massive accelerations in ``a``.

    Returns False if the Newton iteration or the mass solve failed.
    """
    nf = free.shape[0]
    nh = heavy.shape[0]
    set_prescribed(
        t,
        q,
        v,
        u,
        row,
        cyc_t,
        cyc_u,
        motor_col,
        motor_cum,
        motor_i,
        theta_ref,
        pump_i,
        pump_q0,
        pump_flow,
        t0,
    )
    for k in range(nf):
        q[free[k]] = y[k]
    for k in range(nh):
        v[heavy[k]] = y[nf + k]
    for i in range(a.shape[0]):
        a[i] = 0.0
    stats[0] += 1
    if solve_massless(groups, q, v, a, u, ws, le, light, stats) < 0:
        stats[3] += 1
        return False
    g, M = ws[0], ws[1]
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
def rhs(
    t,
    y,
    groups,
    q,
    v,
    a,
    u,
    row,
    ws,
    le,
    free,
    heavy,
    light,
    cyc_t,
    cyc_u,
    motor_col,
    motor_cum,
    motor_i,
    theta_ref,
    pump_i,
    pump_q0,
    pump_flow,
    t0,
    Mmm,
    bm,
    scale,
    stats,
):
    """``dy/dt = [v_free, a_massive]`` at (t, y)."""
    nf = free.shape[0]
    nh = heavy.shape[0]
    ok = full_state(
        t,
        y,
        groups,
        q,
        v,
        a,
        u,
        row,
        ws,
        le,
        free,
        heavy,
        light,
        cyc_t,
        cyc_u,
        motor_col,
        motor_cum,
        motor_i,
        theta_ref,
        pump_i,
        pump_q0,
        pump_flow,
        t0,
        Mmm,
        bm,
        scale,
        stats,
    )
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
def jac(
    t,
    y,
    groups,
    q,
    v,
    a,
    u,
    row,
    ws,
    le,
    free,
    heavy,
    light,
    cyc_t,
    cyc_u,
    motor_col,
    motor_cum,
    motor_i,
    theta_ref,
    pump_i,
    pump_q0,
    pump_flow,
    t0,
    Mmm,
    bm,
    scale,
    stats,
):
    """Analytic ``d(dy/dt)/dy`` from the assembled C and K (re-assembled with the solved a, so
    the linkage's dM/dq a term is in K)."""
    nf = free.shape[0]
    nh = heavy.shape[0]
    nl = light.shape[0]
    n = nf + nh
    J = np.zeros((n, n))
    ok = full_state(
        t,
        y,
        groups,
        q,
        v,
        a,
        u,
        row,
        ws,
        le,
        free,
        heavy,
        light,
        cyc_t,
        cyc_u,
        motor_col,
        motor_cum,
        motor_i,
        theta_ref,
        pump_i,
        pump_q0,
        pump_flow,
        t0,
        Mmm,
        bm,
        scale,
        stats,
    )
    if not ok:
        J[:, :] = np.nan
        return J
    g, M, C, K = ws[0], ws[1], ws[2], ws[3]
    assemble(groups, q, v, a, u, g, M, C, K, le, ws[11], ws[12])
    stats[4] += 1
    pos = np.full(q.shape[0], -1, dtype=np.int64)
    for k in range(nf):
        pos[free[k]] = k
    # massless flows: dv_l/dy = -(dr_l/dy) / C_ll  (dr_l/dq = K, dr_l/dv_heavy = C)
    D = np.zeros((nl, n))
    for ll in range(nl):
        i = light[ll]
        c = C[i, i]
        for k in range(nf):
            D[ll, k] = -K[i, free[k]] / c
        for h in range(nh):
            D[ll, nf + h] = -C[i, heavy[h]] / c
        for k in range(n):
            J[pos[i], k] = D[ll, k]
    for h in range(nh):
        J[pos[heavy[h]], nf + h] = 1.0
    # massive accelerations: M_mm da = -(dr_m/dy) with dr_m/dq = K + C_ml dv_l/dq
    R = np.zeros((nh, n))
    for hh in range(nh):
        i = heavy[hh]
        for k in range(nf):
            R[hh, k] = -K[i, free[k]]
        for h in range(nh):
            R[hh, nf + h] = -C[i, heavy[h]]
        for ll in range(nl):
            cl = C[i, light[ll]]
            if cl != 0.0:
                for k in range(n):
                    R[hh, k] -= cl * D[ll, k]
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
    a[motor_i] = speed_slope(cyc_t, cyc_u[:, motor_col], t)
    g, M, C, K = ws[0], ws[1], ws[2], ws[3]
    assemble(groups, q, v, a, u, g, M, C, K, le, ws[11], ws[12])
    for k in range(pres.shape[0]):
        reaction[k] = g[pres[k]]
