"""The paper's conventional method: rigid body and hydraulics as two coupled solvers (baseline).

Paper 2.2, Fig. 7 (the ``cosim`` scheme). Same elements, machine file, initial state
and signals as ``Simulation``, but split into two Models, each stepped by its own Newmark step
(``compiled.newmark_step``), exchanging every step with zero-order hold, the way a co-simulation
master couples a multibody tool and a hydraulic tool:

* **mechanical side**: DOFs ``xi_boom, xi_arm, xi_bucket, psi, theta_m``; elements linkage,
  cylinder friction/cushions/stops, soil, swing reducer, bearing. ``theta_m`` is prescribed (the
  motor speed, as in ``Simulation``); its reaction is the shaft torque. The cylinder forces come
  in as external forces ``f`` on the ``xi`` rows, held over the step.
* **hydraulic side**: every volume node (cylinder chambers included), line, spool land, check,
  relief and pump, over the branch DOFs plus the three ``xi`` as *prescribed* DOFs. The reaction
  on a prescribed ``xi`` row is the chambers' generalized force on that stroke (``g_xi`` of the
  volume elements, a left-hand-side force), so the mechanical side applies ``f_xi = -reaction``.

One macro step ``t_n -> t_n + dt`` (``coupling="jacobi"``, the default: both tools advance in
parallel from what was exchanged at ``t_n``):

1. exchange at ``t_n``: the hydraulic side receives the strokes ``xi_n`` and velocities ``v_n``
   (its stroke DOFs are overwritten with them), the mechanical side receives ``F_n``, the
   hydraulic reaction on the strokes at ``t_n``;
2. mechanical Newmark step with ``f_xi = -F_n`` (zero-order hold);
3. hydraulic Newmark step(s), ``n_sub = dt / dt_h`` of them, with the velocity held
   (``xi = xi_n + s v_n`` over the step: zero-order hold on velocity, strokes integrated);
4. ``F_{n+1}`` = the hydraulic reaction on the strokes at the end of its last substep.

``coupling="gauss-seidel"`` runs the mechanical step first and lets the hydraulic side follow
the strokes it produced (linear in time from ``xi_n`` to ``xi_{n+1}``): the force is still held
over the mechanical step, but the stroke is no longer extrapolated.

Signals are ``Simulation``'s signal table evaluated on the combined state: strokes, swing and
shaft torque from the mechanical side, branch flows, node pressures (hence cylinder forces) and
pump pressures from the hydraulic side (its own node pressures at the end of its step).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..elements.registry import kinds_in
from ..model.cycle import Cycle
from ..model.machine import CYLINDERS, MECH_DOFS, Machine
from ..signals import all_finite, evaluate_motor_signals, evaluate_signals
from ..simulation import Simulation, SimulationDiverged, Trace, _interp_row
from ..solver.assembly import Model
from ..solver.bound_call import BoundCall
from ..solver.compiled import assemble, newmark_step, node_pressures, pack
from ..solver.compiled_data import (
    Groups,
    Local,
    Prescribed,
    State,
    Workspace,
    integrator,
    local_buffers,
    prescribed,
    workspace,
)
from ..solver.newmark import NewmarkSettings
from ..solver.sparsity import Pattern, build_pattern

MECH_KINDS = kinds_in("mechanical")  # from the registry (registry.KINDS)
HYD_KINDS = kinds_in("hydraulic")
COUPLINGS = ("jacobi", "gauss-seidel")
STROKE_RUNAWAY = 2.0  # a stroke beyond this many stroke ranges (either sign) is divergence


class Side(NamedTuple):
    """One sub-model's compiled data: packed groups, pattern, state, external forces,
    prescribed-motion buffers, workspace and local scratch."""

    groups: Groups
    pat: Pattern
    st: State
    f: np.ndarray  # external generalized force at n+1 (the received cylinder forces) [N]
    pr: Prescribed
    ws: Workspace
    le: Local


class Coupling(NamedTuple):
    """How the two sides exchange: where the strokes, the motor and the pumps are."""

    m_xi: np.ndarray  # stroke DOFs in the mechanical side
    h_xi: np.ndarray  # stroke DOFs in the hydraulic side
    h_xi_k: np.ndarray  # the strokes among the hydraulic side's prescribed DOFs
    motor_k: int  # theta_m among the mechanical side's prescribed DOFs
    pump_k: np.ndarray  # the pumps among the hydraulic side's prescribed DOFs
    pump_flow: np.ndarray  # [m^3/s]
    n_sub: int  # hydraulic steps per exchange step
    gauss_seidel: bool  # False: Jacobi


class Combination(NamedTuple):
    """How the global state and reactions are put together from the two sides."""

    mech_glob: np.ndarray  # global index of each mechanical-side DOF
    hyd_glob: np.ndarray  # global index of each hydraulic-side DOF (strokes first)
    nx: int  # number of strokes (shared, taken from the mechanical side)
    r_side: np.ndarray  # side of each global prescribed DOF (0 mechanical, 1 hydraulic)
    r_k: np.ndarray  # its index among that side's prescribed DOFs


class _Side:
    """One sub-model with its compiled data (``Side``) and its DOFs' global indices."""

    def __init__(self, model: Model, glob: np.ndarray) -> None:
        self.model = model
        self.glob = glob  # global DOF index of each local DOF
        free, pres = model.free_and_prescribed()
        n, npres = model.n, len(pres)
        self.packed = Side(
            groups=pack(model),
            pat=build_pattern(model, free, pres),
            st=State(np.zeros(n), np.zeros(n), np.zeros(n)),
            f=np.zeros(n),
            pr=prescribed(npres),
            ws=workspace(n),
            le=local_buffers(),
        )


