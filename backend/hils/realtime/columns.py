"""Columns of a HILS run's telemetry rows and trace: the plant's signals, then the worker's own.

One row per control period, float64. The plant's signals come first under their own names
(``hils.physics.signals``: ``time_s`` (the plant time since the start of the run, repetitions
added), ``shaft_torque_Nm``, ``boom_stroke_m``, ...); the worker's columns follow (fixed order,
below). In HILS mode the plant's ``motor_speed_rad_per_s`` is the speed the
plant was driven with (the measured one) and its ``shaft_torque_Nm`` is the load torque it asked
for, before the safety supervisor's clamping and slew limits (``torque_command_Nm``).
"""

from __future__ import annotations

from collections.abc import Sequence

# (name, description); the unit is in the name.
WORKER_COLUMNS: tuple[tuple[str, str], ...] = (
    ("loop_time_s", "time on the worker's period grid since the loop started"),
    ("run_state", "safety state code: 0 idle 1 armed 2 running 3 stopping 4 stopped 5 faulted"),
    ("recording", "1 from start until the run ends: the rows the run's trace keeps"),
    ("lateness_us", "release time of this period minus its deadline"),
    ("step_time_us", "time from release to the telemetry write of the previous period"),
    ("missed_periods", "periods skipped since the loop started (cumulative)"),
    ("speed_measured_rad_per_s", "InverterFeedback.SpeedMeasured (resolver)"),
    ("torque_measured_Nm", "DynoFeedback.TorqueMeasured (torque meter)"),
    ("speed_command_rad_per_s", "HilsInverterCmd.SpeedTarget sent (after clamp and slew)"),
    ("torque_command_Nm", "HilsDynoCmd.TorqueCmd sent (after clamp and slew)"),
    ("speed_request_rad_per_s", "the cycle's swing motor speed target"),
    ("torque_request_Nm", "the plant's load torque minus the dynamometer inertia compensation"),
    ("command_enable", "Enable bit sent to both drives"),
    ("feedback_age_ms", "age of the older of the two feedbacks when the step ran"),
    ("can_rx_rejected", "frames rejected (CRC, counter, length, id) since the loop started"),
    ("can_tx_errors", "send failures since the loop started"),
    ("warning_mask", "bit i: limit i of the safety config is at warning level"),
    ("bench_state", "BenchHeartbeat.BenchState"),
    ("step_index", "the test sequence's step being played (0-based; -1: none)"),
    ("step_time_s", "plant time since the current step started"),
)
WORKER_COLUMN_NAMES = tuple(n for n, _ in WORKER_COLUMNS)
N_WORKER_COLUMNS = len(WORKER_COLUMNS)


def run_columns(plant_signal_names: Sequence[str]) -> list[str]:
    """All columns of a HILS run: the plant's, then the worker's (names must not collide)."""
    clash = set(WORKER_COLUMN_NAMES) & set(plant_signal_names)
    if clash:
        raise ValueError(f"plant signals collide with worker columns: {sorted(clash)}")
    return list(plant_signal_names) + list(WORKER_COLUMN_NAMES)


def worker_column_index(n_plant_signals: int) -> dict[str, int]:
    """Index of each worker column in a row whose first ``n_plant_signals`` are the plant's."""
    return {n: n_plant_signals + i for i, n in enumerate(WORKER_COLUMN_NAMES)}
