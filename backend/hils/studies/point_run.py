"""One point of a study: the campaign with the point's values, run in simulation mode, and what
the study records of it (the summary figures, a test's assessments, a decimated trace).

A point's values go where the campaign keeps them: machine keys into ``machine_overrides``
(over the campaign's own), ``solver.dt_s`` into the step, ``cycle.time_scale`` stretches the
cycle's time axis. A cycle campaign runs the monolithic (or co-simulation) solver as a
simulation run does (``realtime/simulation_run.py``); a test campaign plays its sequence in the
offline loop in the same process and is judged (``assessment.evaluate.evaluate_run``) in a
scratch directory; its verdict (pass / fail / error) is a column of its own, and the point is
``failed`` only when it could not run.

The result of a point is plain data (picklable, JSON-ready)::

    {"index": 7, "status": "ok" | "failed", "error": "", "wall_s": 0.41,
     "figures": {"shaft_torque_peak_Nm": 612.3, ...},      # NaN: the run has no such figure
     "assessments": {"REQ-1": {"measured": 595.0, "result": "pass"}, ...},
     "verdict": "pass" | "fail" | "error" | None,
     "trace": {"time_s": [...], "shaft_torque_Nm": [...]} | None}

The same point gives the same numbers wherever it runs (the solver is deterministic; the
offline loop's sensor noise is seeded): a study on a cluster equals the same points run
serially.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hils.physics.model.cycle import Cycle
from hils.realtime.campaign import Campaign

from .study_spec import Study

STUDY_KEYS = ("solver.dt_s", "cycle.time_scale")


def point_campaign(base: Campaign, values: Mapping[str, float]) -> tuple[Campaign, float]:
    """(the campaign of one point in simulation mode, its cycle time scale)."""
    overrides = dict(base.machine_overrides)
    overrides.update({k: float(v) for k, v in values.items() if k not in STUDY_KEYS})
    c = dataclasses.replace(
        base,
        mode="simulation",
        machine_overrides=overrides,
        dt_s=float(values.get("solver.dt_s", base.dt_s)),
    )
    return c, float(values.get("cycle.time_scale", 1.0))


def scaled_cycle(cycle: Cycle, scale: float) -> Cycle:
    """The cycle with every sample time multiplied by ``scale`` (the same pilots, slower)."""
    if scale == 1.0:
        return cycle
    return dataclasses.replace(cycle, time_s=cycle.time_s * scale)


@functools.lru_cache(maxsize=8)
def cached_cycle(name: str, models_dir: Path | None) -> Cycle:
    """The cycle, read once per process (a worker runs many points of one cycle: reading and
    checking the CSV is ~5 ms, 6 % of a 10 ms-step point); its arrays are read-only, so no
    point can change what the next one reads."""
    from hils.physics.model.cycle import load_cycle

    cycle = load_cycle(name, models_dir)
    cycle.time_s.flags.writeable = False
    cycle.values.flags.writeable = False
    return cycle


def decimated(
    signals: Mapping[str, np.ndarray], names: tuple[str, ...], every_s: float
) -> dict[str, list[float]]:
    """``names`` sampled every ``every_s`` (linear interpolation on the run's time axis)."""
    t = np.asarray(signals["time_s"], dtype=np.float64)
    grid = np.arange(0.0, float(t[-1]) + 1e-12, every_s) if len(t) else np.zeros(0)
    out = {"time_s": grid.tolist()}
    for n in names:
        x = signals.get(n)
        out[n] = (
            np.interp(grid, t, np.asarray(x, dtype=np.float64)).tolist()
            if x is not None
            else [math.nan] * len(grid)
        )
    return out


def figures_of(signals: Mapping[str, np.ndarray], names: tuple[str, ...]) -> dict[str, float]:
    """The run summary's figures ``names`` (NaN where the run has none)."""
    from hils.physics.summary import summarize

    s = summarize({k: np.asarray(v) for k, v in signals.items()})
    e_in = s.get("swing_energy_in_J", 0.0)
    if e_in > 0.0:
        s["swing_energy_recovered_fraction"] = s.get("swing_energy_recovered_J", 0.0) / e_in
    return {n: float(s.get(n, math.nan)) for n in names}


def run_point(
    study: Study,
    base: Campaign,
    index: int,
    values: Mapping[str, float],
    models_dir: Path | None = None,
) -> dict[str, Any]:
    """Run one point; a point whose run fails (a diverged solver, a model error at these values)
    is recorded as ``failed`` with the reason, never raised: the study goes on."""
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "index": int(index),
        "status": "ok",
        "error": "",
        "figures": {},
        "assessments": {},
        "verdict": None,
        "trace": None,
    }
    try:
        c, scale = point_campaign(base, values)
        if c.is_test:
            signals = _run_test(study, c, scale, models_dir, out)
        else:
            signals = _run_cycle(c, scale, models_dir, out)
        out["figures"] = figures_of(signals, study.outputs.figures)
        if study.outputs.trace_signals:
            out["trace"] = decimated(
                signals, study.outputs.trace_signals, study.outputs.trace_every_s
            )
    except Exception as exc:  # the point failed: recorded, the study goes on
        out["status"], out["error"] = "failed", f"{type(exc).__name__}: {exc}"
        out["figures"] = {n: math.nan for n in study.outputs.figures}
    out["wall_s"] = time.perf_counter() - t0
    return out