def _sub_model(full: Model, dofs: list[str], kinds: frozenset, prescribed: list[str]) -> Model:
    m = Model(input_names=list(full.input_names))
    for d in dofs:
        m.add_dof(d)
    for e in full.elements:  # model order kept: valves index the volume group by row
        if e.kind in kinds:
            m.add(e)
    for d in prescribed:
        m.prescribe(d)
    return m


@njit(cache=True)
def _macro_step(mech, hyd, cpl, u, motor_speed, it, ith, force, xi0, xv0):
    """One exchange step of both sides (``Side``) in place; False on a failed solve.

    ``cpl``: the ``Coupling``; ``it``, ``ith``: the mechanical and hydraulic ``Integrator``;
    ``force`` holds F (hydraulic reaction on the strokes) and is updated to its new value.
    """
    m_xi, h_xi, h_xi_k, motor_k = cpl.m_xi, cpl.h_xi, cpl.h_xi_k, cpl.motor_k
    pump_k, pump_flow, n_sub, gs = cpl.pump_k, cpl.pump_flow, cpl.n_sub, cpl.gauss_seidel
    qm, vm, fm = mech.st.q, mech.st.v, mech.f
    qpm, vpm, apm = mech.pr.q, mech.pr.v, mech.pr.a
    qh, vh, ah = hyd.st.q, hyd.st.v, hyd.st.a
    qph, vph, aph = hyd.pr.q, hyd.pr.v, hyd.pr.a
    dt = it.dt
    nx = m_xi.shape[0]
    for c in range(nx):
        xi0[c] = qm[m_xi[c]]
        xv0[c] = vm[m_xi[c]]
        fm[m_xi[c]] = -force[c]  # ZOH: the cylinder force received at t_n, held over the step
    # mechanical side: theta_m prescribed from the motor speed exactly as Simulation does
    presm = mech.pat.pres
    for k in range(presm.shape[0]):
        qpm[k] = qm[presm[k]]
        vpm[k] = vm[presm[k]]
        apm[k] = 0.0
    i = presm[motor_k]
    qpm[motor_k] = qm[i] + 0.5 * dt * (vm[i] + motor_speed)
    vpm[motor_k] = motor_speed
    apm[motor_k] = (motor_speed - vm[i]) / dt
    if not newmark_step(mech.groups, mech.pat, mech.st, u, fm, mech.pr, it, mech.ws, mech.le):
        return False
    # hydraulic side: receives the strokes and velocities of t_n (its stroke DOFs overwritten)
    presh = hyd.pat.pres
    for c in range(nx):
        qh[h_xi[c]] = xi0[c]
        vh[h_xi[c]] = xv0[c]
        ah[h_xi[c]] = 0.0
    dth = ith.dt
    for s in range(1, n_sub + 1):
        for k in range(presh.shape[0]):
            qph[k] = qh[presh[k]]
            vph[k] = vh[presh[k]]
            aph[k] = 0.0
        for k in range(pump_k.shape[0]):
            qph[pump_k[k]] = qh[presh[pump_k[k]]] + dth * pump_flow[k]
            vph[pump_k[k]] = pump_flow[k]
        for c in range(nx):
            # Gauss-Seidel: follow the mechanical side's new strokes, linearly in time;
            # Jacobi: zero-order hold on the velocity received at t_n (extrapolated stroke)
            vel = (qm[m_xi[c]] - xi0[c]) / dt if gs else xv0[c]
            qph[h_xi_k[c]] = xi0[c] + s * dth * vel
            vph[h_xi_k[c]] = vel
        if not newmark_step(hyd.groups, hyd.pat, hyd.st, u, hyd.f, hyd.pr, ith, hyd.ws, hyd.le):
            return False
    for c in range(nx):
        force[c] = hyd.pr.reaction[h_xi_k[c]]
    return True


