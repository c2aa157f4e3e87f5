"""An independent reference solution of the whole machine: scipy ``solve_ivp`` (Radau).

The Newmark step (``newmark.py``, ``compiled.py``) linearizes the element forces once per step.
The reference here integrates the *same* element forces (``compiled.assemble``) as a first-order
ODE with an adaptive, stiffly accurate implicit Runge-Kutta method (Radau IIA, order 5) at a tight
tolerance, so the Newmark solution can be checked for convergence against it (DESIGN.md 2.1).

First-order form. The global equation ``g(q, qd, qdd) = M(q) qdd + r(q, qd) = 0`` has three kinds
of DOF:

* prescribed: pump branches ``q = q0 + Q t``, the motor angle ``theta_m`` (speed = the cycle's
  ``motor_speed_target_rad_per_s`` at t, angle its exact integral);
* free with mass (``M`` row nonzero): the linkage strokes and swing angle, the hydraulic lines
  with fluid inertance. Their state is ``(q, v)``; ``a = M_mm^{-1} (-r_m)``;
* free and massless: orifices, spool lands, checks, reliefs. Their row ``r_i(q, v) = 0`` is
  algebraic in their own flow ``v_i`` only (monotone in ``v_i``; check and relief valves pick
  their linear segment from the node pressures at ``q``). Their state is ``q`` alone; ``v_i`` is
  solved by a scalar Newton iteration per branch on the diagonal of ``C = dg/dv``.

State ``y = [q_free, v_massive]``, ``dy/dt = [v_free, a_massive]``. Inputs ``u(t)`` (pilot
pressures) are interpolated from the cycle continuously; the Newmark step evaluates the elements
at state n with the inputs of step n+1, which agrees as dt -> 0.

The right-hand side and its Jacobian run compiled (numba); the Python overhead per call is the
dispatch only. ``solve_reference`` returns the same signal names as ``Simulation`` (via the
Simulation's signal table and ``evaluate_signals``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from .compiled import Workspace, assemble
from .cycle import Cycle
from .linsolve import solve_scaled
from .machine import Machine
from .newmark import NewmarkSettings
from .simulation import Simulation, _interp_row

NEWTON_ABS_TOL = 1e-14  # [m^3/s] flow increment of the massless-branch Newton iteration
NEWTON_REL_TOL = 1e-12  # relative to the flow
NEWTON_MAX_IT = 60


class ReferenceFailed(RuntimeError):
    """The reference integration or its massless-branch Newton iteration failed."""


# ---------------------------------------------------------------- compiled pieces
@njit(cache=True)
def _cumulative_integral(ts, s):
    """Exact integral of the piecewise-linear ``s(t)`` at every sample time (from ts[0])."""
    out = np.zeros(ts.shape[0])
    for k in range(1, ts.shape[0]):
        out[k] = out[k - 1] + 0.5 * (ts[k] - ts[k - 1]) * (s[k] + s[k - 1])
    return out


@njit(cache=True)
def _speed_and_angle(ts, s, cum, t):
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
def _speed_slope(ts, s, t):
    """d speed / dt at t (right-sided at the samples; 0 outside the cycle)."""
    n = ts.shape[0]
    if t < ts[0] or t >= ts[n - 1]:
        return 0.0
    k = np.searchsorted(ts, t, side="right") - 1
    if k > n - 2:
        k = n - 2
    return (s[k + 1] - s[k]) / (ts[k + 1] - ts[k])


@njit(cache=True)
def _set_prescribed(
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
    sp, ang = _speed_and_angle(cyc_t, cyc_u[:, motor_col], motor_cum, t)
    q[motor_i] = theta_ref + ang
    v[motor_i] = sp


@njit(cache=True)
def _solve_massless(groups, q, v, a, u, ws, le, light, stats):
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
def _state(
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
    _set_prescribed(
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
    if _solve_massless(groups, q, v, a, u, ws, le, light, stats) < 0:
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
def _rhs(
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
    ok = _state(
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
def _jac(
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
    ok = _state(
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
def _reaction(t, groups, q, v, a, u, ws, le, pres, cyc_t, cyc_u, motor_col, motor_i, reaction):
    """Prescribed rows of g at the solved state (free rows are satisfied): the reactions."""
    a[motor_i] = _speed_slope(cyc_t, cyc_u[:, motor_col], t)
    g, M, C, K = ws[0], ws[1], ws[2], ws[3]
    assemble(groups, q, v, a, u, g, M, C, K, le, ws[11], ws[12])
    for k in range(pres.shape[0]):
        reaction[k] = g[pres[k]]


# ---------------------------------------------------------------- the problem
@dataclass
class ReferenceStats:
    """Cost of a reference solve."""

    wall_s: float = 0.0
    n_rhs: int = 0  # right-hand-side evaluations (scipy's nfev)
    n_jac: int = 0  # Jacobian evaluations
    n_lu: int = 0  # LU decompositions
    n_steps: int = 0  # accepted steps
    newton_iterations: int = 0  # massless-branch Newton iterations, all calls
    newton_max: int = 0  # most iterations in one call
    newton_failures: int = 0
    message: str = ""
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def newton_mean(self) -> float:
        return self.newton_iterations / max(self.n_state_evals, 1)

    n_state_evals: int = 0


class ReferenceODE:
    """The machine's equation in first-order form over ``y = [q_free, v_massive]``.

    Args:
        machine: the loaded machine.
        cycle: the duty cycle (inputs and motor speed).
        t0: start time [s] of the state ``q0, v0``.
        q0, v0: global state at ``t0``; default: a ``Simulation`` after reset at ``t0 = 0``
            (its pre-roll run at ``init_dt``). Massless flows are re-solved at ``t0``.
        init_dt: Newmark step of that Simulation's pre-roll [s].
    """

    def __init__(
        self,
        machine: Machine,
        cycle: Cycle,
        t0: float = 0.0,
        q0: np.ndarray | None = None,
        v0: np.ndarray | None = None,
        init_dt: float = 1e-3,
    ) -> None:
        sim = Simulation(machine, NewmarkSettings(init_dt), cycle=cycle)
        self.sim = sim
        self.model = model = machine.model
        self.groups = sim.groups
        self.table = sim.signals
        self.names = sim.signals.names
        n = model.n
        self.t0 = float(t0)
        self.q = np.array(sim.q if q0 is None else q0, dtype=np.float64)
        self.v = np.array(sim.v if v0 is None else v0, dtype=np.float64)
        self.a = np.zeros(n)
        self.work = Workspace(n)
        self.u = np.zeros(len(model.input_names))
        cyc_t, cyc_u, motor_col = sim._cycle_arrays()
        self.cyc_t, self.cyc_u, self.motor_col = cyc_t, cyc_u, motor_col
        self.row = np.zeros(cyc_u.shape[1])
        self.motor_cum = _cumulative_integral(cyc_t, np.ascontiguousarray(cyc_u[:, motor_col]))
        self.free, self.pres = model.free_and_prescribed()
        self.motor_i = model.index("theta_m")
        _, ang0 = _speed_and_angle(
            cyc_t, np.ascontiguousarray(cyc_u[:, motor_col]), self.motor_cum, self.t0
        )
        self.theta_ref = float(self.q[self.motor_i] - ang0)
        self.pump_i = np.array(
            [model.index(d) for d in machine.pump_flows_m3_per_s], dtype=np.int64
        )
        self.pump_flow = np.array(list(machine.pump_flows_m3_per_s.values()))
        self.pump_q0 = self.q[self.pump_i].copy()
        # massive / massless split of the free DOFs from the M rows at the initial state
        ws = self.work.ws
        assemble(
            self.groups,
            self.q,
            self.v,
            self.a,
            self.u,
            ws[0],
            ws[1],
            ws[2],
            ws[3],
            self.work.le,
            ws[11],
            ws[12],
        )
        M, C = ws[1], ws[2]
        heavy = [i for i in self.free if np.any(M[i, :] != 0.0)]
        light = [i for i in self.free if i not in set(heavy)]
        self.heavy = np.array(heavy, dtype=np.int64)
        self.light = np.array(light, dtype=np.int64)
        for i in light:
            others = np.flatnonzero(C[i, self.light] != 0.0)
            if len(others) != 1 or C[i, i] <= 0.0:
                raise ValueError(
                    f"massless DOF {model.dof_names[i]!r}: its row must depend on "
                    "the massless flows through its own flow only (C_ii > 0)"
                )
        nh = len(heavy)
        self.Mmm = np.zeros((nh, nh))
        self.bm = np.zeros(nh)
        self.scale = np.zeros(nh)
        self.stats_arr = np.zeros(5, dtype=np.int64)  # state evals, newton its, max, fails, jacs
        self.reaction = np.zeros(len(self.pres))
        self.nf = len(self.free)
        self.y0 = np.concatenate([self.q[self.free], self.v[self.heavy]])

    # ------------------------------------------------------------------ compiled calls
    def _args(self) -> tuple:
        return (
            self.groups,
            self.q,
            self.v,
            self.a,
            self.u,
            self.row,
            self.work.ws,
            self.work.le,
            self.free,
            self.heavy,
            self.light,
            self.cyc_t,
            self.cyc_u,
            self.motor_col,
            self.motor_cum,
            self.motor_i,
            self.theta_ref,
            self.pump_i,
            self.pump_q0,
            self.pump_flow,
            self.t0,
            self.Mmm,
            self.bm,
            self.scale,
            self.stats_arr,
        )

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        return _rhs(t, y, *self._args())

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        return _jac(t, y, *self._args())

    def make_rhs(self):
        args = self._args()

        def f(t: float, y: np.ndarray) -> np.ndarray:
            return _rhs(t, y, *args)

        return f

    def make_jac(self):
        args = self._args()

        def j(t: float, y: np.ndarray) -> np.ndarray:
            return _jac(t, y, *args)

        return j

    def default_atol(self) -> np.ndarray:
        """Absolute tolerances per state: 1e-10 m (rad) on strokes and swing, 1e-15 m^3 on flow
        volumes (about 1 Pa in a 1 L node), 1e-9 m/s (rad/s) and 1e-13 m^3/s on velocities."""
        names = self.model.dof_names
        mech = {"xi_boom", "xi_arm", "xi_bucket", "psi"}
        aq = [1e-10 if names[i] in mech else 1e-15 for i in self.free]
        av = [1e-9 if names[i] in mech else 1e-13 for i in self.heavy]
        return np.array(aq + av)

    def state_at(self, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Global (q, v, a) at (t, y): massless flows solved, prescribed motion set."""
        ok = _state(t, np.ascontiguousarray(y), *self._args())
        if not ok:
            raise ReferenceFailed(f"massless-branch Newton failed at t = {t:.6f} s")
        return self.q.copy(), self.v.copy(), self.a.copy()

    def signals_at(self, t: float, y: np.ndarray) -> np.ndarray:
        """The Simulation's signal vector at (t, y) (reactions from the prescribed rows)."""
        self.state_at(t, y)
        _reaction(
            t,
            self.groups,
            self.q,
            self.v,
            self.a,
            self.u,
            self.work.ws,
            self.work.le,
            self.pres,
            self.cyc_t,
            self.cyc_u,
            self.motor_col,
            self.motor_i,
            self.reaction,
        )
        # the Simulation's own signal evaluation on the reference state (same table, same code)
        sim = self.sim
        sim.t = t
        sim.q[:], sim.v[:], sim.a[:] = self.q, self.v, self.a
        sim.u[:] = self.u
        sim.reaction[:] = self.reaction
        sim._update_signals()
        return sim.sig.copy()

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        t_end: float,
        t_eval: np.ndarray | None = None,
        rtol: float = 1e-8,
        atol: float | np.ndarray | None = None,
        method: str = "Radau",
        use_jac: bool = True,
        first_step: float | None = 1e-6,
        max_step: float = np.inf,
    ) -> tuple[dict[str, np.ndarray], ReferenceStats]:
        """Integrate from ``t0`` to ``t_end``; signals at ``t_eval`` (default: every 1 ms)."""
        if t_eval is None:
            n = int(round((t_end - self.t0) / 1e-3))
            t_eval = self.t0 + np.arange(n + 1) * 1e-3
        t_eval = np.asarray(t_eval, dtype=np.float64)
        atol_v = self.default_atol() if atol is None else atol
        self.stats_arr[:] = 0
        self.state_at(self.t0, self.y0)  # re-solve the massless flows at t0 (warm start)
        fun = self.make_rhs()
        opts: dict = {"rtol": rtol, "atol": atol_v, "max_step": max_step}
        if first_step is not None:
            opts["first_step"] = first_step
        if use_jac and method in ("Radau", "BDF", "LSODA"):
            opts["jac"] = self.make_jac()
        w0 = time.perf_counter()
        res = solve_ivp(
            fun, (self.t0, float(t_end)), self.y0.copy(), method=method, t_eval=t_eval, **opts
        )
        wall = time.perf_counter() - w0
        if not res.success:
            raise ReferenceFailed(
                f"solve_ivp: {res.message} (t = {res.t[-1] if len(res.t) else self.t0})"
            )
        st = self.stats_arr
        stats = ReferenceStats(
            wall_s=wall,
            n_rhs=int(res.nfev),
            n_jac=int(res.njev),
            n_lu=int(res.nlu),
            n_steps=0,
            newton_iterations=int(st[1]),
            newton_max=int(st[2]),
            newton_failures=int(st[3]),
            message=str(res.message),
            n_state_evals=int(st[0]),
        )
        data = np.zeros((len(res.t), len(self.names)))
        for k, t in enumerate(res.t):
            data[k] = self.signals_at(float(t), res.y[:, k])
        out = {name: data[:, j] for j, name in enumerate(self.names)}
        return out, stats


def solve_reference(
    machine: Machine,
    cycle: Cycle,
    t_end: float,
    t_eval: np.ndarray | None = None,
    rtol: float = 1e-8,
    atol: float | np.ndarray | None = None,
    t_start: float = 0.0,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    init_dt: float = 1e-3,
    **kwargs,
) -> dict[str, np.ndarray]:
    """Reference signals (same names as ``Simulation``) on ``[t_start, t_end]`` at ``t_eval``.

    The initial state is a Simulation's after reset (``init_dt`` pre-roll) unless ``q0, v0`` at
    ``t_start`` are given. Extra keyword arguments go to ``ReferenceODE.solve``. The cost is in
    ``ReferenceODE.solve``'s second return value; use that for statistics.
    """
    ode = ReferenceODE(machine, cycle, t0=t_start, q0=q0, v0=v0, init_dt=init_dt)
    out, _ = ode.solve(t_end, t_eval, rtol=rtol, atol=atol, **kwargs)
    return out