def _run_cycle(
    c: Campaign, scale: float, models_dir: Path | None, out: dict[str, Any]
) -> dict[str, np.ndarray]:
    from hils.realtime.simulation_run import repeat_cycle, simulation_of

    cycle = repeat_cycle(scaled_cycle(cached_cycle(c.cycle, models_dir), scale), c.repetitions)
    trace = simulation_of(c, cycle, models_dir).run(cycle.duration_s)
    if not trace.completed:
        out["status"], out["error"] = "failed", "the solver diverged before the end of the cycle"
    return trace.as_dict()


def _run_test(
    study: Study, c: Campaign, scale: float, models_dir: Path | None, out: dict[str, Any]
) -> dict[str, np.ndarray]:
    """A test campaign's point: its sequence in the offline loop in this process (a Dask
    worker may not start processes), the run's record as a simulation run's, then judged; the
    run is its own simulation reference (as ``hils test --mode simulation``)."""
    from hils.assessment.evaluate import evaluate_run
    from hils.assessment.test_runner import SIMULATION_REFERENCE
    from hils.realtime.offline_loop import run_offline_test
    from hils.realtime.run_record import TRACE_PARQUET, new_record, simulation_end, write_record
    from hils.traces import write_trace

    if scale != 1.0:
        raise ValueError(
            "cycle.time_scale varies a cycle campaign; a test's steps carry their own timing"
        )
    trace, stats, _events = run_offline_test(c, models_dir)
    with tempfile.TemporaryDirectory(prefix="hils-study-") as tmp:
        run_dir = Path(tmp)
        meta = {"machine": c.machine, "cycle": c.cycle, "dt_s": str(c.dt_s)}
        write_trace(run_dir / TRACE_PARQUET, trace, meta)
        record = new_record(f"{study.name}-point-{out['index']}", c.to_dict())
        status, cause = simulation_end(stats)  # as a simulation-mode run's record says it
        record.update(
            status=status, cause=cause, first_trip=stats.get("first_trip"), statistics=stats
        )
        write_record(run_dir, record)
        result, _plots = evaluate_run(run_dir, c, {SIMULATION_REFERENCE: run_dir}, models_dir)
    out["verdict"] = result.get("verdict")
    if study.outputs.assessments:
        out["assessments"] = {
            str(a.get("id")): {"measured": _num(a.get("measured")), "result": str(a.get("result"))}
            for a in result.get("assessments", [])
        }
    return {k: np.asarray(v) for k, v in trace.items()}


def _num(v: Any) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan
