"""A simulation-mode run in its own process: offline, as fast as it goes, same run directory.

``mode = "simulation"`` with ``scheme = "monolithic"``: the machine with its motor and inverter
simulated (``load_machine(mode="simulation")``), the motor following the cycle's speed target.
``scheme = "cosim"``: the paper's conventional baseline (``physics.cosim``), which exists for the
HILS plant only: the motor shaft is prescribed by the cycle's speed target.
Repetitions play the cycle back to back (``repeat_cycle``).

Progress: the run is played in chunks of ``PROGRESS_CHUNK_S`` plant time (each ``run`` goes on
from the state the previous one left: the samples of one call to 1e-9 of each signal's range,
the plant time being re-summed at each chunk's start; tests/unit/test_simulation_progress.py),
and the process sends ``("progress", {"plant_time_s": t})`` at most every ``PROGRESS_EVERY_S``
of wall time, so the console shows a simulation's progress while it runs.
"""

from __future__ import annotations

import contextlib
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hils.physics.model.cycle import Cycle
from hils.physics.simulation import Trace

from .run_record import WORKER_LOG

PROGRESS_CHUNK_S = 1.0  # plant time per run() call [s]: ~25 ms of wall time at 1 ms steps
PROGRESS_EVERY_S = 0.25  # wall time between progress messages [s]


def repeat_cycle(cycle: Cycle, repetitions: int) -> Cycle:
    """The cycle played ``repetitions`` times; each repetition's t = 0 sample is dropped (it
    coincides with the previous one's end)."""
    if repetitions <= 1:
        return cycle
    d = cycle.duration_s
    times = [cycle.time_s] + [cycle.time_s[1:] + i * d for i in range(1, repetitions)]
    values = [cycle.values] + [cycle.values[1:]] * (repetitions - 1)
    return Cycle(
        cycle.name,
        cycle.file,
        cycle.metadata,
        np.concatenate(times),
        np.ascontiguousarray(np.concatenate(values)),
        cycle.columns,
    )


@dataclass
class SimulationConfig:
    campaign: dict[str, Any]
    run_dir: str
    models_dir: str | None = None


def simulation_main(cfg: SimulationConfig, conn: Any) -> None:
    """Process entry: run, write trace.parquet, send ("final", stats) or ("error", traceback)."""
    log = open(Path(cfg.run_dir) / WORKER_LOG, "a", buffering=1)  # noqa: SIM115
    sys.stderr = log
    try:
        stats = run_simulation(cfg, conn)
        conn.send(("final", stats))
    except BaseException:
        tb = traceback.format_exc()
        log.write(tb)
        with contextlib.suppress(OSError, EOFError):
            conn.send(("error", tb))
        raise SystemExit(1) from None


class _Runs(Protocol):
    def run(self, duration_s: float | None = None) -> Trace: ...


def run_in_chunks(
    sim: _Runs, duration_s: float, dt_s: float, on_progress: Callable[[float], None]
) -> Trace:
    """``sim.run(duration_s)`` in chunks of ``PROGRESS_CHUNK_S``, calling ``on_progress(plant
    time done [s])`` after each; stops at the first chunk that diverged (``completed`` False)."""
    total = int(round(duration_s / dt_s))
    per = max(1, int(round(PROGRESS_CHUNK_S / dt_s)))
    parts: list[np.ndarray] = []
    names: list[str] = []
    done, completed = 0, True
    while done < total:
        n = min(per, total - done)
        tr = sim.run(n * dt_s)
        names = tr.names
        parts.append(tr.data if not parts else tr.data[1:])  # row 0: where the last one ended
        done += n
        on_progress(done * dt_s)
        if not tr.completed:
            completed = False
            break
    if not parts:
        return sim.run(0.0)
    return Trace(names, np.concatenate(parts), completed)


def simulation_of(c: Any, cycle: Cycle, models_dir: Path | None) -> Any:
    """The offline solver of campaign ``c`` over ``cycle``: its machine with the campaign's
    overrides, the monolithic ``Simulation`` (motor simulated) or, ``scheme = "cosim"``, the
    co-simulation baseline (motor prescribed, hils-plant mode), at the campaign's step."""
    from hils.physics.model.machine import load_machine
    from hils.physics.simulation import Simulation
    from hils.physics.solver.newmark import NewmarkSettings
    from hils.physics.verification.cosim import CoSimulation

    mode = "hils-plant" if c.scheme == "cosim" else "simulation"
    machine = load_machine(c.machine, models_dir, mode=mode, overrides=c.machine_overrides)
    settings = NewmarkSettings(dt_s=c.dt_s)
    if c.scheme == "cosim":
        return CoSimulation(machine, settings, cycle=cycle)
    return Simulation(machine, settings, cycle=cycle)


def run_simulation(cfg: SimulationConfig, conn: Any = None) -> dict[str, Any]:
    from hils.physics.model.cycle import load_cycle
    from hils.traces import write_trace

    from .campaign import parse_campaign
    from .run_record import TRACE_PARQUET

    c = parse_campaign(cfg.campaign)
    md = Path(cfg.models_dir) if cfg.models_dir else None
    if c.is_test:
        return _run_test_offline(c, md, Path(cfg.run_dir), conn)
    cycle = repeat_cycle(load_cycle(c.cycle, md), c.repetitions)
    sim = simulation_of(c, cycle, md)
    t0 = time.perf_counter()
    last_sent = [-PROGRESS_EVERY_S]

    def progress(plant_time_s: float) -> None:
        now = time.perf_counter() - t0
        if conn is not None and now - last_sent[0] >= PROGRESS_EVERY_S:
            last_sent[0] = now
            conn.send(("progress", {"plant_time_s": plant_time_s}))

    trace = run_in_chunks(sim, cycle.duration_s, c.dt_s, progress)
    wall = time.perf_counter() - t0
    sig = trace.as_dict()
    write_trace(
        Path(cfg.run_dir) / TRACE_PARQUET,
        sig,
        {"machine": sim.machine.name, "cycle": cycle.name, "dt_s": str(c.dt_s), "scheme": c.scheme},
    )
    n = len(sig["time_s"])
    return {
        "state": "stopped" if trace.completed else "faulted",
        "completed": bool(trace.completed),
        "plant_error": "" if trace.completed else "solver diverged before the end of the cycle",
        "plant_steps": n - 1,
        "plant_time_s": float(sig["time_s"][-1]),
        "wall_time_s": wall,
        "real_time_factor": float(sig["time_s"][-1]) / max(wall, 1e-9),
        "rows": n,
    }


def _run_test_offline(c: Any, md: Path | None, run_dir: Path, conn: Any) -> dict[str, Any]:
    """A test campaign (steps or assessments): its sequence in the offline loop, the trace with
    the HILS run's columns (``offline_loop``); the events go to the parent like the worker's."""
    from hils.traces import write_trace

    from .offline_loop import run_offline_test
    from .run_record import TRACE_PARQUET

    def progress(plant_time_s: float) -> None:
        if conn is not None:
            conn.send(("progress", {"plant_time_s": plant_time_s}))

    trace, stats, events = run_offline_test(c, md, progress)
    if conn is not None and events:
        conn.send(("events", events))
    meta = {"machine": c.machine, "cycle": c.cycle, "dt_s": str(c.dt_s), "scheme": "offline-loop"}
    write_trace(run_dir / TRACE_PARQUET, trace, meta)
    return stats
