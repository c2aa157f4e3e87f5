"""Compiled stepping of a Simulation: prescribed motion, Newmark step, signals, offline loop.

Everything here is a numba function of arrays (the Simulation owns them); the Newmark step itself
is ``compiled.newmark_step``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..signals import all_finite, evaluate_motor_signals, evaluate_signals
from .compiled import newmark_step


@njit(cache=True)
def advance(groups, pat, st, u, motor_speed, drive, pr, it, ws, le, f):
    """Set the prescribed motion of step n+1 (``pr``) and take one Newmark step.

    The prescribed DOFs hold their state, the pumps' displacements advance at their flows
    (``drive``) and the motor angle follows ``motor_speed`` [rad/s] (trapezoidal) when it is
    prescribed (HILS-plant mode).
    """
    q, v = st.q, st.v
    qp, vp, ap = pr.q, pr.v, pr.a
    pres = pat.pres
    dt = it.dt
    for k in range(pres.shape[0]):
        i = pres[k]
        qp[k] = q[i]
        vp[k] = v[i]
        ap[k] = 0.0
    pump_k, pump_flow, motor_k = drive.pump_k, drive.pump_flow, drive.motor_k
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
    return newmark_step(groups, pat, st, u, f, pr, it, ws, le)


@njit(cache=True)
def advance_and_signals(groups, pat, st, u, motor_speed, drive, pr, it, ws, le, f, t_next, sig,
                        spec):  # fmt: skip
    """One live step and its signals in a single compiled call (the HILS hot path)."""
    ok = advance(groups, pat, st, u, motor_speed, drive, pr, it, ws, le, f)
    evaluate_signals(t_next, st.q, st.v, pr.reaction, u, ws.pn, spec, sig)
    evaluate_motor_signals(groups, st.q, st.v, u, spec, sig, le, ws.pn)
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
def run_loop(groups, pat, st, t0, n_steps, cyc_t, cyc_u, cyc_motor, drive, pr, it, ws, le, f, u,
             sig, spec, trace):  # fmt: skip
    """Offline loop: inputs interpolated from the cycle (column ``cyc_motor`` of ``cyc_u`` is
    the motor speed), signals written row by row into ``trace``; returns the steps done."""
    row = np.zeros(cyc_u.shape[1])
    for n in range(n_steps):
        t = t0 + (n + 1) * it.dt
        interp_row(cyc_t, cyc_u, t, row)
        for j in range(u.shape[0]):
            u[j] = row[j]
        ok = advance(groups, pat, st, u, row[cyc_motor], drive, pr, it, ws, le, f)
        if not ok:
            return n
        evaluate_signals(t, st.q, st.v, pr.reaction, u, ws.pn, spec, sig)
        evaluate_motor_signals(groups, st.q, st.v, u, spec, sig, le, ws.pn)
        if not all_finite(sig):
            return n
        trace[n, :] = sig
    return n_steps
