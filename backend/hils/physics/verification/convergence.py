"""Convergence of the Newmark solver against the Radau reference (``reference_ode.py``).

``convergence_study`` runs the reference once on a window of the duty cycle and Newmark at a list
of steps from the same initial state, and compares strokes and the shaft (load) torque (and, in
simulation mode, the motor speed) at common times. ``convergence_rows`` turns the result into
table rows (dt, max / RMS error per signal relative to the signal's range over the window,
observed order from successive max errors) for the README and ``make bench``; ``format_table``
prints them.

Same initial state for every run: the reference's state at ``t_start`` (the massless flows
re-solved), copied into each Simulation after its reset (``Simulation.set_state``), with the
massive accelerations of the Simulation that gave the state: at ``t_start = 0`` the consistent
ones of its reset (``Simulation.reset``), mid-cycle those of a fine Newmark run at ``t_start``
(``start_dt``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.cycle import Cycle
from ..model.machine import MOTOR_DOFS, Machine
from ..simulation import Simulation, Trace
from ..solver.newmark import NewmarkSettings
from .reference_ode import ReferenceODE, ReferenceStats

COMPARED = ("boom_stroke_m", "arm_stroke_m", "bucket_stroke_m", "shaft_torque_Nm")
# simulation mode: the motor follows the cycle's speed target through its inverter
COMPARED_SIMULATION = (*COMPARED, "motor_speed_rad_per_s")
DEFAULT_DTS = (0.010, 0.004, 0.002, 0.001, 0.0005)
GRID_S = 1e-3  # the reference is sampled on this grid; every compared dt is a multiple of it


def start_state(
    machine: Machine, cycle: Cycle, t_start: float, start_dt: float = 2.5e-4
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global (q, v, a) at ``t_start``: a Simulation after reset (consistent accelerations of
    the DOFs with mass), advanced by Newmark at ``start_dt`` when ``t_start > 0``."""
    sim = Simulation(machine, NewmarkSettings(start_dt), cycle=cycle)
    if t_start > 0.0:
        tr = sim.run(t_start)
        if not tr.completed:
            raise RuntimeError("Newmark diverged before the window")
    return sim.q.copy(), sim.v.copy(), sim.a.copy()


def newmark_run(
    machine: Machine,
    cycle: Cycle,
    dt: float,
    t_start: float,
    t_end: float,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    a0: np.ndarray | None = None,
) -> Trace:
    """Newmark at ``dt`` on ``[t_start, t_end]``, from ``(q0, v0, a0)`` (default: its reset)."""
    sim = Simulation(machine, NewmarkSettings(dt), cycle=cycle)
    sim.set_state(
        t_start,
        sim.q if q0 is None else q0,
        sim.v if v0 is None else v0,
        sim.a if a0 is None else a0,
    )
    return sim.run(t_end - t_start)


@dataclass
class Study:
    """Result of ``convergence_study``."""

    t_start: float
    t_end: float
    dts: list[float]
    signals: tuple[str, ...]
    ranges: dict[str, float]
    max_err: dict[float, dict[str, float]]  # dt -> signal -> max |e| / range
    rms_err: dict[float, dict[str, float]]
    reference: dict[str, np.ndarray]
    traces: dict[float, Trace]
    ref_stats: ReferenceStats
    finite: dict[float, bool] = field(default_factory=dict)

    def order(self, signal: str) -> list[float]:
        """Observed orders log(e_i / e_{i+1}) / log(dt_i / dt_{i+1}) for successive dts."""
        out = []
        for d1, d2 in zip(self.dts[:-1], self.dts[1:], strict=True):
            e1, e2 = self.max_err[d1][signal], self.max_err[d2][signal]
            out.append(math.log(e1 / e2) / math.log(d1 / d2) if e1 > 0 and e2 > 0 else math.nan)
        return out


def _errors(
    tr: Trace,
    ref: dict[str, np.ndarray],
    t_ref: np.ndarray,
    t_start: float,
    signals: tuple[str, ...],
    ranges: dict[str, float],
) -> tuple[dict[str, float], dict[str, float], bool]:
    t = tr["time_s"]
    k = np.rint((t - t_start) / GRID_S)
    on_grid = (np.abs((t - t_start) / GRID_S - k) < 1e-6) & (t > t_start + 0.5 * GRID_S)
    idx = k[on_grid].astype(np.int64)
    idx_ok = idx < len(t_ref)
    sel = np.flatnonzero(on_grid)[idx_ok]
    idx = idx[idx_ok]
    mx, rms = {}, {}
    finite = bool(tr.completed) and bool(np.all(np.isfinite(tr.data)))
    for s in signals:
        e = (tr[s][sel] - ref[s][idx]) / ranges[s]
        if not np.all(np.isfinite(e)):
            mx[s], rms[s] = math.inf, math.inf
            finite = False
            continue
        mx[s] = float(np.max(np.abs(e)))
        rms[s] = float(np.sqrt(np.mean(e * e)))
    if len(idx) == 0 or idx[-1] < len(t_ref) - 1:
        finite = False  # the run stopped early
    return mx, rms, finite


