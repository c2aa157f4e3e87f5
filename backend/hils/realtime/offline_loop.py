"""A test campaign in simulation mode: the worker's period logic offline, the bench simulated.

``hils test CAMPAIGN --mode simulation`` and a simulation-mode run of a campaign with steps play
the sequence here, as fast as the host goes, with every domain simulated: the plant in
``hils-plant`` mode (``HilsPlant``, the worker's), the safety supervisor with the campaign's
limits on the bench's ratings (``SafetySupervisor``, the worker's), the sequence's actions
(``SequenceActions``, the worker's) and, in place of the bench, its model: the motor stand of
the virtual bench (``MotorStand``: PMSM + inverter + dynamometer on one shaft, sub-stepped at
``PHYSICS_STEP_S``), its resolver and torque meter with the bench file's noise (seeded: a run
is reproducible), the dynamometer's torque lag. So the verdicts of a test, trips included, are
those the bench would give, less what only real hardware and a real link add.

Per period, in the worker's order: readings (the stand at the period's start) -> the
sequence's transitions -> the plant step -> the supervisor -> the stand advanced one period
with the commands -> one row (the worker's columns, ``columns.py``). What the link would do:

* feedback_loss, freeze_counter: no fresh feedback reaches the loop; the readings are held and
  the feedback age grows from the fault's start (a frozen counter also counts two rejected
  frames a period, as the worker's receiver would);
* inverter_fault / dyno_fault: the drive reports its fault and disables itself;
* the link's delay: the commands act from the next period, as over CAN.

Not modelled offline (only a real link has them): CAN frame loss and jitter, the host's timing
(lateness, misses: 0 here), the drives' enable delay.
"""

from __future__ import annotations

import math
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hils.bench.motor_stand import sensor_readings

from .campaign import Campaign
from .columns import run_columns, worker_column_index
from .hils_plant import HilsPlant
from .safety import RunState, SafetySupervisor
from .sequence_actions import SequenceActions

MAX_OFFLINE_ROWS = 20_000_000  # a runaway guard: 5.5 h of 1 ms rows


class BenchModel:
    """The virtual bench in-process: the stand, its sensors, its drives' fault flags."""

    def __init__(self, c: Campaign, models_dir: Path | None) -> None:
        from hils.bench.motor_stand import DynoParams, MotorStand
        from hils.bench.settings import load_bench
        from hils.bench.virtual_bench import PHYSICS_STEP_S
        from hils.physics.elements.motor_params import read_inverter, read_motor
        from hils.physics.model.machine import resolve_machine

        self.settings = load_bench(c.bench.name, models_dir)
        v = self.settings.virtual
        d = v.dynamometer
        mfile = resolve_machine(c.machine, models_dir)
        doc = tomllib.loads(Path(mfile).read_text())
        self.stand = MotorStand(
            read_motor(doc["motor"], str(mfile)),
            read_inverter(doc["inverter"], str(mfile)),
            DynoParams(
                d.rotor_inertia_kg_m2,
                d.viscous_coefficient_Nm_s_per_rad,
                max(d.torque_lag_time_constant_s, 1e-9),
            ),
            PHYSICS_STEP_S,
        )
        self.sub_steps = max(1, int(round(c.dt_s / PHYSICS_STEP_S)))
        self.rng = np.random.default_rng(v.noise_seed)
        self.inverter_fault = self.dyno_fault = self.counter_frozen = False

    def readings(self) -> tuple[float, float]:
        """Resolver speed [rad/s] and torque-meter torque [N m]: the virtual bench's sensors
        (``motor_stand.sensor_readings``)."""
        return sensor_readings(self.stand, self.settings.virtual, self.rng)

    def inject(self, changes: dict[str, Any]) -> None:
        """The bench faults of a sequence (the control channel's ``inject``)."""
        for k, on in changes.items():
            if k == "freeze_counter":
                self.counter_frozen = bool(on)
            elif k == "inverter_fault":
                self.inverter_fault = self.inverter_fault or bool(on)  # latched as a drive's
            elif k == "dyno_fault":
                self.dyno_fault = self.dyno_fault or bool(on)

    def advance(self, speed_target: float, torque_cmd: float, enable: bool) -> None:
        inv_on = enable and not self.inverter_fault
        dyno_on = enable and not self.dyno_fault
        self.stand.advance(
            self.sub_steps, speed_target if inv_on else 0.0, torque_cmd if dyno_on else 0.0
        )


