/**
 * The keys of the test sequence's parts as the campaign form shows them: each step kind's and
 * each assessment kind's keys with label, unit and input kind, the choices the server accepts,
 * the signals offered for a wait step and an assessment, and the limit levels an assessment may
 * name. The authority is the server (backend/hils/realtime/sequence_steps.py KIND_KEYS,
 * backend/hils/realtime/assessment_spec.py KIND_KEYS, docs/test-sequences.md).
 */
export const STEP_KINDS = ["cycle", "hold", "speed_profile", "wait", "fault", "set_parameter"] as const;
export type StepKind = (typeof STEP_KINDS)[number];
export const FAULTS = ["feedback_loss", "speed_offset", "freeze_counter", "inverter_fault", "dyno_fault"];
export const STATISTICS = ["max", "min", "max_abs", "mean", "rms", "final", "time_above", "settling_time", "overshoot"];
export const ASSESSMENT_KINDS = ["statistic", "reference", "event", "energy"] as const;
export type AssessmentKind = (typeof ASSESSMENT_KINDS)[number];
export const ENERGY_FIGURES = [
  "swing_energy_in_J",
  "swing_energy_recovered_J",
  "swing_energy_recovered_fraction",
  "shaft_torque_peak_Nm",
  "shaft_torque_rms_Nm",
];

/** Plant signals of the excavator model (a wait step compares one of them; the server checks). */
export const PLANT_SIGNALS = [
  "motor_speed_rad_per_s",
  "shaft_torque_Nm",
  "swing_speed_rad_per_s",
  "swing_angle_rad",
  "motor_angle_rad",
  "boom_stroke_m",
  "arm_stroke_m",
  "bucket_stroke_m",
  "boom_velocity_m_per_s",
  "arm_velocity_m_per_s",
  "bucket_velocity_m_per_s",
  "swing_kinetic_energy_J",
  "pump1_pressure_Pa",
  "pump2_pressure_Pa",
  "boom_head_pressure_Pa",
  "arm_head_pressure_Pa",
  "bucket_head_pressure_Pa",
];
/** Trace signals an assessment may judge: the plant's and the worker's columns. */
export const TRACE_SIGNALS = [
  ...PLANT_SIGNALS,
  "torque_command_Nm",
  "torque_measured_Nm",
  "speed_measured_rad_per_s",
  "speed_command_rad_per_s",
  "speed_request_rad_per_s",
  "feedback_age_ms",
  "lateness_us",
  "step_time_us",
];

export type FieldKind = "text" | "float" | "int" | "bool" | "select" | "signal";

export interface KeySpec {
  key: string;
  label: string;
  kind: FieldKind;
  unit?: string;
  options?: readonly string[]; // select; "" first: optional (the server's default)
  required?: boolean; // an empty input is sent as nothing either way: the server names it
  hint?: string;
  placeholder?: string;
}

/** The keys of each step kind besides name and kind (sequence_steps.KIND_KEYS). */
export const STEP_KEYS: Record<StepKind, KeySpec[]> = {
  cycle: [
    { key: "cycle", label: "Cycle", kind: "select", hint: "empty: the campaign's cycle" },
    { key: "repetitions", label: "Repetitions", kind: "int", placeholder: "1" },
  ],
  hold: [
    { key: "duration_s", label: "Duration", kind: "float", unit: "s", required: true },
    { key: "speed_rad_per_s", label: "Motor speed target", kind: "float", unit: "rad/s", placeholder: "0" },
  ],
  speed_profile: [], // points: a table of its own
  wait: [
    { key: "signal", label: "Signal", kind: "signal", required: true },
    { key: "op", label: "Condition", kind: "select", options: ["<", ">"] },
    { key: "level", label: "Level", kind: "float", required: true, hint: "in the signal's unit" },
    { key: "abs", label: "Absolute value |signal|", kind: "bool" },
    { key: "hold_s", label: "Holds for", kind: "float", unit: "s", placeholder: "0" },
    { key: "timeout_s", label: "Timeout", kind: "float", unit: "s", required: true },
    { key: "on_timeout", label: "On timeout", kind: "select", options: ["", "stop", "continue"], hint: "stop: a controlled stop" },
  ],
  fault: [
    { key: "fault", label: "Fault", kind: "select", options: FAULTS },
    { key: "duration_s", label: "Duration", kind: "float", unit: "s", required: true },
    { key: "value", label: "Speed offset", kind: "float", unit: "rad/s", hint: "speed_offset only" },
  ],
  set_parameter: [
    { key: "parameter", label: "Parameter", kind: "select", hint: "a key of the settable list below" },
    { key: "value", label: "Value", kind: "float", required: true, hint: "in the parameter's unit" },
  ],
};

