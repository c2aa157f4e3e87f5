"""An independent reference solution of the whole machine: scipy ``solve_ivp`` (Radau).

The Newmark step (``newmark.py``, ``compiled.py``) linearizes the element forces once per step.
The reference here integrates the *same* element forces (``compiled.assemble``) as a first-order
ODE with an adaptive, stiffly accurate implicit Runge-Kutta method (Radau IIA, order 5) at a tight
tolerance, so the Newmark solution can be checked for convergence against it.

First-order form. The global equation ``g(q, qd, qdd) = M(q) qdd + r(q, qd) = 0`` has three kinds
of DOF:

* prescribed: pump branches ``q = q0 + Q t``, in HILS-plant mode the motor angle ``theta_m``
  (speed = the cycle's ``motor_speed_target_rad_per_s`` at t, angle its exact integral);
* free with mass (``M`` row nonzero): the linkage strokes and swing angle, the hydraulic lines
  with fluid inertance. Their state is ``(q, v)``; ``a = M_mm^{-1} (-r_m)``;
* free and massless: orifices, spool lands, checks, reliefs. Their row ``r_i(q, v) = 0`` is
  algebraic in their own flow ``v_i`` only (monotone in ``v_i``; check and relief valves pick
  their linear segment from the node pressures at ``q``). Their state is ``q`` alone; ``v_i`` is
  solved by a scalar Newton iteration per branch on the diagonal of ``C = dg/dv``.

State ``y = [q_free, v_massive]``, ``dy/dt = [v_free, a_massive]``. Inputs ``u(t)`` (pilot
pressures) are interpolated from the cycle continuously; the Newmark step evaluates the elements
at state n with the inputs of step n+1, which agrees as dt -> 0.

Simulation mode (``load_machine(..., mode="simulation")``): ``theta_m`` is free and massive
(rotor inertia), the speed target is the input ``motor_speed_target_rad_per_s``. The q-axis
circuit's inductance block ``L_q [[1, -1], [-1, 1]]`` on ``(Q_q, Q_cq)`` is singular, so its
rates change variables: the y slot of ``Q_q``'s rate holds the differential ``i_oq = i_q - i_cq``
(its row has the inductance; with ``a_cq = 0`` its acceleration is ``di_oq/dt``), and ``i_cq``
is algebraic, solved by the Newton iteration on the SUM of the two circuit rows (no inductance:
``R_a i_q + V_l + R_c i_cq + ... = V_q``) with ``i_q = i_oq + i_cq`` moving along. The
controller states ``z_w, z_i`` are first-order and massless like the branches (``C_zz = 1``);
the current PI's row reads ``i_q``, so the massless rows are triangular, not diagonal: they are
solved in that order (``reference_rhs.solve_massless``) and the Jacobian solves the light block.
The limiters' segments are chosen by every assembly from the current iterate, so at the
converged flows they are those of the state (as for the valves); the right-hand side is
continuous with kinks there, which the adaptive Radau steps resolve.

The right-hand side and its Jacobian run compiled (numba, ``reference_rhs.py``); the Python
overhead per call is the dispatch only. ``solve_reference`` returns the same signal names as
``Simulation`` (via the Simulation's signal table and ``evaluate_signals``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ..model.cycle import Cycle
from ..model.machine import MOTOR_DOFS, Machine
from ..simulation import Simulation
from ..solver.bound_call import BoundCall
from ..solver.compiled import assemble
from ..solver.compiled_data import local_buffers, workspace
from ..solver.newmark import NewmarkSettings
from . import reference_rhs as kr


class ReferenceFailed(RuntimeError):
    """The reference integration or its massless-branch Newton iteration failed."""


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
        self.ws = workspace(n)
        self.le = local_buffers()
        self.u = np.zeros(len(model.input_names))
        cyc_t, cyc_u, motor_col = sim._cycle_arrays()
        self.cyc_t, self.cyc_u, self.motor_col = cyc_t, cyc_u, motor_col
        self.row = np.zeros(cyc_u.shape[1])
        self.motor_cum = kr.cumulative_integral(cyc_t, np.ascontiguousarray(cyc_u[:, motor_col]))
        self.free, self.pres = model.free_and_prescribed()
        # HILS plant: theta_m prescribed from the cycle; simulation mode: free (motor_i = -1)
        self.motor_i = model.index("theta_m") if "theta_m" in model.prescribed else -1
        self.theta_ref = 0.0
        if self.motor_i >= 0:
            _, ang0 = kr.speed_and_angle(
                cyc_t, np.ascontiguousarray(cyc_u[:, motor_col]), self.motor_cum, self.t0
            )
            self.theta_ref = float(self.q[self.motor_i] - ang0)
        self.pump_i = np.array(
            [model.index(d) for d in machine.pump_flows_m3_per_s], dtype=np.int64
        )
        self.pump_flow = np.array(list(machine.pump_flows_m3_per_s.values()))
        self.pump_q0 = self.q[self.pump_i].copy()
        # massive / massless split of the free DOFs from the M rows at the initial state
        ws = self.ws
        assemble(
            self.groups, self.q, self.v, self.a, self.u, ws.g, ws.M, ws.C, ws.K, self.le, ws.pn,
            ws.ctx,
        )  # fmt: skip
        M, C = ws.M, ws.C
        # the q-axis circuit (simulation mode): its inductance block L_q [[1, -1], [-1, 1]] on
        # (Q_q, Q_cq) is singular. Change of variables: the y slot of Q_q holds the differential
        # i_oq = i_q - i_cq (mass: the Q_q row, -L_q a_cq dropped with a_cq = 0); Q_cq is
        # algebraic, its flow i_cq solved from the sum of both rows (no inductance) with
        # v_q = i_oq + i_cq moving along.
        names = model.dof_names
        self.circuit: tuple[int, int] | None = None
        if "Q_q" in names and "Q_cq" in names:
            iq, icq = model.index("Q_q"), model.index("Q_cq")
            if iq in set(self.free) and icq in set(self.free):
                self.circuit = (iq, icq)
        alg = {self.circuit[1]} if self.circuit else set()
        heavy = [i for i in self.free if np.any(M[i, :] != 0.0) and i not in alg]
        light = [i for i in self.free if i not in set(heavy)]
        self.heavy = np.array(heavy, dtype=np.int64)
        self.light = np.array(light, dtype=np.int64)
        nl = len(light)
        self.ltol = np.full(nl, kr.NEWTON_ABS_TOL)  # [m^3/s] branch flows
        self.lrow2 = np.full(nl, -1, dtype=np.int64)
        self.ltied = np.full(nl, -1, dtype=np.int64)
        self.hadd = np.full(len(heavy), -1, dtype=np.int64)
        for k, i in enumerate(light):
            if names[i] in MOTOR_DOFS:  # currents [A], controller rates [rad/s, A]
                self.ltol[k] = kr.NEWTON_ABS_TOL_MOTOR
        if self.circuit is not None:
            iq, icq = self.circuit
            k = light.index(icq)
            self.lrow2[k] = iq
            self.ltied[k] = iq
            self.hadd[heavy.index(iq)] = icq
        # the light rows' block dR_l/dv_l (pair summed, tied rates moving along) must be
        # triangular with a positive diagonal: one ordered sweep is then a full Newton step
        A = np.zeros((nl, nl))
        for r, i in enumerate(light):
            rows = [i] + ([int(self.lrow2[r])] if self.lrow2[r] >= 0 else [])
            for c, j in enumerate(light):
                cols = [j] + ([int(self.ltied[c])] if self.ltied[c] >= 0 else [])
                A[r, c] = sum(C[ri, cj] for ri in rows for cj in cols)
        for r, i in enumerate(light):
            if A[r, r] <= 0.0:
                raise ValueError(
                    f"massless DOF {model.dof_names[i]!r}: its row must depend on "
                    "its own flow (C_ii > 0)"
                )
        # triangular order (a row after the flows it reads; stable: HILS mode keeps its order)
        order: list[int] = []
        left = list(range(nl))
        while left:
            ready = [r for r in left if all(A[r, c] == 0.0 for c in left if c != r)]
            if not ready:
                raise ValueError(
                    "massless DOFs "
                    + ", ".join(repr(model.dof_names[light[r]]) for r in left)
                    + ": their rows depend on each other's flows in a loop"
                )
            order.append(ready[0])
            left.remove(ready[0])
        perm = np.array(order, dtype=np.int64)
        self.light = self.light[perm]
        self.ltol = self.ltol[perm]
        self.lrow2 = self.lrow2[perm]
        self.ltied = self.ltied[perm]
        nh = len(heavy)
        self.Mmm = np.zeros((nh, nh))
        self.bm = np.zeros(nh)
        self.scale = np.zeros(nh)
        self.stats_arr = np.zeros(5, dtype=np.int64)  # state evals, newton its, max, fails, jacs
        self.reaction = np.zeros(len(self.pres))
        self.nf = len(self.free)
        vh = self.v[self.heavy].copy()
        for k, j in enumerate(self.hadd):
            if j >= 0:
                vh[k] -= self.v[j]  # i_oq = i_q - i_cq
        self.y0 = np.concatenate([self.q[self.free], vh])

    # ------------------------------------------------------------------ compiled calls
    def problem(self) -> kr.ReferenceProblem:
        """The kernels' view of this reference (arrays shared, not copied)."""
        return kr.ReferenceProblem(
            groups=self.groups,
            q=self.q,
            v=self.v,
            a=self.a,
            u=self.u,
            row=self.row,
            ws=self.ws,
            le=self.le,
            free=self.free,
            heavy=self.heavy,
            light=self.light,
            cyc_t=self.cyc_t,
            cyc_u=self.cyc_u,
            motor_col=self.motor_col,
            motor_cum=self.motor_cum,
            motor_i=self.motor_i,
            theta_ref=self.theta_ref,
            pump_i=self.pump_i,
            pump_q0=self.pump_q0,
            pump_flow=self.pump_flow,
            t0=self.t0,
            Mmm=self.Mmm,
            bm=self.bm,
            scale=self.scale,
            stats=self.stats_arr,
            ltol=self.ltol,
            lrow2=self.lrow2,
            ltied=self.ltied,
            hadd=self.hadd,
        )

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        return kr.rhs(t, y, self.problem())

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        return kr.jac(t, y, self.problem())

    def make_rhs(self):
        """``f(t, y)`` for the solver, bound once (a plain call would re-type the problem's
        tuples on each of the solver's thousands of evaluations: ``bound_call``)."""
        pb = self.problem()
        call = BoundCall(kr.rhs, 0.0, self.y0, pb)

        def f(t: float, y: np.ndarray) -> np.ndarray:
            return call(float(t), np.ascontiguousarray(y, dtype=np.float64), pb)

        return f

    def make_jac(self):
        pb = self.problem()
        call = BoundCall(kr.jac, 0.0, self.y0, pb)

        def j(t: float, y: np.ndarray) -> np.ndarray:
            return call(float(t), np.ascontiguousarray(y, dtype=np.float64), pb)

        return j

    def default_atol(self) -> np.ndarray:
        """Absolute tolerances per state: 1e-10 m (rad) on strokes and swing, 1e-15 m^3 on flow
        volumes (about 1 Pa in a 1 L node), 1e-9 m/s (rad/s) and 1e-13 m^3/s on velocities.
        Simulation mode: motor angle 1e-8 rad and speed 1e-7 rad/s, charges 1e-6 C (nothing
        depends on them), controller states 1e-10 rad (z_w: 4e-7 A of i_ref) and 1e-9 C (z_i:
        < 1e-7 V of V_q), i_oq 1e-7 A."""
        names = self.model.dof_names
        mech = {"xi_boom", "xi_arm", "xi_bucket", "psi"}
        tol_q = {"theta_m": 1e-8, "Q_q": 1e-6, "Q_cq": 1e-6, "z_w": 1e-10, "z_i": 1e-9}
        tol_v = {"theta_m": 1e-7, "Q_q": 1e-7}
        aq = [tol_q.get(names[i], 1e-10 if names[i] in mech else 1e-15) for i in self.free]
        av = [tol_v.get(names[i], 1e-9 if names[i] in mech else 1e-13) for i in self.heavy]
        return np.array(aq + av)

    def state_at(self, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Global (q, v, a) at (t, y): massless flows solved, prescribed motion set."""
        ok = kr.full_state(t, np.ascontiguousarray(y), self.problem())
        if not ok:
            raise ReferenceFailed(f"massless-branch Newton failed at t = {t:.6f} s")
        return self.q.copy(), self.v.copy(), self.a.copy()

    def signals_at(self, t: float, y: np.ndarray) -> np.ndarray:
        """The Simulation's signal vector at (t, y) (reactions from the prescribed rows)."""
        self.state_at(t, y)
        kr.reactions(
            t,
            self.groups,
            self.q,
            self.v,
            self.a,
            self.u,
            self.ws,
            self.le,
            self.pres,
            self.cyc_t,
            self.cyc_u,
            self.motor_col,
            self.motor_i,
            self.reaction,
        )
        # the Simulation's own signal evaluation on the reference state (same table, same code)
        sim = self.sim
        sim.set_state(t, self.q, self.v, self.a, reaction=self.reaction, u=self.u)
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
