"""Solver peers in HILS mode, side by side with the Newmark step (``make bench``).

One model, one window, one set of inputs for every row: the full 20 t machine with the motor
speed prescribed from the digging cycle's target and the pilots from the cycle, on the window
``WINDOW`` (digging and the start of the swing), every method advanced exactly 1 ms per call.

* Newmark: ``Simulation.step`` (compiled), from the state below via ``Simulation.set_state``.
* SUNDIALS CVODE (scikit-sundae, BDF, dense LU): one ``init_step`` at the window start, then
  ``step(t_n+1, tstop=t_n+1)`` per 1 ms; the rhs and Jacobian are the numba kernels of the
  first-order form (``reference_rhs.rhs`` / ``jac``: the massless branch flows are solved by a
  Newton iteration inside every rhs call). The inputs reach the rhs through CVODE's
  ``userdata``: a 2-sample table ``[t_n, t_n+1]`` rewritten before each step.
* scipy ``solve_ivp`` Radau / BDF restarted every 1 ms from the last state (same rhs, Jacobian
  and per-step table), and, as offline rows, run once over the whole window with output every
  1 ms (``ReferenceODE.solve``, inputs read from the cycle).

Inputs ("interp"): pilots and motor speed linear between the samples at t_n and t_n+1 (the
Newmark step gets the same two samples: its prescribed motor angle is the trapezoid of the
speeds). The cycle is sampled every 10 ms on a grid the 1 ms steps hit, so this is exactly the
reference's continuous input. "held": pilots and motor speed held at the t_n+1 sample over the
step (zero-order hold; Newmark's pilots are also the t_n+1 sample).

Start state: as ``convergence.convergence_study``: Newmark at 0.25 ms from the reset to the
window start, massless flows re-solved (``ReferenceODE.state_at``), Newmark's accelerations of
the DOFs with mass. The reference is the convergence study's own (Radau, rtol 1e-8 over the
same window and start state), computed once per run; its table is printed too.

Per-step cost = the solver call plus the outputs a HILS step must return (strokes, shaft torque:
for the ODE peers a ``full_state`` + ``reactions`` call, a few us). Timed with the garbage
collector off, as the real-time worker runs. Errors: max over the window of
``|x - x_ref| / range(x_ref)`` at every 1 ms sample, the worst of the three strokes, and the
shaft torque.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from hils.physics.model.cycle import Cycle, load_cycle
from hils.physics.model.machine import Machine, load_machine
from hils.physics.simulation import Simulation, _interp_row
from hils.physics.solver.bound_call import BoundCall
from hils.physics.solver.newmark import NewmarkSettings
from hils.physics.verification import reference_rhs as kr
from hils.physics.verification.convergence import (
    COMPARED,
    Study,
    convergence_study,
    format_table,
    start_state,
)
from hils.physics.verification.reference_ode import ReferenceODE

DT = 1e-3
WINDOW = (4.5, 6.5)  # [s] of the digging cycle: end of digging, lift and swing start
STROKES = COMPARED[:3]
TORQUE = "shaft_torque_Nm"
START_DT = 2.5e-4  # Newmark step of the run to the window start (as convergence_study)
# CVODE rows. rtol is relative to |y|: strokes are ~1 m while the bucket moves 2 mm in the
# window, so rtol 1e-3 is far coarser than Newmark at 1 ms; 1e-7 gives errors comparable to it.
CVODE_RTOLS = (1e-3, 1e-5, 1e-7, 1e-8)
CVODE_MATCH_RTOL = 1e-7


@dataclass
class Bench:
    """Everything shared by the rows of one run."""

    machine: Machine
    cycle: Cycle
    t0: float
    n: int  # steps in the window
    q0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    rows: np.ndarray  # (n + 1, ncol) cycle row [pilots..., motor speed] at t0 + k DT
    motor_col: int
    study: Study
    ref: dict[str, np.ndarray]  # reference signals at t0 + k DT, k = 0..n
    ranges: dict[str, float]
    study_wall_s: float


@dataclass
class Result:
    method: str
    settings: str
    us: np.ndarray | None  # per-step wall times [us] (None for offline rows)
    ms_per_s: float  # wall ms per simulated second
    stroke_err: float  # max relative error [-]
    torque_err: float
    note: str = ""


def setup(t0: float = WINDOW[0], t1: float = WINDOW[1]) -> Bench:
    m = load_machine("excavator-20t")
    c = load_cycle("digging-90deg")
    w0 = time.perf_counter()
    study = convergence_study(m, c, t0, t1, rtol=1e-8, start_dt=START_DT)
    wall = time.perf_counter() - w0
    q0, v0, a_sim = start_state(m, c, t0, START_DT)
    ode = ReferenceODE(m, c, t0=t0, q0=q0, v0=v0)
    q, v, _ = ode.state_at(t0, ode.y0)
    a = np.zeros_like(a_sim)
    a[ode.heavy] = a_sim[ode.heavy]
    n = int(round((t1 - t0) / DT))
    rows = np.zeros((n + 1, ode.cyc_u.shape[1]))
    for k in range(n + 1):
        _interp_row(ode.cyc_t, ode.cyc_u, t0 + k * DT, rows[k])
    ref = study.reference
    return Bench(m, c, t0, n, q, v, a, rows, ode.motor_col, study, ref, study.ranges, wall)


def errors(b: Bench, strokes: np.ndarray, torque: np.ndarray) -> tuple[float, float]:
    """Max relative errors of samples k = 1..n (strokes (n, 3), torque (n,))."""
    es = 0.0
    for j, s in enumerate(STROKES):
        e = np.abs(strokes[:, j] - b.ref[s][1 : b.n + 1]) / b.ranges[s]
        es = max(es, float(np.max(e)) if np.all(np.isfinite(e)) else np.inf)
    et = np.abs(torque - b.ref[TORQUE][1 : b.n + 1]) / b.ranges[TORQUE]
    return es, float(np.max(et)) if np.all(np.isfinite(et)) else np.inf


@contextmanager
def gc_off() -> Iterator[None]:
    """Garbage collector off while timing (as the real-time worker runs)."""
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


CLOCK = time.perf_counter_ns


# ---------------------------------------------------------------------------------- Newmark
def _newmark_pass(b: Bench, out: np.ndarray, strokes: np.ndarray, torque: np.ndarray) -> None:
    sim = Simulation(b.machine, NewmarkSettings(DT), cycle=b.cycle)
    sim.set_state(b.t0, b.q0, b.v0, b.a0)
    names = sim.signal_names
    js = [names.index(s) for s in STROKES]
    jt = names.index(TORQUE)
    pil = np.ascontiguousarray(b.rows[:, : b.motor_col])
    spd = np.ascontiguousarray(b.rows[:, b.motor_col])
    with gc_off():
        for k in range(b.n):
            c0 = CLOCK()
            sig = sim.step(spd[k + 1], pil[k + 1])
            out[k] = CLOCK() - c0
            strokes[k] = sig[js]
            torque[k] = sig[jt]


def newmark(b: Bench, reps: int) -> Result:
    ns = np.zeros((reps, b.n))
    strokes = np.zeros((b.n, 3))
    torque = np.zeros(b.n)
    for r in range(reps):
        _newmark_pass(b, ns[r], strokes, torque)
    us = ns.ravel() / 1e3
    es, et = errors(b, strokes, torque)
    return Result("Newmark (this solver)", "dt 1 ms, beta 1/4, compiled", us, us.mean(), es, et)


# ------------------------------------------------------------------ first-order form, per step
class StepODE:
    """``ReferenceODE`` with the inputs of one step in a 2-sample table rewritten per step."""

    def __init__(self, b: Bench, mode: str) -> None:
        self.b = b
        self.mode = mode
        self.ode = ode = ReferenceODE(b.machine, b.cycle, t0=b.t0, q0=b.q0, v0=b.v0)
        ode.state_at(b.t0, ode.y0)
        self.tt = np.zeros(2)
        self.uu = np.zeros((2, ode.cyc_u.shape[1]))
        self.cum = np.zeros(2)
        self.theta = float(b.q0[ode.motor_i])  # motor angle at the step start
        self.base = ode.problem()._replace(cyc_t=self.tt, cyc_u=self.uu, motor_cum=self.cum)
        self.pb = self.base._replace(theta_ref=self.theta)
        # the kernels bound to the problem's types once (bound_call: no per-call dispatch)
        y0 = ode.y0
        self.rhs = BoundCall(kr.rhs, 0.0, y0, self.pb)
        self.jac = BoundCall(kr.jac, 0.0, y0, self.pb)
        self.full_state = BoundCall(kr.full_state, 0.0, y0, self.pb)
        mi = ode.model
        self.ix = np.array([mi.index(f"xi_{s.split('_')[0]}") for s in STROKES], dtype=np.int64)
        self.kt = list(ode.pres).index(mi.index("theta_m"))

    def set_step(self, k: int) -> None:
        """Inputs of step k -> k+1 (samples k and k+1 of the bench's rows)."""
        b, mc = self.b, self.b.motor_col
        t = b.t0 + k * DT
        self.tt[0], self.tt[1] = t, b.t0 + (k + 1) * DT
        if self.mode == "held":
            self.uu[0] = b.rows[k + 1]
        else:
            self.uu[0] = b.rows[k]
        self.uu[1] = b.rows[k + 1]
        # angle = theta_ref + cum-based integral from tt[0]; theta_ref := angle at the step start
        self.cum[0] = 0.0
        self.cum[1] = 0.5 * DT * (self.uu[0, mc] + self.uu[1, mc])
        self.pb = self.base._replace(theta_ref=self.theta)

    def end_step(self) -> None:
        self.theta += self.cum[1]

    def outputs(self, t: float, y: np.ndarray, strokes: np.ndarray) -> float:
        """Strokes into ``strokes``; returns the shaft torque (the reaction on theta_m)."""
        o = self.ode
        self.full_state(float(t), np.ascontiguousarray(y, dtype=np.float64), self.pb)
        kr.reactions(
            t,
            o.groups,
            o.q,
            o.v,
            o.a,
            o.u,
            o.ws,
            o.le,
            o.pres,
            o.cyc_t,
            o.cyc_u,
            o.motor_col,
            o.motor_i,
            o.reaction,
        )
        strokes[:] = o.q[self.ix]
        return float(o.reaction[self.kt])


def _check_outputs(b: Bench) -> None:
    """The peers' output path gives the Simulation's signals (``ReferenceODE.signals_at``)."""
    p = StepODE(b, "interp")
    p.set_step(0)
    s = np.zeros(3)
    tq = p.outputs(b.t0, p.ode.y0, s)
    sig = p.ode.signals_at(b.t0, p.ode.y0)
    names = p.ode.names
    assert abs(tq - sig[names.index(TORQUE)]) <= 1e-9 * max(1.0, abs(tq)), (tq, sig)
    assert np.allclose(s, [sig[names.index(n)] for n in STROKES], rtol=0, atol=1e-12)


def _rhsfn(t: float, y: np.ndarray, yp: np.ndarray, ud: StepODE) -> None:
    yp[:] = ud.rhs(float(t), np.ascontiguousarray(y, dtype=np.float64), ud.pb)


def _jacfn(t: float, y: np.ndarray, yp: np.ndarray, JJ: np.ndarray, ud: StepODE) -> None:
    JJ[:, :] = ud.jac(float(t), np.ascontiguousarray(y, dtype=np.float64), ud.pb)


def _cvode_pass(
    b: Bench,
    rtol: float,
    mode: str,
    out: np.ndarray,
    t_out: np.ndarray,
    strokes: np.ndarray,
    torque: np.ndarray,
) -> tuple[int, int]:
    """One pass over the first ``len(out)`` steps; returns CVODE's (nfev, njev)."""
    from sksundae.cvode import CVODE

    p = StepODE(b, mode)
    p.set_step(0)
    solver = CVODE(
        _rhsfn,
        userdata=p,
        jacfn=_jacfn,
        method="BDF",
        linsolver="dense",
        rtol=rtol,
        atol=p.ode.default_atol(),
        max_num_steps=100000,
    )
    res = solver.init_step(b.t0, p.ode.y0)
    row = np.zeros(3)
    with gc_off():
        for k in range(len(out)):
            c0 = CLOCK()
            p.set_step(k)
            t1 = p.tt[1]
            res = solver.step(t1, tstop=t1)
            c1 = CLOCK()
            tq = p.outputs(t1, res.y, row)
            out[k] = CLOCK() - c0
            t_out[k] = CLOCK() - c1
            if not res.success:
                raise RuntimeError(f"CVODE at t = {t1}: {res.message}")
            p.end_step()
            strokes[k] = row
            torque[k] = tq
    return int(res.nfev), int(res.njev)  # cumulative since init_step


def cvode(b: Bench, rtol: float, mode: str, reps: int, n: int | None = None) -> Result:
    n = b.n if n is None else n
    ns = np.zeros((reps, n))
    t_out = np.zeros(n)
    strokes = np.zeros((n, 3))
    torque = np.zeros(n)
    nfev = njev = 0
    for r in range(reps):
        nfev, njev = _cvode_pass(b, rtol, mode, ns[r], t_out, strokes, torque)
    us = ns.ravel() / 1e3
    es, et = errors(b, strokes, torque) if n == b.n else (np.nan, np.nan)
    return Result(
        "CVODE (scikit-sundae), step(tstop)",
        f"BDF, rtol {rtol:g}, inputs {mode}",
        us,
        us.mean(),
        es,
        et,
        f"{nfev / n:.1f} rhs, {njev / n:.2f} jac per step; outputs {np.median(t_out) / 1e3:.0f} us",
    )


def scipy_restarted(b: Bench, method: str, rtol: float, mode: str = "interp") -> Result:
    p = StepODE(b, mode)

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        return p.rhs(float(t), np.ascontiguousarray(y, dtype=np.float64), p.pb)

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        return p.jac(float(t), np.ascontiguousarray(y, dtype=np.float64), p.pb)

    atol = p.ode.default_atol()
    y = p.ode.y0.copy()
    strokes = np.zeros((b.n, 3))
    torque = np.zeros(b.n)
    nfev = 0
    row = np.zeros(3)
    ns = np.zeros(b.n)
    t_out = np.zeros(b.n)
    with gc_off():
        for k in range(b.n):
            c0 = CLOCK()
            p.set_step(k)
            t0, t1 = p.tt[0], p.tt[1]
            res = solve_ivp(fun, (t0, t1), y, method=method, jac=jac, rtol=rtol, atol=atol)
            y = res.y[:, -1].copy()
            c1 = CLOCK()
            tq = p.outputs(t1, y, row)
            ns[k] = CLOCK() - c0
            t_out[k] = CLOCK() - c1
            if not res.success:
                raise RuntimeError(f"solve_ivp {method} at t = {t1}: {res.message}")
            p.end_step()
            nfev += res.nfev
            strokes[k] = row
            torque[k] = tq
    us = ns / 1e3
    es, et = errors(b, strokes, torque)
    return Result(
        f"scipy solve_ivp {method}, restarted every 1 ms",
        f"rtol {rtol:g}, inputs {mode}",
        us,
        us.mean(),
        es,
        et,
        f"{nfev / b.n:.1f} rhs per step; outputs {np.median(t_out) / 1e3:.0f} us",
    )


def scipy_continuous(b: Bench, method: str, rtol: float) -> Result:
    ode = ReferenceODE(b.machine, b.cycle, t0=b.t0, q0=b.q0, v0=b.v0)
    t1 = b.t0 + b.n * DT
    t_eval = b.t0 + DT * np.arange(b.n + 1)
    out, st = ode.solve(t1, t_eval, rtol=rtol, method=method)
    strokes = np.stack([out[s][1:] for s in STROKES], axis=1)
    es, et = errors(b, strokes, out[TORQUE][1:])
    return Result(
        f"scipy solve_ivp {method}, one run, output every 1 ms",
        f"rtol {rtol:g}, inputs continuous (offline)",
        None,
        st.wall_s * 1e3 / (b.n * DT),
        es,
        et,
        f"{st.n_rhs / b.n:.1f} rhs per ms",
    )


def _warm_up(b: Bench, have_cvode: bool) -> None:
    """Compile what the rows call (the Simulation's step, the kernels' specializations for
    CVODE's read-only arrays) off the clock."""
    sim = Simulation(b.machine, NewmarkSettings(DT), cycle=b.cycle)
    sim.set_state(b.t0, b.q0, b.v0, b.a0)
    for k in range(5):
        sim.step(b.rows[k + 1, b.motor_col], b.rows[k + 1, : b.motor_col])
    if have_cvode:
        cvode(b, 1e-3, "interp", 1, n=5)


def run(quick: bool = False) -> tuple[Bench, list[Result], list[str]]:
    notes: list[str] = []
    b = setup()
    _check_outputs(b)
    try:
        import sksundae  # noqa: F401

        have_cvode = True
    except ImportError:
        have_cvode = False
        notes.append("scikit-sundae not installed (optional group 'bench'): no CVODE rows")
    _warm_up(b, have_cvode)
    res = [newmark(b, 2 if quick else 5)]
    if have_cvode:
        for rtol in CVODE_RTOLS:
            res.append(cvode(b, rtol, "interp", 1 if quick else 3))
        res.append(cvode(b, CVODE_MATCH_RTOL, "held", 1))
    for method, rtol in (("Radau", 1e-3), ("BDF", 1e-3), ("BDF", 1e-7), ("Radau", 1e-7)):
        if quick and rtol < 1e-3:
            continue
        res.append(scipy_restarted(b, method, rtol))
    for method in ("Radau", "BDF"):
        for rtol in (1e-5, 1e-7):
            res.append(scipy_continuous(b, method, rtol))
    return b, res, notes


def rows(res: list[Result]) -> list[list[str]]:
    base = res[0].ms_per_s
    out = []
    for r in res:
        med = f"{np.median(r.us):.1f}" if r.us is not None else "-"
        p99 = f"{np.percentile(r.us, 99):.1f}" if r.us is not None else "-"
        out.append(
            [
                r.method,
                r.settings,
                med,
                p99,
                f"{r.ms_per_s:.1f}",
                f"{100 * r.stroke_err:.3g}",
                f"{100 * r.torque_err:.3g}",
                f"{r.ms_per_s / base:.1f}",
                r.note,
            ]
        )
    return out


HEADER = [
    "method",
    "settings",
    "median us/step",
    "p99 us/step",
    "ms per simulated s",
    "max stroke error %",
    "max torque error %",
    "cost ratio",
    "solver work",
]


def print_section(table: Callable[[str, list[str], list[list[str]]], None], quick: bool) -> None:
    w0 = time.perf_counter()
    b, res, notes = run(quick)
    n_new = len(res[0].us) if res[0].us is not None else 0
    table(
        f"Solver peers in HILS mode: full 20 t machine, motor speed prescribed, window "
        f"{WINDOW[0]:g}-{WINDOW[1]:g} s of the digging cycle ({b.n} steps of 1 ms; Newmark "
        f"timed over {n_new} steps). Cost ratio = ms per simulated s / Newmark's",
        HEADER,
        rows(res),
    )
    print(
        "Errors: max over the window of |x - x_ref| / range(x_ref) at every 1 ms sample "
        "(strokes: worst of boom/arm/bucket). Reference: Radau rtol 1e-8 on the same window "
        f"and start state ({b.study.ref_stats.wall_s:.1f} s). Inputs 'interp': linear between "
        "the 1 ms samples (= the cycle); 'held': held at the t_n+1 sample. Per-step cost "
        "includes the outputs (strokes, shaft torque); GC off while timing."
    )
    for n in notes:
        print(n)
    print(
        f"\nNewmark convergence on the same window (convergence_study, "
        f"{b.study_wall_s:.1f} s incl. the reference)"
    )
    print(format_table(b.study))
    print(f"(peer section: {time.perf_counter() - w0:.0f} s)")


if __name__ == "__main__":
    import argparse

    from tests.benchmarks.run_all import table

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    print_section(table, ap.parse_args().quick)