export const STEP_KIND_TEXT: Record<StepKind, string> = {
  cycle: "duty cycle",
  hold: "hold the pose and a speed",
  speed_profile: "motor speed profile",
  wait: "wait for a condition",
  fault: "inject a fault",
  set_parameter: "write a machine parameter",
};

export const ASSESSMENT_COMMON: KeySpec[] = [
  { key: "id", label: "Id", kind: "text", required: true, placeholder: "REQ-01" },
  { key: "title", label: "Title", kind: "text" },
  { key: "severity", label: "Severity", kind: "select", options: ["", "warning"], hint: "warning: reported, the verdict stays pass" },
];

/** The keys of each assessment kind (assessment_spec.KIND_KEYS); bounds are shown apart. */
export const ASSESSMENT_KEYS: Record<AssessmentKind, KeySpec[]> = {
  statistic: [
    { key: "signal", label: "Signal", kind: "signal", required: true },
    { key: "statistic", label: "Statistic", kind: "select", options: STATISTICS },
    { key: "level", label: "Level", kind: "float", hint: "time_above only" },
    { key: "abs", label: "|signal| above", kind: "bool" },
    { key: "tolerance", label: "Tolerance", kind: "float", hint: "settling_time only, fraction (0, 1)", placeholder: "0.02" },
  ],
  reference: [
    { key: "signal", label: "Signal", kind: "signal", required: true },
    { key: "reference", label: "Reference", kind: "text", placeholder: "simulation", hint: "simulation or a run id" },
    { key: "metric", label: "Metric", kind: "select", options: ["", "rms_pct", "max_pct"], hint: "default rms_pct" },
  ],
  event: [
    { key: "expect", label: "Expect", kind: "select", options: ["trip", "no_trip"] },
    { key: "cause", label: "Cause", kind: "text", placeholder: "any", hint: "condition name or cause text" },
    { key: "within_s", label: "Within", kind: "float", unit: "s", hint: "trip only" },
  ],
  energy: [{ key: "figure", label: "Figure", kind: "select", options: ENERGY_FIGURES }],
};

/** Which kinds take bounds, and which of them a limit. */
export const BOUNDED: Record<AssessmentKind, { bounds: boolean; limit: boolean }> = {
  statistic: { bounds: true, limit: true },
  reference: { bounds: true, limit: false },
  event: { bounds: false, limit: false },
  energy: { bounds: true, limit: true },
};

/** The limit levels an assessment may name: `<name>.warn|trip` of the form's limit groups. */
export const LIMIT_NAMES: { name: string; suffix: string; unit: string }[] = [
  { name: "motor_speed", suffix: "rad_per_s", unit: "rad/s" },
  { name: "shaft_torque", suffix: "Nm", unit: "N m" },
  { name: "torque_command", suffix: "Nm", unit: "N m" },
  { name: "speed_error", suffix: "rad_per_s", unit: "rad/s" },
];

export function limitChoices(): string[] {
  return LIMIT_NAMES.flatMap((l) => [`${l.name}.warn`, `${l.name}.trip`]);
}
