"""What a viewer gets when it chooses nothing: the default signals and the hub's sample rate."""

from __future__ import annotations

DEFAULT_SAMPLES_PER_S = 200.0  # strided rows per second sent to a viewer [1/s]
ALL = "*"  # a subscription to every column
DEFAULT_SIGNALS = (
    "time_s",
    "motor_speed_rad_per_s",
    "speed_measured_rad_per_s",
    "speed_command_rad_per_s",
    "shaft_torque_Nm",
    "torque_measured_Nm",
    "torque_command_Nm",
    "swing_angle_rad",
    "boom_stroke_m",
    "arm_stroke_m",
    "bucket_stroke_m",
    "run_state",
    "lateness_us",
    "step_time_us",
)
