"""Studies on Dask (``make bench``): what a point costs on a cluster against the bare run.

Rows, each measured in this one run:

* the bare run: a ``Simulation`` of the 16 s digging cycle (excavator-20t, simulation mode)
  built and run (``bare_run_s``), median of repeats, at 10 ms and 1 ms: the peer every study
  row is compared with, measured here and in the cluster's workers themselves (all of them at
  once, just before the study: the same processes and host load as the points; the overheads
  are against this one);
* a study of the demo campaign at that step (LHS over the reducer stiffness and the payload,
  ``cycle.time_scale`` left at 1 so every point is the bare run's work) on a ``LocalCluster``
  of 1 and of 2 worker processes: points per minute from the first task sent to the last
  result stored (the cluster's start and the workers' kernel loading are a fixed cost, shown
  apart), the per-point overhead against the bare run (``wall x workers / points - bare``),
  split into the point's own extras (machine and cycle loaded, figures, trace: the point's
  ``wall_s`` minus the bare run) and the rest (Dask, storing: the workers' share of time in
  points says how much of the wall Dask leaves idle), and the parallel efficiency (2-worker
  throughput over twice the 1-worker one; beside it, how much slower the bare run is on both
  workers at once than on one: what the host's cores, not Dask, cost);
* a 1,000-point LHS study at 10 ms on 2 workers, wall time from nothing (cluster start,
  kernels, points, results stored).

Goals (issue 16): per-point overhead <= 5 % of the bare run at 1 ms, parallel efficiency
>= 90 % on 2 workers, the 1,000-point study < 2 min. On a 2-core host the client, scheduler and
both workers share the two cores, so the 2-worker rows measure the host as much as Dask.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hils.physics.model.cycle import load_cycle
from hils.physics.model.machine import default_models_dir, load_machine
from hils.physics.simulation import Simulation
from hils.physics.solver.newmark import NewmarkSettings
from hils.realtime.campaign import Campaign, load_campaign
from hils.studies.cluster import dask_client
from hils.studies.executor import StudyRunner
from hils.studies.study_spec import Study, parse_study

GOAL_OVERHEAD = 0.05
GOAL_EFFICIENCY = 0.90
GOAL_1000_S = 120.0


def campaign(dt_s: float) -> Campaign:
    c = load_campaign(default_models_dir() / "campaigns" / "demo-simulation.toml")
    return dataclasses.replace(c, dt_s=dt_s)


def study(n: int) -> Study:
    return parse_study(
        {
            "study": {"name": f"bench-{n}", "campaign": "demo-simulation"},
            "space": {"design": "lhs", "samples": n, "seed": 1},
            "parameters": [
                {"key": "reducer.torsional_stiffness_N_m_per_rad", "min": 2.5e7, "max": 1e8,
                 "scale": "log"},
                {"key": "linkage.bucket.payload_mass_kg", "min": 0.0, "max": 1440.0},
            ],
        }
    )  # fmt: skip


def bare_run_s(dt_s: float, repeats: int) -> float:
    """Median wall time of a ``Simulation`` of the whole cycle, built (its pre-roll to the
    initial equilibrium: 300 steps, part of every run) and run, the machine and cycle loaded
    once: what a point costs without the study (no model files read, no figures, no Dask)."""
    m = load_machine("excavator-20t", mode="simulation")
    c = load_cycle("digging-90deg")
    Simulation(m, NewmarkSettings(dt_s), cycle=c).run(0.05)  # the kernels loaded
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        assert Simulation(m, NewmarkSettings(dt_s), cycle=c).run().completed
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def point_vs_bare(dt_s: float, pairs: int) -> float:
    """Median ratio of ``run_point`` (model files read, figures) to the bare run, the two
    interleaved in this process: a shared host's load drifts, a pair's ratio hardly does."""
    from hils.studies.point_run import run_point

    s, c = study(2), campaign(dt_s)
    values = {"reducer.torsional_stiffness_N_m_per_rad": 5e7, "linkage.bucket.payload_mass_kg": 0.0}
    run_point(s, c, 0, values)
    ratios = []
    for _ in range(pairs):
        b = bare_run_s(dt_s, 1)
        t0 = time.perf_counter()
        assert run_point(s, c, 0, values)["status"] == "ok"
        ratios.append((time.perf_counter() - t0) / b)
    return statistics.median(ratios)


@dataclasses.dataclass
class StudyTiming:
    points: int
    workers: int
    wall_s: float  # first task sent to last result stored
    start_s: float  # kernels loaded on the workers (the cluster's start not included)
    point_wall_s: float  # median of the points' own wall_s
    point_sum_s: float  # the points' own wall_s, summed
    failed: int

    @property
    def per_min(self) -> float:
        return 60.0 * self.points / self.wall_s


def time_study(client: Any, s: Study, c: Campaign) -> StudyTiming:
    walls: list[float] = []
    stages: list[float] = []
    with tempfile.TemporaryDirectory(prefix="hils-study-bench-") as tmp:
        runner = StudyRunner(
            s,
            c,
            Path(tmp),
            on_batch=lambda rs: walls.extend(r["wall_s"] for r in rs),
            on_stage=lambda _text: stages.append(time.perf_counter()),
        )
        out = runner.run(client)
    assert out.state == "completed", out.error
    return StudyTiming(
        points=out.progress.done,
        workers=out.progress.workers,
        wall_s=out.progress.elapsed_s,
        start_s=stages[1] - stages[0],
        point_wall_s=statistics.median(walls),
        point_sum_s=sum(walls),
        failed=out.progress.failed,
    )


def busy(t: StudyTiming) -> float:
    """The workers' share of the wall spent inside points (the rest: Dask, storing, idle)."""
    return t.point_sum_s / (t.wall_s * t.workers)