@njit(cache=True)
def _combine(mech, hyd, comb, st, reaction, xi_max):
    """Global state ``st`` and reactions from the two sides; False if it ran away or is not
    finite."""
    q, v, a = st.q, st.v, st.a
    mech_glob, hyd_glob, nx, r_side, r_k = (
        comb.mech_glob,
        comb.hyd_glob,
        comb.nx,
        comb.r_side,
        comb.r_k,
    )
    qm, vm, am, rm = mech.st.q, mech.st.v, mech.st.a, mech.pr.reaction
    qh, vh, ah, rh = hyd.st.q, hyd.st.v, hyd.st.a, hyd.pr.reaction
    for k in range(mech_glob.shape[0]):
        i = mech_glob[k]
        q[i], v[i], a[i] = qm[k], vm[k], am[k]
    for k in range(nx, hyd_glob.shape[0]):
        i = hyd_glob[k]
        q[i], v[i], a[i] = qh[k], vh[k], ah[k]
    for k in range(r_side.shape[0]):
        reaction[k] = rm[r_k[k]] if r_side[k] == 0 else rh[r_k[k]]
    for i in range(q.shape[0]):
        if not (np.isfinite(q[i]) and np.isfinite(v[i])):
            return False
    runaway = False
    for c in range(nx):
        runaway = runaway or abs(q[mech_glob[c]]) > xi_max[c]
    return not runaway


@njit(cache=True)
def _signals(mech, hyd, st, reaction, u, sig, spec, pn, qe, full, le, t):
    """The Simulation's signals of the combined state (node pressures from the hydraulic side,
    swing kinetic energy and loss powers from the whole model ``full``)."""
    node_pressures(hyd.groups, hyd.st.q, pn, qe)
    evaluate_signals(t, st.q, st.v, reaction, u, pn, spec, sig)
    evaluate_motor_signals(full, st.q, st.v, u, spec, sig, le, pn)
    return all_finite(sig)


@njit(cache=True)
def _cosim_loop(mech, hyd, cpl, comb, st, reaction, xi_max, force, u, sig, spec, pn, qe, full,
                le, t0, n_steps, cyc_t, cyc_u, cyc_motor, it, ith, trace):  # fmt: skip
    nx = force.shape[0]
    xi0, xv0 = np.zeros(nx), np.zeros(nx)
    row = np.zeros(cyc_u.shape[1])
    for n in range(n_steps):
        t = t0 + (n + 1) * it.dt
        _interp_row(cyc_t, cyc_u, t, row)
        for j in range(u.shape[0]):
            u[j] = row[j]
        ok = _macro_step(mech, hyd, cpl, u, row[cyc_motor], it, ith, force, xi0, xv0)
        ok = ok and _combine(mech, hyd, comb, st, reaction, xi_max)
        if not ok:
            return n
        if not _signals(mech, hyd, st, reaction, u, sig, spec, pn, qe, full, le, t):
            return n
        trace[n, :] = sig
    return n_steps


