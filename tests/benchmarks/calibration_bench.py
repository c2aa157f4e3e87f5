"""Calibration on Dask (``make bench``): what one least-squares iteration costs.

One iteration of ``hils.calibration.fit`` is the base point (one simulation: the step the
trust region tries) and then the Jacobian at it (n simulations at once). Rows, n = 3
parameters (the recovery test's: boom friction, boom hose loss, bearing friction), the 16 s
digging cycle at dt 5 ms over the window 0.5 - 15.5 s, median of 3:

* on an embedded ``LocalCluster`` of 1 and of 2 worker processes (started and their kernels
  loaded before the clock runs): the iteration's wall time, and the ratio 1 worker / 2
  workers (the Jacobian's 3 columns take 2 rounds on 2 workers, the base point 1: at best
  4 / 3 = 1.33; the 4 evaluations in one batch would be 4 / 2 = 2);
* the same 4 evaluations serially in this process (``SerialEvaluator``): the peer without
  Dask (the difference to the 1-worker row is Dask's share).

On a 2-core host the client, the scheduler and both workers share the two cores, so the
2-worker row measures the host as much as Dask.

    python -m tests.benchmarks.calibration_bench
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from hils.calibration.calibration_check import CheckedCalibration, check_calibration
from hils.calibration.calibration_spec import parse_calibration
from hils.calibration.evaluation import DaskEvaluator, SerialEvaluator, simulate_window
from hils.calibration.fit import FitProgress, Objective, fd_jacobian
from hils.calibration.residuals import residual_model
from hils.fielddata.reference import reference_path, write_reference
from hils.physics.model.cycle import load_cycle
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import Campaign
from hils.studies.cluster import dask_client

REPEATS = 3
DT_S = 0.005
SIGNALS = ("boom_stroke_m", "boom_head_pressure_Pa", "boom_A_pressure_Pa", "shaft_torque_Nm")
KEYS = {
    "cylinders.boom.coulomb_friction_N": 3000.0,
    "hydraulics.branches.boom_A_line.line.loss_coefficient": 3.0,
    "bearing.coulomb_torque_N_m": 3300.0,
}


def models_with_a_reference(root: Path) -> Path:
    """A models directory with cycle ``bench-log``: digging-90deg and, as its measured
    reference, the nominal machine's own signals (what is measured does not change the cost
    of an evaluation)."""
    shipped = default_models_dir()
    shutil.copytree(shipped / "machines" / "excavator-20t", root / "machines" / "excavator-20t")
    (root / "cycles").mkdir()
    shutil.copy(shipped / "cycles" / "digging-90deg.csv", root / "cycles" / "bench-log.csv")
    t = load_cycle("bench-log", root).time_s
    c = Campaign("ref", "excavator-20t", "bench-log", mode="simulation", dt_s=DT_S)
    ref = simulate_window(c, {}, t, SIGNALS, root)
    units = {s: s.rsplit("_", 1)[-1] for s in SIGNALS}
    write_reference(reference_path("bench-log", root), "bench-log", t, ref["signals"], units, "-")
    return root


def checked_calibration(models: Path) -> CheckedCalibration:
    doc = {
        "calibration": {
            "name": "bench", "machine": "excavator-20t", "cycle": "bench-log",
            "window_s": [0.5, 15.5], "dt_s": DT_S, "delay": 0.0,
        },
        "parameters": [{"key": k, "min": v / 3.0, "max": 3.0 * v} for k, v in KEYS.items()],
        "signals": [{"name": s} for s in SIGNALS],
    }  # fmt: skip
    return check_calibration(parse_calibration(doc), models)


def iteration_s(checked: CheckedCalibration, evaluator: object) -> float:
    """Median wall time of the base point, then the Jacobian at it (the fit's own calls)."""
    model = residual_model(checked, 0.0)
    u0 = np.array([p.scaled(p.initial) for p in checked.parameters])
    walls = []
    for _ in range(REPEATS):
        obj = Objective(checked, model, evaluator, FitProgress(max_evaluations=10**6))  # type: ignore[arg-type]
        t0 = time.perf_counter()
        (r0,) = obj.residuals_many([u0], "step")
        fd_jacobian(obj, u0, r0)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="hils-calibration-bench-") as tmp:
        models = models_with_a_reference(Path(tmp))
        checked = checked_calibration(models)
        ref = checked.reference
        a, b = checked.window_s
        times = ref.time_s[(ref.time_s >= a) & (ref.time_s <= b)]
        serial = SerialEvaluator(checked.campaign(), times, SIGNALS, models)
        serial.evaluate([checked.values_of([0.5, 0.5, 0.5])])  # kernels and cycle loaded
        rows = [("serial, in process", iteration_s(checked, serial))]
        for n in (1, 2):
            with dask_client(workers=n) as client:
                ev = DaskEvaluator(client, checked.campaign(), times, SIGNALS, models)
                ev.evaluate([checked.values_of([0.5, 0.5, 0.5])] * n)  # every worker warm
                rows.append((f"Dask, {n} worker(s)", iteration_s(checked, ev)))
    print("calibration: one least-squares iteration (base point + Jacobian of 3 columns),")
    print(f"  16 s digging cycle at dt {DT_S * 1e3:g} ms, window 0.5-15.5 s, median of {REPEATS}")
    for name, wall in rows:
        print(f"  {name:<22} {wall:7.2f} s   ({wall / 4:.2f} s per evaluation)")
    one, two = rows[1][1], rows[2][1]
    print(f"  speed-up 1 -> 2 workers  {one / two:.2f}x (at best 4/3 = 1.33x: 1 + 3 in 2 rounds)")
    print(f"  Dask's share on 1 worker {100 * (one / rows[0][1] - 1):+.0f} % against serial")


if __name__ == "__main__":
    main()
