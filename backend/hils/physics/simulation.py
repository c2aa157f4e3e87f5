"""The Simulation: machine + integrator + duty cycle meet here (PyBaMM style).

The CLI, the tests and the real-time worker all use this one object. ``step(motor_speed, u)``
takes the live inputs (pilot pressures [Pa] and the motor speed [rad/s]: the measured speed in
HILS-plant mode, the speed target in simulation mode) and returns the signals at the end of the
step (load torque on the motor shaft, strokes, pressures ...). ``run()`` plays a whole duty
cycle offline with the cycle's motor speed target in that role.

Initial state: the attachment starts in the machine file's ``initial_pose``, each cylinder's
chambers pressurized to hold it against gravity, the lines at their chambers' pressure; then a
pre-roll with the mechanical DOFs held lets the pump-side circuit settle to its standby flow
(valves neutral) before t = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .elements import kernels_hydraulic as kh
from .elements.kernels_fluid import fluid_strain
from .model.cycle import Cycle
from .model.initial_state import holding_pressures
from .model.machine import CYLINDERS, MOTOR_DOFS, MOTOR_SPEED_INPUT, Machine
from .signal_table import build_signal_table
from .signals import (
    SignalTable,
    evaluate_motor_signals,
    evaluate_signals,
)
from .solver.assembly import (
    assemble_reference,
    limiter_segments,
    relinearize_volumes_reference,
    stop_segments,
    switch_limiters_reference,
    switch_stops_reference,
    switch_valves_reference,
    valve_segments,
    volume_linearization,
)
from .solver.assembly import node_pressures as node_pressures_reference
from .solver.bound_call import BoundCall
from .solver.compiled import MAX_VALVE_PASSES, assemble, node_pressures, pack
from .solver.compiled_data import Drive, State, integrator, local_buffers, prescribed, workspace
from .solver.newmark import NewmarkSettings, newmark_step_reference
from .solver.sparsity import build_pattern
from .solver.stepping import advance_and_signals, interp_row, run_loop

_interp_row = interp_row  # kept for modules that imported it from here

PRE_ROLL_S = 0.3


class SimulationDiverged(RuntimeError):
    """The step produced a singular system or a non-finite state."""


@dataclass
class Trace:
    """Signals of a run: ``data[k, j]`` is signal ``names[j]`` at sample k."""

    names: list[str]
    data: np.ndarray
    completed: bool = True

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]

    def as_dict(self) -> dict[str, np.ndarray]:
        return {n: self.data[:, j] for j, n in enumerate(self.names)}


class Simulation:
    """One machine, one integrator, optionally one duty cycle.

    Args:
        machine: the loaded machine (its Model is used as is).
        settings: Newmark step size and parameters.
        cycle: the duty cycle for ``run()``; its pilot columns are matched to the machine's
            inputs by name.
        compiled: use the numba path (default) or the readable numpy reference path.
    """

    def __init__(
        self,
        machine: Machine,
        settings: NewmarkSettings | None = None,
        cycle: Cycle | None = None,
        compiled: bool = True,
    ) -> None:
        self.machine = machine
        self.model = machine.model
        self.settings = settings or NewmarkSettings()
        self.cycle = cycle
        self.compiled = compiled
        self.signals = self._signal_table()
        self.reset()

    # ------------------------------------------------------------------ set-up
    @property
    def signal_names(self) -> list[str]:
        return self.signals.names

    def _signal_table(self) -> SignalTable:
        return build_signal_table(self.machine)

    def reset(self) -> None:
        """Initial state at t = 0 (pose, holding pressures, settled standby circuit)."""
        m, model = self.machine, self.model
        pose = m.initial_pose
        n = model.n
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self.a = np.zeros(n)
        for c in CYLINDERS:
            self.q[model.index(f"xi_{c}")] = pose[f"{c}_stroke"]
        self.q[model.index("psi")] = pose["swing_angle"]
        self.q[model.index("theta_m")] = pose["swing_angle"] * m.reducer_ratio
        p0 = holding_pressures(m)
        for node in m.netlist.nodes:
            e = model.element(f"node_{node}")
            xi = self.q[model.index(e.dofs[0])] if e.dofs[0] is not None else 0.0
            V = e.params[kh.VOL_V_BASE] + e.params[kh.VOL_V_SLOPE] * xi
            eps0 = fluid_strain(
                p0.get(node, 0.0),
                e.params[kh.VOL_KAPPA],
                e.params[kh.VOL_AIR],
                e.params[kh.VOL_S0],
            )
            e.params[kh.VOL_C0] = eps0 * V + e.params[kh.VOL_V_SLOPE] * xi
        self.groups = pack(model)
        self.state = State(self.q, self.v, self.a)
        self.spec = self.signals.spec
        s = self.settings
        self.integrator = integrator(s.dt_s, s.beta, s.gamma)
        self.ws = workspace(n)
        self.le = local_buffers()
        self.f = np.zeros(n)  # external forces at n+1 (none in the excavator model)
        self.u = np.zeros(len(model.input_names))
        self.sig = np.zeros(len(self.signals.names))
        self.qe = np.zeros(kh.MAX_PORTS + 1)
        self.t = -PRE_ROLL_S
        self._set_split()
        self.v[[model.index(d) for d in m.pump_flows_m3_per_s]] = self.drive.pump_flow
        self.t = -PRE_ROLL_S
        self._pre_roll()
        self.t = 0.0
        self._consistent_accelerations()
        self._update_signals()

    def _consistent_accelerations(self) -> None:
        """Accelerations of the DOFs with mass that satisfy the equation at the current state.

        ``M_mm a_m = f_m - r_m(q, v)`` with ``r = g(q, v, 0)``, prescribed accelerations zero.
        Starting Newmark from a = 0 instead would cost a first-order error in the first step.
        """
        n = self.model.n
        g, M, C, K = (np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)))
        a0 = self.a.copy()
        a0[self.free] = 0.0
        ws = self.ws
        assemble(self.groups, self.q, self.v, a0, self.u, g, M, C, K, self.le, ws.pn, ws.ctx)
        # the q-axis circuit's inductance block L_q [[1, -1], [-1, 1]] is singular: the motor
        # starts at rest with zero currents, whose rates are consistent with V_q = 0
        electrical = {self.model.index(d) for d in MOTOR_DOFS if d in self.model.dof_names}
        heavy = np.array(
            [i for i in self.free if M[i, i] > 0.0 and i not in electrical], dtype=np.int64
        )
        r = g - M @ a0
        self.a[heavy] = np.linalg.solve(M[np.ix_(heavy, heavy)], self.f[heavy] - r[heavy])

    def set_state(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        reaction: np.ndarray | None = None,
        u: np.ndarray | None = None,
    ) -> None:
        """Put the simulation in a given state (e.g. a reference solution) and update signals."""
        self.t = float(t)
        self.q[:], self.v[:], self.a[:] = q, v, a
        if reaction is not None:
            self.prescribed.reaction[:] = reaction
        if u is not None:
            self.u[:] = u
        self._update_signals()

    @property
    def reaction(self) -> np.ndarray:
        """Reactions of the prescribed DOFs at the current step (order of ``self.pres``)."""
        return self.prescribed.reaction

    def _set_split(self) -> None:
        """Free/prescribed split, sparsity pattern, elimination order, prescribed-motion
        buffers, live-input placement and the bound hot-path call for the current model."""
        model = self.model
        free, pres = model.free_and_prescribed()
        p = build_pattern(model, free, pres)
        self.pat = p
        self.free, self.pres = p.free, p.pres
        self.prescribed = prescribed(len(self.pres))
        p_names = model.prescribed
        self.drive = Drive(
            p_names.index("theta_m") if "theta_m" in p_names else -1,
            np.array([p_names.index(d) for d in self.machine.pump_flows_m3_per_s], dtype=np.int64),
            np.array(list(self.machine.pump_flows_m3_per_s.values())),
        )
        self._hot = BoundCall(advance_and_signals, *self._hot_args(0.0, self.u))

    def _hot_args(self, motor_speed: float, u: np.ndarray) -> tuple:
        return (
            self.groups,
            self.pat,
            self.state,
            u,
            float(motor_speed),
            self.drive,
            self.prescribed,
            self.integrator,
            self.ws,
            self.le,
            self.f,
            self.t + self.integrator.dt,
            self.sig,
            self.spec,
        )

    def _pre_roll(self) -> None:
        """Hold the mechanism while the circuit settles (valves neutral, pumps delivering)."""
        model = self.model
        held = ["xi_boom", "xi_arm", "xi_bucket", "psi"]
        if "theta_m" not in model.prescribed:
            held.append("theta_m")
        for d in held:
            model.prescribe(d)
        kept = (self.pat, self.free, self.pres, self.prescribed, self.drive,
                self._hot)  # fmt: skip
        self._set_split()
        try:
            dt = self.settings.dt_s
            for _ in range(int(round(PRE_ROLL_S / dt))):
                self._step(0.0, self.u)
        finally:
            for d in held:
                model.release(d)
            (self.pat, self.free, self.pres, self.prescribed, self.drive,
             self._hot) = kept  # fmt: skip
        for i in range(model.n):
            if model.dof_names[i] in held:
                self.a[i] = 0.0

    # ------------------------------------------------------------------ stepping
    def _step(self, motor_speed: float, u: np.ndarray) -> None:
        """One step; the compiled path also refreshes ``self.sig`` (one call: the hot path)."""
        if self.compiled:
            ok = self._hot(*self._hot_args(motor_speed, u))
        else:
            ok = self._step_reference(float(motor_speed), u)
        self.t += self.settings.dt_s
        if not ok:
            raise SimulationDiverged(f"solver diverged at t = {self.t:.4f} s")

    def _step_reference(self, motor_speed: float, u: np.ndarray) -> bool:
        pres = self.pres
        qp, vp, ap = self.q[pres].copy(), self.v[pres].copy(), np.zeros(len(pres))
        dt = self.settings.dt_s
        for m, k in enumerate(self.drive.pump_k):
            qp[k] += dt * self.drive.pump_flow[m]
            vp[k] = self.drive.pump_flow[m]
        k = self.drive.motor_k
        if k >= 0:
            i = pres[k]
            qp[k] = self.q[i] + 0.5 * dt * (self.v[i] + motor_speed)
            vp[k] = motor_speed
            ap[k] = (motor_speed - self.v[i]) / dt

        def asm(q, v, a, uu):
            return assemble_reference(self.model, q, v, a, uu)

        segs = valve_segments(self.model, node_pressures_reference(self.model, self.q))
        lsegs = limiter_segments(self.model, self.q, self.v, u)
        q_n, v_n, a_n = self.q.copy(), self.v.copy(), self.a.copy()
        lin = volume_linearization(self.model, q_n)
        ssegs = stop_segments(self.model, q_n)
        passes = [0]

        def correct(q_new, v_new, g, C, K) -> bool:
            valves = switch_valves_reference(self.model, v_n, q_new, segs, g, C)
            limiters = switch_limiters_reference(
                self.model, q_n, v_n, a_n, q_new, v_new, u, lsegs, g, C, K, passes[0]
            )
            stops = switch_stops_reference(self.model, q_n, q_new, ssegs, g, K)
            volumes = relinearize_volumes_reference(self.model, q_n, q_new, lin, g, K)
            passes[0] += 1
            return valves or limiters or stops or volumes

        q, v, a, r = newmark_step_reference(
            asm,
            self.q,
            self.v,
            self.a,
            u,
            np.zeros(self.model.n),
            self.free,
            pres,
            qp,
            vp,
            ap,
            self.settings,
            correct,
            MAX_VALVE_PASSES,
        )
        self.q[:], self.v[:], self.a[:], self.prescribed.reaction[:] = q, v, a, r
        return bool(np.all(np.isfinite(q)) and np.all(np.isfinite(v)))

    def _update_signals(self) -> None:
        pn = self.ws.pn
        node_pressures(self.groups, self.q, pn, self.qe)
        evaluate_signals(self.t, self.q, self.v, self.reaction, self.u, pn, self.spec, self.sig)
        evaluate_motor_signals(
            self.groups, self.q, self.v, self.u, self.spec, self.sig, self.le, pn
        )

    def step(self, motor_speed_rad_per_s: float, pilots_Pa: np.ndarray | None = None) -> np.ndarray:
        """Advance one step with the live inputs; returns the signal vector (a view, reused).

        ``motor_speed_rad_per_s`` is the measured motor speed in HILS-plant mode and the speed
        target the simulated inverter follows in simulation mode.
        """
        if pilots_Pa is not None:
            self.u[: len(pilots_Pa)] = pilots_Pa
        if self.drive.motor_k < 0:
            self.u[self.model.input_names.index(MOTOR_SPEED_INPUT)] = motor_speed_rad_per_s
        self._step(motor_speed_rad_per_s, self.u)
        if not self.compiled:
            self._update_signals()
        return self.sig

    def signal(self, name: str) -> float:
        return float(self.sig[self.signals.names.index(name)])

    # ------------------------------------------------------------------ offline run
    def _cycle_arrays(self) -> tuple[np.ndarray, np.ndarray, int]:
        if self.cycle is None:
            raise ValueError("this Simulation has no duty cycle")
        cols = list(self.cycle.columns)
        order = [cols.index(n) for n in self.model.input_names]
        order.append(cols.index("motor_speed_target_rad_per_s"))
        vals = np.ascontiguousarray(self.cycle.values[:, order])
        return np.ascontiguousarray(self.cycle.time_s), vals, len(order) - 1

    def run(self, duration_s: float | None = None) -> Trace:
        """Play the duty cycle from the current state (the cycle's motor speed target is the
        prescribed speed in HILS-plant mode, the inverter's reference in simulation mode)."""
        cyc_t, cyc_u, motor_col = self._cycle_arrays()
        dur = self.cycle.duration_s if duration_s is None else duration_s  # type: ignore[union-attr]
        dt = self.settings.dt_s
        n_steps = int(round(dur / dt))
        data = np.zeros((n_steps + 1, len(self.signals.names)))
        data[0] = self.sig
        if not self.compiled:
            row = np.zeros(cyc_u.shape[1])
            for n in range(n_steps):
                interp_row(cyc_t, cyc_u, self.t + dt, row)
                try:
                    self.step(row[motor_col], row[:motor_col])
                except SimulationDiverged:
                    return Trace(self.signals.names, data[: n + 1], completed=False)
                data[n + 1] = self.sig
            return Trace(self.signals.names, data)
        done = run_loop(
            self.groups,
            self.pat,
            self.state,
            self.t,
            n_steps,
            cyc_t,
            cyc_u,
            motor_col,
            self.drive,
            self.prescribed,
            self.integrator,
            self.ws,
            self.le,
            self.f,
            self.u,
            self.sig,
            self.spec,
            data[1:],
        )
        self.t += done * dt
        return Trace(self.signals.names, data[: done + 1], completed=done == n_steps)