def run_offline_test(
    c: Campaign,
    models_dir: Path | None,
    on_progress: Callable[[float], None] | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any], list[tuple[float, str, str]]]:
    """Play the campaign's sequence offline; returns (trace columns, final stats, events)."""
    from hils.bench.settings import load_bench

    from .safety_config import SafetyConfig

    b = load_bench(c.bench.name, models_dir)
    j_d = b.virtual.dynamometer.rotor_inertia_kg_m2 if c.bench.inertia_compensation else 0.0
    md = str(models_dir) if models_dir else None
    plant = HilsPlant(c, j_d, c.bench.delay_compensation_s, md)
    plant.warm_up()
    bench = BenchModel(c, models_dir)
    bench.stand.warm_up()
    bench.stand.reset()
    safety = SafetySupervisor(
        SafetyConfig.from_dict(c.limits, b.ratings, b.feedback_timeout_s, b.safety), c.dt_s
    )
    actions = SequenceActions(plant, bench.inject)
    player = plant.player
    columns = run_columns(plant.signal_names)
    n_p = len(plant.signal_names)
    C = worker_column_index(n_p)
    dt = c.dt_s
    guard = min(MAX_OFFLINE_ROWS, 4 * plant.schedule.last_row + int(60.0 / dt))
    rows = np.zeros((guard, len(columns)))
    events: list[tuple[float, str, str]] = []
    w0, tq0 = bench.readings()  # one idle period: the supervisor's first feedback (unrecorded)
    safety.update(0.0, w0, tq0, 0.0, 0.0, 0.0, True, False, False, 0.0)
    safety.arm(inverter_ready=True, dyno_ready=True)
    safety.start()
    n = rejected = 0
    wall0 = time.perf_counter()
    next_progress = 1.0
    while n < guard:
        t_loop = n * dt
        w_read, tq_read = bench.readings()
        state = safety.state
        torque_req = speed_req = 0.0
        t0 = time.perf_counter_ns()
        if state is RunState.RUNNING and player.transitions:
            actions.apply(player.take())
            events += actions.take_events()
        w_read, tq_read, age = actions.sense(w_read, tq_read, 0.0, t_loop, bench.counter_frozen)
        rejected += 2 if bench.counter_frozen else 0
        step_idx, step_start = player.step_index, player.step_start_s  # the step this row plays
        if state is RunState.RUNNING:
            torque_req = plant.step(w_read)
            speed_req = plant.speed_target()
            if player.stop_requested:
                player.stop_requested = False
                safety.stop()
            elif plant.finished:
                safety.stop()
        cmd = safety.update(
            plant.time_s, w_read, tq_read, torque_req, speed_req, age, plant.ok,
            bench.inverter_fault, bench.dyno_fault, t_loop,
        )  # fmt: skip
        events += [(e.t_s, e.kind, e.text) for e in safety.drain_events()]
        bench.advance(cmd.speed_rad_per_s, cmd.torque_Nm, cmd.enable)
        state = safety.state
        row = rows[n]
        row[:n_p] = plant.signals
        row[C["loop_time_s"]] = t_loop
        row[C["run_state"]] = int(state)
        row[C["recording"]] = 1.0
        row[C["step_time_us"]] = (time.perf_counter_ns() - t0) / 1000.0
        row[C["speed_measured_rad_per_s"]] = w_read
        row[C["torque_measured_Nm"]] = tq_read
        row[C["speed_command_rad_per_s"]] = cmd.speed_rad_per_s
        row[C["torque_command_Nm"]] = cmd.torque_Nm
        row[C["speed_request_rad_per_s"]] = speed_req
        row[C["torque_request_Nm"]] = torque_req
        row[C["command_enable"]] = 1.0 if cmd.enable else 0.0
        row[C["feedback_age_ms"]] = age * 1e3 if math.isfinite(age) else -1.0
        row[C["can_rx_rejected"]] = rejected
        row[C["warning_mask"]] = safety.warning_mask
        row[C["bench_state"]] = int(state)
        row[C["step_index"]] = step_idx
        row[C["step_time_s"]] = plant.time_s - step_start
        n += 1
        if on_progress is not None and plant.time_s >= next_progress:
            next_progress += 1.0
            on_progress(plant.time_s)
        if state in (RunState.STOPPED, RunState.FAULTED) and not safety.ramping:
            break
    player.end()
    actions.end(plant.time_s)
    events += actions.take_events()
    trace = {name: rows[:n, i].copy() for i, name in enumerate(columns)}
    trip = safety.first_trip
    wall = time.perf_counter() - wall0
    stats: dict[str, Any] = {
        "state": safety.state.name.lower(),
        "completed": safety.state is RunState.STOPPED and plant.ok,
        "first_trip": trip.to_dict() if trip else None,
        "trips": [t.to_dict() for t in safety.trips],
        "plant_steps": plant.steps,
        "plant_time_s": plant.time_s,
        "plant_error": plant.error,
        "periods": n,
        "missed_periods": 0,
        "wall_time_s": wall,
        "real_time_factor": plant.time_s / max(wall, 1e-9),
        "rows": n,
        "safety": safety.config.to_dict(),
        "sequence": {"outcomes": list(player.outcomes)},
        "offline_bench": c.bench.name,
    }
    if n >= guard:
        stats["plant_error"] = f"the offline loop stopped at its guard of {guard} periods"
    return trace, stats, events
