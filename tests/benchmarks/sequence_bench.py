"""The test system's costs (``make bench``): a test campaign offline, its schedule, its verdict.

Rows, each a median of repeats in this one run:

* the demo test (models/campaigns/demo-test.toml: the 16 s digging cycle, a wait, a payload
  write, a 5.5 s loaded swing, a feedback-loss fault; 21.7 s of plant time) in the offline
  loop (``realtime/offline_loop.py``: plant + motor stand + supervisor per 1 ms period);
* beside it, its peer: the plain offline simulation of the digging cycle alone
  (``Simulation.run``: the machine with its motor simulated, one compiled loop), per second of
  plant time, so the ratio says what the worker's period logic in Python costs offline;
* compiling the sequence to its schedule (cycle resampling, the payload's packed-entry diff);
* judging the run and writing its three reports (``evaluate_run`` + ``write_reports``).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hils.assessment.evaluate import evaluate_run
from hils.assessment.reports import write_reports
from hils.assessment.test_runner import campaign_in_mode
from hils.physics.model.cycle import load_cycle
from hils.physics.model.machine import default_models_dir, load_machine
from hils.physics.signal_table import build_signal_table
from hils.physics.simulation import Simulation
from hils.physics.solver.newmark import NewmarkSettings
from hils.realtime.campaign import load_campaign
from hils.realtime.offline_loop import run_offline_test
from hils.realtime.test_sequence import compile_schedule

DEMO_TEST = default_models_dir() / "campaigns" / "demo-test.toml"


def _median(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    walls, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls)), out


def print_section(table: Callable[[str, list[str], list[list[str]]], None], quick: bool) -> None:
    reps = 2 if quick else 5
    c = campaign_in_mode(load_campaign(DEMO_TEST), "simulation")
    run_offline_test(c, None)  # warm: the numba cache
    wall_test, (trace, stats, _ev) = _median(lambda: run_offline_test(c, None), reps)
    plant_s = stats["plant_time_s"]
    m = load_machine("excavator-20t")
    cyc = load_cycle("digging-90deg")

    def plain() -> float:
        Simulation(m, NewmarkSettings(0.001), cycle=cyc).run()
        return cyc.duration_s

    plain()
    wall_plain, _ = _median(plain, reps)
    per_s_test, per_s_plain = wall_test / plant_s, wall_plain / cyc.duration_s
    mp = load_machine("excavator-20t", mode="hils-plant")
    names = build_signal_table(mp).names
    wall_compile, _ = _median(lambda: compile_schedule(c, mp.model.input_names, names), reps)
    with tempfile.TemporaryDirectory() as tmp:
        from hils.assessment.test_runner import run_session

        run_dir = Path(tmp) / "run"
        run_session(c, run_dir, None)

        def judge_and_write() -> None:
            result, plots = evaluate_run(run_dir, c, {"simulation": run_dir})
            write_reports(run_dir, result, plots)

        wall_judge, _ = _median(judge_and_write, reps)
        html_kb = (run_dir / "test-report.html").stat().st_size / 1024
    rows = [
        ["demo test, offline loop (plant + stand + supervisor)", f"{plant_s:.1f}",
         f"{wall_test:.2f}", f"{per_s_test * 1e3:.0f}", f"{plant_s / wall_test:.1f}", "1.00"],
        ["peer: Simulation.run of the digging cycle (motor simulated)", f"{cyc.duration_s:.1f}",
         f"{wall_plain:.2f}", f"{per_s_plain * 1e3:.0f}", f"{cyc.duration_s / wall_plain:.1f}",
         f"{per_s_plain / per_s_test:.2f}"],
    ]  # fmt: skip
    table(
        f"Test system: the demo test offline ({reps} runs, medians)",
        ["run", "plant s", "wall s", "wall ms per plant s", "x real time", "ratio"],
        rows,
    )
    table(
        "Test system: schedule and verdict of the demo test (medians)",
        ["step", "wall ms", "note"],
        [
            ["compile the sequence (5 steps, payload write diff)", f"{wall_compile * 1e3:.0f}",
             f"{len(stats['sequence']['outcomes'])} steps"],
            ["judge 8 assessments + write HTML, JUnit, JSON", f"{wall_judge * 1e3:.0f}",
             f"HTML {html_kb:.0f} KiB"],
        ],
    )  # fmt: skip


if __name__ == "__main__":
    from tests.benchmarks.run_all import table as _table

    print_section(_table, quick=True)