@njit(cache=True)
def _cosim_step(mech, hyd, cpl, comb, st, reaction, xi_max, force, u, sig, spec, pn, qe, full,
                le, t_next, motor_speed, it, ith):  # fmt: skip
    nx = force.shape[0]
    xi0, xv0 = np.zeros(nx), np.zeros(nx)
    ok = _macro_step(mech, hyd, cpl, u, motor_speed, it, ith, force, xi0, xv0)
    ok = ok and _combine(mech, hyd, comb, st, reaction, xi_max)
    return _signals(mech, hyd, st, reaction, u, sig, spec, pn, qe, full, le, t_next) and ok


class CoSimulation:
    """Rigid body and hydraulics integrated separately, exchanging every step (the baseline).

    Same surface as ``Simulation``: ``reset()``, ``step(motor_speed, pilots)``, ``run(duration)``
    returning a ``Trace`` with the same signal names (``completed=False`` if it diverged: a
    failed solve, a non-finite state or a stroke beyond ``STROKE_RUNAWAY`` stroke ranges).

    Args:
        machine: the loaded machine.
        settings: the exchange step ``dt_s`` (also the mechanical step) and Newmark parameters.
        cycle: the duty cycle for ``run()``.
        hydraulic_dt_s: the hydraulic side's own step, an integer divisor of ``dt_s``
            (default: ``dt_s``, one hydraulic step per exchange).
        coupling: ``"jacobi"`` (both sides from the values exchanged at t_n, the default) or
            ``"gauss-seidel"`` (mechanical first, the hydraulic side follows its new strokes).
    """

    def __init__(
        self,
        machine: Machine,
        settings: NewmarkSettings | None = None,
        cycle: Cycle | None = None,
        hydraulic_dt_s: float | None = None,
        coupling: str = "jacobi",
    ) -> None:
        self.machine = machine
        self.settings = settings or NewmarkSettings()
        self.cycle = cycle
        dt = self.settings.dt_s
        n_sub = 1 if hydraulic_dt_s is None else int(round(dt / hydraulic_dt_s))
        if n_sub < 1 or abs(n_sub * (hydraulic_dt_s or dt) - dt) > 1e-9 * dt:
            raise ValueError(f"hydraulic_dt_s must divide dt_s (got {hydraulic_dt_s} and {dt})")
        if coupling not in COUPLINGS:
            raise ValueError(f"coupling must be one of {COUPLINGS} (got {coupling!r})")
        self.n_sub = n_sub
        self.coupling = coupling
        # the monolithic Simulation gives the initial state and evaluates the signals
        self.sim = Simulation(machine, self.settings, cycle=cycle)
        self.signals = self.sim.signals
        self.reset()

    @property
    def signal_names(self) -> list[str]:
        return self.signals.names

    def reset(self) -> None:
        """Simulation's initial state (pose, holding pressures, settled circuit), then split."""
        sim, m = self.sim, self.machine
        sim.reset()
        full = sim.model
        mech_dofs = list(MECH_DOFS)
        xi = [f"xi_{c}" for c in CYLINDERS]
        hyd_dofs = xi + [d for d in full.dof_names if d not in MECH_DOFS]
        pumps = list(m.pump_flows_m3_per_s)
        mech = _Side(
            _sub_model(full, mech_dofs, MECH_KINDS, ["theta_m"]),
            np.array([full.index(d) for d in mech_dofs], dtype=np.int64),
        )
        hyd = _Side(
            _sub_model(full, hyd_dofs, HYD_KINDS, pumps + xi),
            np.array([full.index(d) for d in hyd_dofs], dtype=np.int64),
        )
        for s in (mech, hyd):
            st = s.packed.st
            st.q[:], st.v[:], st.a[:] = sim.q[s.glob], sim.v[s.glob], sim.a[s.glob]
        hyd.packed.st.a[: len(xi)] = 0.0
        self.mech, self.hyd = mech, hyd
        hp, mp = hyd.model.prescribed, mech.model.prescribed
        self.cpl = Coupling(
            m_xi=np.arange(len(xi), dtype=np.int64),
            h_xi=np.arange(len(xi), dtype=np.int64),
            h_xi_k=np.array([hp.index(d) for d in xi], dtype=np.int64),
            motor_k=mp.index("theta_m"),
            pump_k=np.array([hp.index(d) for d in pumps], dtype=np.int64),
            pump_flow=np.array(list(m.pump_flows_m3_per_s.values())),
            n_sub=self.n_sub,
            gauss_seidel=self.coupling == "gauss-seidel",
        )
        r_side = np.array([0 if d in mp else 1 for d in full.prescribed], dtype=np.int64)
        r_k = np.array(
            [mp.index(d) if d in mp else hp.index(d) for d in full.prescribed], dtype=np.int64
        )
        self.comb = Combination(mech.glob, hyd.glob, len(xi), r_side, r_k)
        self.xi_max = np.array([STROKE_RUNAWAY * m.cylinders[c].stroke_m for c in CYLINDERS])
        self.force = self._chamber_forces()
        self.state = State(sim.q.copy(), sim.v.copy(), sim.a.copy())
        self.q, self.v, self.a = self.state
        self.reaction = sim.reaction.copy()
        self.u = sim.u.copy()
        self.sig = sim.sig.copy()
        self.t = sim.t
        self.pn = np.zeros(full.n)
        self.qe = np.zeros(16)
        ns = self.settings
        self.it = integrator(ns.dt_s, ns.beta, ns.gamma)
        self.ith = integrator(ns.dt_s / self.n_sub, ns.beta, ns.gamma)
        self._step_call = BoundCall(_cosim_step, *self._step_args(0.0))

    def _chamber_forces(self) -> np.ndarray:
        """F_0: the chambers' generalized force on each stroke at the initial state."""
        h = self.hyd.packed
        n = self.hyd.model.n
        g, M, C, K = np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        st, ws = h.st, h.ws
        assemble(h.groups, st.q, st.v, st.a, self.sim.u, g, M, C, K, h.le, ws.pn, ws.ctx)
        return g[self.cpl.h_xi].copy()

    @property
    def cylinder_forces_N(self) -> np.ndarray:
        """The exchanged F (hydraulic reaction on each stroke, boom/arm/bucket) [N]."""
        return self.force.copy()

    def _args(self) -> tuple:
        return (
            self.mech.packed,
            self.hyd.packed,
            self.cpl,
            self.comb,
            self.state,
            self.reaction,
            self.xi_max,
            self.force,
            self.u,
            self.sig,
            self.sim.spec,  # the Simulation's table (its signal names)
            self.pn,
            self.qe,
            self.sim.groups,  # the whole model: swing kinetic energy and loss-power signals
            self.sim.le,
        )

    def _step_args(self, motor_speed: float) -> tuple:
        return (*self._args(), self.t + self.it.dt, float(motor_speed), self.it, self.ith)

    def step(self, motor_speed_rad_per_s: float, pilots_Pa: np.ndarray | None = None) -> np.ndarray:
        """One exchange step with the live inputs; returns the signal vector (reused)."""
        if pilots_Pa is not None:
            self.u[:] = pilots_Pa
        ok = self._step_call(*self._step_args(motor_speed_rad_per_s))
        self.t += self.it.dt
        if not ok:
            raise SimulationDiverged(f"co-simulation diverged at t = {self.t:.4f} s")
        return self.sig

    def signal(self, name: str) -> float:
        return float(self.sig[self.signals.names.index(name)])

    def run(self, duration_s: float | None = None) -> Trace:
        """Play the duty cycle from the current state; motor speed = the cycle's target."""
        if self.cycle is None:
            raise ValueError("this CoSimulation has no duty cycle")
        cols = list(self.cycle.columns)
        order = [cols.index(n) for n in self.sim.model.input_names]
        order.append(cols.index("motor_speed_target_rad_per_s"))
        cyc_u = np.ascontiguousarray(self.cycle.values[:, order])
        cyc_t = np.ascontiguousarray(self.cycle.time_s)
        dur = self.cycle.duration_s if duration_s is None else duration_s
        s = self.settings
        n_steps = int(round(dur / s.dt_s))
        data = np.zeros((n_steps + 1, len(self.signals.names)))
        data[0] = self.sig
        args = (
            *self._args(),
            self.t,
            n_steps,
            cyc_t,
            cyc_u,
            len(order) - 1,
            self.it,
            self.ith,
            data[1:],
        )
        done = _cosim_loop(*args)
        self.t += done * s.dt_s
        return Trace(self.signals.names, data[: done + 1], completed=done == n_steps)
