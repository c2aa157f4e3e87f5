"""Compiled stepping of a Simulation: prescribed motion, Newmark step, signals, offline loop.

Everything here is a numba function of arrays (the Simulation owns them); the Newmark step itself
is ``compiled.newmark_step``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .compiled import newmark_step
from .signals import all_finite, evaluate_motor_signals, evaluate_signals


@njit(cache=True)
def advance(
    groups,
    pat,
    q,
    v,
    a,
    u,
    motor_speed,
    motor_k,
    pump_k,
    pump_flow,
    qp,
    vp,
    ap,
    dt,
    beta,
    gamma,
    ws,
    le,
    reaction,
    f,
):
    """Set the prescribed motion of step n+1 and take one Newmark step."""
    pres = pat[3]
    for k in range(pres.shape[0]):
        i = pres[k]
        qp[k] = q[i]
        vp[k] = v[i]
        ap[k] = 0.0
    for m in range(pump_k.shape[0]):
        k = pump_k[m]
        i = pres[k]
        qp[k] = q[i] + dt * pump_flow[m]
        vp[k] = pump_flow[m]
    if motor_k >= 0:
        i = pres[motor_k]
        qp[motor_k] = q[i] + 0.5 * dt * (v[i] + motor_speed)
        vp[motor_k] = motor_speed
        ap[motor_k] = (motor_speed - v[i]) / dt
    return newmark_step(groups, pat, q, v, a, u, f, qp, vp, ap, dt, beta, gamma, ws, le, reaction)


@njit(cache=True)
def advance_and_signals(
    groups,
    pat,
    q,
    v,
    a,
    u,
    motor_speed,
    motor_k,
    pump_k,
    pump_flow,
    qp,
    vp,
    ap,
    dt,
    beta,
    gamma,
    ws,
    le,
    reaction,
    f,
    t_next,
    sig,
    kind,
    ii,
    jj,
    aa,
    bb,
    cc,
):
    """One live step and its signals in a single compiled call (the HILS hot path)."""
    ok = advance(
        groups,
        pat,
        q,
        v,
        a,
        u,
        motor_speed,
        motor_k,
        pump_k,
        pump_flow,
        qp,
        vp,
        ap,
        dt,
        beta,
        gamma,
        ws,
        le,
        reaction,
        f,
    )
    evaluate_signals(t_next, q, v, reaction, u, ws[11], kind, ii, jj, aa, bb, cc, sig)
    evaluate_motor_signals(groups, q, v, u, kind, ii, sig, le, ws[11])
    return ok and all_finite(sig)


@njit(cache=True)
def interp_row(ts, vals, t, out):
    n = ts.shape[0]
    if t <= ts[0]:
        out[:] = vals[0]
        return
    if t >= ts[n - 1]:
        out[:] = vals[n - 1]
        return
    k = np.searchsorted(ts, t) - 1
    w = (t - ts[k]) / (ts[k + 1] - ts[k])
    for j in range(out.shape[0]):
        out[j] = (1.0 - w) * vals[k, j] + w * vals[k + 1, j]


@njit(cache=True)
def run_loop(
    groups,
    pat,
    q,
    v,
    a,
    t0,
    n_steps,
    cyc_t,
    cyc_u,
    cyc_motor,
    motor_k,
    pump_k,
    pump_flow,
    qp,
    vp,
    ap,
    dt,
    beta,
    gamma,
    ws,
    le,
    reaction,
    f,
    u,
    sig,
    kind,
    ii,
    jj,
    aa,
    bb,
    cc,
    trace,
):
    """Offline loop: inputs interpolated from the cycle, signals written row by row."""
    row = np.zeros(cyc_u.shape[1])
    for n in range(n_steps):
        t = t0 + (n + 1) * dt
        interp_row(cyc_t, cyc_u, t, row)
        for j in range(u.shape[0]):
            u[j] = row[j]
        speed = row[cyc_motor]
        ok = advance(
            groups,
            pat,
            q,
            v,
            a,
            u,
            speed,
            motor_k,
            pump_k,
            pump_flow,
            qp,
            vp,
            ap,
            dt,
            beta,
            gamma,
            ws,
            le,
            reaction,
            f,
        )
        if not ok:
            return n
        evaluate_signals(t, q, v, reaction, u, ws[11], kind, ii, jj, aa, bb, cc, sig)
        evaluate_motor_signals(groups, q, v, u, kind, ii, sig, le, ws[11])
        if not all_finite(sig):
            return n
        trace[n, :] = sig
    return n_steps