def _pct(x: float) -> str:
    return f"{100.0 * x:+.1f} %"


def print_section(table: Callable[[str, list[str], list[list[str]]], None], quick: bool) -> None:
    steps = {0.01: 32 if quick else 64, 0.001: 8 if quick else 16}  # points per study
    load_before = os.getloadavg()[0]
    bare = {dt: bare_run_s(dt, 3 if quick else (9 if dt > 0.005 else 5)) for dt in steps}
    timings: dict[tuple[float, int], StudyTiming] = {}
    cluster_start: dict[int, float] = {}
    in_worker: dict[tuple[float, int], float] = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        with dask_client(workers=workers) as client:
            cluster_start[workers] = time.perf_counter() - t0
            for dt, n in steps.items():
                # the bare run in the workers themselves, all at once, just before the study:
                # the same processes and the same host load as the points
                reps = 3 if quick or dt < 0.005 else 7
                fs = client.map(bare_run_s, [dt] * workers, [reps] * workers, pure=False)
                in_worker[dt, workers] = statistics.median(client.gather(fs))
                timings[dt, workers] = time_study(client, study(n), campaign(dt))
    rows = []
    for dt in steps:
        b = bare[dt]
        one, two = timings[dt, 1], timings[dt, 2]
        eff = two.per_min / (2.0 * one.per_min)
        for t in (one, two):
            wb = in_worker[dt, t.workers]
            per_point = t.wall_s * t.workers / t.points
            rows.append(
                [f"{dt * 1e3:g} ms", str(t.workers), str(t.points), f"{b:.3f}", f"{wb:.3f}",
                 f"{t.point_wall_s:.3f}", f"{per_point:.3f}", f"{t.per_min:.0f}",
                 _pct(per_point / wb - 1.0), _pct(t.point_sum_s / t.points / wb - 1.0),
                 _pct((per_point - t.point_sum_s / t.points) / wb),
                 f"{100 * t.point_sum_s / (t.wall_s * t.workers):.1f} %",
                 f"{100 * eff:.0f} %" if t.workers == 2 else "-", str(t.failed)]
            )  # fmt: skip
    table(
        "Studies on Dask: the 16 s digging cycle per point vs the bare Simulation.run "
        "(LocalCluster, 1 thread per worker; medians; overheads against the bare run in the "
        "workers)",
        ["dt", "workers", "points", "bare s (here)", "bare s (in workers)", "point wall s",
         "wall x workers / point s", "points/min", "overhead vs bare", "of it: in the point",
         "of it: Dask + store", "workers busy in points", "parallel efficiency", "failed"],
        rows,
    )  # fmt: skip

    n_big = 200 if quick else 1000
    t0 = time.perf_counter()
    with dask_client(workers=2) as client:
        big = time_study(client, study(n_big), campaign(0.01))
    total = time.perf_counter() - t0
    o1 = timings[0.001, 1]
    overhead_1ms = o1.wall_s / o1.points / in_worker[0.001, 1] - 1.0
    # drift-robust: the point's extras (interleaved pairs) over the workers' share in points
    in_point = point_vs_bare(0.001, 3 if quick else 7)
    busy_1ms = o1.point_sum_s / (o1.wall_s * o1.workers)
    robust_1ms = in_point / busy_1ms - 1.0
    t2 = timings[0.001, 2]
    slowdown = in_worker[0.001, 2] / in_worker[0.001, 1]  # the host's share of 2 cores
    eff_1ms = timings[0.001, 2].per_min / (2.0 * o1.per_min)
    eff_10ms = timings[0.01, 2].per_min / (2.0 * timings[0.01, 1].per_min)
    table(
        "Studies on Dask: the issue's goals (this run)",
        ["figure", "measured", "goal", "met"],
        [
            ["per-point overhead vs bare, 1 ms, 1 worker", _pct(overhead_1ms),
             f"<= {100 * GOAL_OVERHEAD:.0f} %", "yes" if overhead_1ms <= GOAL_OVERHEAD else "no"],
            ["  the same, drift-robust: run_point / bare (interleaved) / busy share",
             f"{_pct(robust_1ms)} ({in_point:.3f} / {100 * busy_1ms:.1f} %)",
             f"<= {100 * GOAL_OVERHEAD:.0f} %", "yes" if robust_1ms <= GOAL_OVERHEAD else "no"],
            ["parallel efficiency, 2 workers, 1 ms", f"{100 * eff_1ms:.0f} %",
             f">= {100 * GOAL_EFFICIENCY:.0f} %", "yes" if eff_1ms >= GOAL_EFFICIENCY else "no"],
            ["  of it: 2 workers' bare run vs 1 worker's (host CPU left)", f"{slowdown:.2f}x",
             "1.00x", ""],
            ["  of it: workers' time in points, 2 workers, 1 ms",
             f"{100 * t2.point_sum_s / (t2.wall_s * 2):.1f} %", "", ""],
            ["parallel efficiency, 2 workers, 10 ms", f"{100 * eff_10ms:.0f} %",
             f">= {100 * GOAL_EFFICIENCY:.0f} %", "yes" if eff_10ms >= GOAL_EFFICIENCY else "no"],
            *(
                [f"  Dask's part at {dt * 1e3:g} ms: busy share 2 workers / 1 worker",
                 f"{100 * r:.1f} %", f">= {100 * GOAL_EFFICIENCY:.0f} %",
                 "yes" if r >= GOAL_EFFICIENCY else "no"]
                for dt in steps
                for r in [busy(timings[dt, 2]) / busy(timings[dt, 1])]
            ),
            [f"{n_big}-point LHS at 10 ms, 2 workers, wall from nothing", f"{total:.1f} s",
             f"< {GOAL_1000_S:.0f} s (1,000 points)",
             ("yes" if total < GOAL_1000_S else "no") if n_big == 1000 else "(quick)"],
            [f"  of it: cluster start / kernels loaded / points ({big.per_min:.0f} per min)",
             f"{total - big.start_s - big.wall_s:.1f} / {big.start_s:.1f} / {big.wall_s:.1f} s",
             "", ""],
            ["LocalCluster start, 1 / 2 workers",
             f"{cluster_start[1]:.1f} / {cluster_start[2]:.1f} s", "", ""],
            [f"host: {os.cpu_count()} CPUs, load average (1 min) before / after",
             f"{load_before:.1f} / {os.getloadavg()[0]:.1f}", "", ""],
        ],
    )  # fmt: skip


if __name__ == "__main__":
    import argparse

    from tests.benchmarks.run_all import table as _table

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer points and repeats")
    print_section(_table, quick=ap.parse_args().quick)
