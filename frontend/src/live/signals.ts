/** Signals the console plots and its health strip read (time first). */
export const LIVE_SIGNALS = [
  "time_s",
  "speed_request_rad_per_s",
  "speed_measured_rad_per_s",
  "torque_command_Nm",
  "torque_measured_Nm",
  "boom_stroke_m",
  "arm_stroke_m",
  "bucket_stroke_m",
  "pump1_pressure_Pa",
  "pump2_pressure_Pa",
  "boom_head_pressure_Pa",
  "arm_head_pressure_Pa",
  "swing_angle_rad",
  "run_state",
  "step_index", // a test's step being played (0-based, -1: none): the progress and the bands
  "step_time_s", // since that step began [s]
] as const;
