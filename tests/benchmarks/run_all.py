"""``make bench``: speed of the solver, printed as tables of medians and ratios in one run.

Timings on a shared 2-core machine are noisy: every figure is a median (with p99) of many
repetitions measured in this same run, and ratios are taken between rows of the same run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hils.physics.model.cycle import load_cycle
from hils.physics.model.machine import load_machine
from hils.physics.simulation import Simulation
from hils.physics.solver.newmark import NewmarkSettings


def table(title: str, header: list[str], rows: list[list[str]]) -> None:
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("| " + " | ".join(h.ljust(w[i]) for i, h in enumerate(header)) + " |")
    print("|" + "|".join("-" * (x + 2) for x in w) + "|")
    for r in rows:
        print("| " + " | ".join(c.ljust(w[i]) for i, c in enumerate(r)) + " |")


def hils_step_times(dt_s: float, n_steps: int, compiled: bool = True) -> np.ndarray:
    """Wall time [us] of each ``Simulation.step`` call fed with the cycle's inputs (HILS mode:
    the motor speed is an input, as the bench's resolver would give it)."""
    m = load_machine("excavator-20t")
    c = load_cycle("digging-90deg")
    sim = Simulation(m, NewmarkSettings(dt_s), cycle=c, compiled=compiled)
    cols = [c.columns.index(n) for n in m.model.input_names]
    mc = c.columns.index("motor_speed_target_rad_per_s")
    t_in = np.arange(1, n_steps + 1) * dt_s
    rows = np.array([c.at(t % c.duration_s) for t in t_in])
    u = np.ascontiguousarray(rows[:, cols])
    w = np.ascontiguousarray(rows[:, mc])
    out = np.empty(n_steps)
    clock = time.perf_counter_ns
    for k in range(n_steps):
        t0 = clock()
        sim.step(w[k], u[k])
        out[k] = clock() - t0
    return out / 1e3


def offline_wall(dt_s: float, repeats: int) -> float:
    """Median wall time [s] of one whole 16 s cycle run offline (compiled loop)."""
    m = load_machine("excavator-20t")
    c = load_cycle("digging-90deg")
    walls = []
    for _ in range(repeats):
        sim = Simulation(m, NewmarkSettings(dt_s), cycle=c)
        t0 = time.perf_counter()
        tr = sim.run()
        walls.append(time.perf_counter() - t0)
        assert tr.completed
    return float(np.median(walls))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args()
    n = 4000 if args.quick else 16000
    hils_step_times(1e-3, 200)  # warm-up: load the numba cache
    s = hils_step_times(1e-3, n)[100:]
    ref = hils_step_times(1e-3, 300 if args.quick else 1000, compiled=False)[20:]
    rows = []
    for name, x in (
        ("compiled (numba), Simulation.step", s),
        ("reference (numpy), Simulation.step", ref),
    ):
        rows.append(
            [
                name,
                f"{np.median(x):.1f}",
                f"{np.percentile(x, 99):.1f}",
                f"{x.max():.0f}",
                f"{1000.0 / np.mean(x):.0f}x",
                f"{np.median(x) / np.median(s):.1f}",
            ]
        )
    table(
        "HILS step, full model, motor speed prescribed, dt = 1 ms "
        f"({len(s)} steps of the digging cycle)",
        ["path", "median us", "p99 us", "max us", "real time at 1 ms", "ratio to compiled"],
        rows,
    )
    rows = []
    for dt in (1e-3, 2e-3, 1e-2):
        w = offline_wall(dt, 3 if args.quick else 5)
        steps = 16.0 / dt
        rows.append(
            [
                f"{dt * 1e3:g} ms",
                f"{w * 1e3 / 16.0:.1f}",
                f"{16.0 / w:.0f}x",
                f"{w / steps * 1e6:.1f}",
            ]
        )
    table(
        "Offline simulation of the 16 s digging cycle (compiled loop, signals recorded)",
        ["dt", "wall ms per simulated s", "real-time factor", "us per step"],
        rows,
    )

    schemes_section(args.quick)
    simulation_mode_section(args.quick)

    from tests.benchmarks import sequence_bench  # a test campaign offline, its verdict

    sequence_bench.print_section(table, args.quick)

    from tests.benchmarks import study_bench  # studies on Dask: per point vs the bare run

    study_bench.print_section(table, args.quick)

    from tests.benchmarks import peers  # solver peers (CVODE, scipy) and the convergence table

    peers.print_section(table, args.quick)

    from tests.benchmarks import realtime_bench  # the 1 kHz loop against the virtual bench

    realtime_bench.print_section(table, args.quick)

    from tests.benchmarks import frontend_bench  # the console in headless Chromium

    frontend_bench.print_section(table, args.quick)

    from tests.benchmarks import login_bench  # logins under a flood: hashing bound, throttle

    login_bench.print_section(table, args.quick)

    from tests.benchmarks import cold_start_bench  # fresh clone to the first live sample

    cold_start_bench.print_section(table, args.quick)

    from tests.benchmarks import soak_bench  # the acceptance soak: 10 min at 1 kHz, host loaded

    soak_bench.print_section(table, args.quick)