def convergence_study(
    machine: Machine,
    cycle: Cycle,
    t_start: float = 0.0,
    t_end: float | None = None,
    dts: tuple[float, ...] = DEFAULT_DTS,
    extra_dts: tuple[float, ...] = (),
    signals: tuple[str, ...] | None = None,
    rtol: float = 1e-8,
    start_dt: float = 2.5e-4,
    consistent_start: bool = True,
) -> Study:
    """Reference once, Newmark at every dt (and ``extra_dts``, not used for the order).

    ``consistent_start=False`` starts Newmark with zero accelerations instead of the
    Simulation's consistent ones, to show what an inconsistent a0 costs. ``signals`` defaults to
    ``COMPARED`` (HILS plant) or ``COMPARED_SIMULATION`` (simulation mode).

    Simulation mode: the reference's state of the q-axis circuit is ``i_oq`` (differential) and
    ``i_cq`` (algebraic); Newmark needs the rates of both charges and of the controller states.
    Mid-cycle they come from the fine Newmark run (the motor DOFs' accelerations included: zero
    would be inconsistent while the motor turns); at ``t_start = 0`` the motor is at rest.
    """
    t_end = cycle.duration_s if t_end is None else t_end
    if signals is None:
        signals = COMPARED_SIMULATION if machine.mode == "simulation" else COMPARED
    if t_start > 0.0:
        q0, v0, a_sim = start_state(machine, cycle, t_start, start_dt)
        ode = ReferenceODE(machine, cycle, t0=t_start, q0=q0, v0=v0)
    else:
        ode = ReferenceODE(machine, cycle)  # starts from its Simulation's reset
        a_sim = ode.sim.a.copy()
    q, v, _ = ode.state_at(t_start, ode.y0)  # massless flows re-solved at t_start
    # accelerations of the DOFs with mass from the Simulation (zero elsewhere, as the reference)
    a = np.zeros_like(a_sim)
    if consistent_start:
        a[ode.heavy] = a_sim[ode.heavy]
        names = machine.model.dof_names
        motor = [names.index(d) for d in MOTOR_DOFS if d in names]
        a[motor] = a_sim[motor]
    n = int(round((t_end - t_start) / GRID_S))
    t_ref = t_start + GRID_S * np.arange(n + 1)
    ref, stats = ode.solve(t_end, t_ref, rtol=rtol)
    ranges = {s: float(np.ptp(ref[s])) or 1.0 for s in signals}
    study = Study(t_start, t_end, list(dts), signals, ranges, {}, {}, ref, {}, stats)
    for dt in (*dts, *extra_dts):
        tr = newmark_run(machine, cycle, dt, t_start, t_end, q, v, a)
        mx, rms, ok = _errors(tr, ref, t_ref, t_start, signals, ranges)
        study.max_err[dt], study.rms_err[dt], study.finite[dt] = mx, rms, ok
        study.traces[dt] = tr
    return study


def convergence_rows(study: Study) -> list[dict[str, float | str]]:
    """One row per dt: ``dt_ms``, ``<signal> max %``, ``<signal> rms %``, ``<signal> order``
    (order from the previous, larger dt of the ordered list; blank for the first and extras)."""
    rows: list[dict[str, float | str]] = []
    prev: float | None = None
    for dt in sorted(study.max_err, reverse=True):
        row: dict[str, float | str] = {"dt_ms": dt * 1e3}
        for s in study.signals:
            row[f"{s} max %"] = 100.0 * study.max_err[dt][s]
            row[f"{s} rms %"] = 100.0 * study.rms_err[dt][s]
            if prev is not None and dt in study.dts and prev in study.dts:
                e1, e2 = study.max_err[prev][s], study.max_err[dt][s]
                row[f"{s} order"] = (
                    math.log(e1 / e2) / math.log(prev / dt)
                    if e1 > 0 and e2 > 0 and math.isfinite(e1)
                    else math.nan
                )
            else:
                row[f"{s} order"] = ""
        rows.append(row)
        if dt in study.dts:
            prev = dt
    return rows


def _short(signal: str) -> str:
    return (
        signal.replace("_stroke_m", "")
        .replace("shaft_torque_Nm", "torque")
        .replace("motor_speed_rad_per_s", "motor speed")
    )


def format_table(study: Study) -> str:
    """The rows as a Markdown table (max % | rms % | order per signal)."""
    head = ["dt [ms]"]
    for s in study.signals:
        head += [f"{_short(s)} max %", f"{_short(s)} rms %", f"{_short(s)} order"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in convergence_rows(study):
        cells = [f"{row['dt_ms']:g}"]
        for s in study.signals:
            o = row[f"{s} order"]
            cells += [
                f"{row[f'{s} max %']:.3g}",
                f"{row[f'{s} rms %']:.3g}",
                f"{o:.2f}" if isinstance(o, float) else o,
            ]
        lines.append("| " + " | ".join(cells) + " |")
    st = study.ref_stats
    lines.append("")
    lines.append(
        f"Window {study.t_start:g}-{study.t_end:g} s; errors relative to each signal's "
        f"range over the window. Reference: Radau, {st.wall_s:.1f} s wall, "
        f"{st.n_rhs} rhs calls, {st.n_jac} Jacobians, {st.n_lu} LU; Newton "
        f"{st.newton_mean:.2f} iterations per call (max {st.newton_max})."
    )
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - manual study
    import sys

    from .cycle import load_cycle
    from .machine import load_machine

    t0 = float(sys.argv[1]) if len(sys.argv) > 1 else 0.0
    t1 = float(sys.argv[2]) if len(sys.argv) > 2 else 16.0
    mode = sys.argv[3] if len(sys.argv) > 3 else "hils-plant"
    st = convergence_study(
        load_machine("excavator-20t", mode=mode),
        load_cycle("digging-90deg"),
        t0,
        t1,
        extra_dts=(0.015,),
    )
    print(format_table(st))