def schemes_section(quick: bool) -> None:
    """Monolithic vs the co-simulation baseline over the whole cycle: cost per simulated second
    at the accuracy each reaches (errors against monolithic Newmark at 0.05 ms, the stability
    study's reference)."""
    from hils.physics.verification.study import run_scheme, stability_study

    m = load_machine("excavator-20t")
    c = load_cycle("digging-90deg")
    dur = 6.0 if quick else 16.0
    for scheme in ("monolithic", "cosim"):  # warm-up: load (or compile) the numba code first
        run_scheme(m, c, scheme, 1e-3, 0.01)
    st = stability_study(m, c, {"monolithic": (1e-3, 1e-2), "cosim": (1e-4, 1e-3)}, dur)
    base = st.result("monolithic", 1e-3).wall_s / dur
    rows = []
    for r in st.results:
        per_s = r.wall_s / r.t_end if r.t_end > 0 else float("nan")
        rows.append(
            [
                r.scheme,
                f"{r.dt * 1e3:g} ms",
                "diverged" if r.diverged else f"{100 * r.worst:.3g}",
                f"{per_s * 1e3:.1f}",
                f"{per_s / base:.1f}",
            ]
        )
    table(
        f"Schemes over {dur:g} s of the cycle (HILS plant): worst max error of strokes and "
        "shaft torque vs monolithic 0.05 ms",
        [
            "scheme",
            "dt",
            "worst max error %",
            "wall ms per simulated s",
            "cost ratio to monolithic 1 ms",
        ],
        rows,
    )


def simulation_mode_section(quick: bool) -> None:
    """The verification model (motor and inverter simulated) offline."""
    m = load_machine("excavator-20t", mode="simulation")
    c = load_cycle("digging-90deg")
    rows = []
    for dt in (1e-3, 1e-2):
        walls = []
        for _ in range(2 if quick else 3):
            sim = Simulation(m, NewmarkSettings(dt), cycle=c)
            t0 = time.perf_counter()
            tr = sim.run()
            walls.append(time.perf_counter() - t0)
        w = float(np.median(walls))
        rows.append(
            [
                f"{dt * 1e3:g} ms",
                "yes" if tr.completed else "no",
                f"{w * 1e3 / 16.0:.1f}",
                f"{16.0 / w:.0f}x",
                f"{w / (16.0 / dt) * 1e6:.1f}",
            ]
        )
    table(
        "Simulation mode (PMSM + inverter loops in the same equation), 16 s cycle",
        ["dt", "completed", "wall ms per simulated s", "real-time factor", "us per step"],
        rows,
    )


if __name__ == "__main__":
    main()
