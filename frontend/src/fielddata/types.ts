/**
 * The field-data REST types: measured-log import (routes /api/cycle-imports), a run against the
 * measurement (/api/runs/{run_id}/measured) and calibration (/api/calibration-parameters,
 * /api/calibrations).
 *
 * Declared by hand: they mirror the server's schemas of those routes exactly as their contract
 * states them (field names, nullability). Once the backends are merged and `npm run gen:api`
 * regenerates schema.d.ts, these become aliases of `components["schemas"][...]` like
 * api/types.ts (same names, so the pages do not change).
 */

/** Units: SI in the names (`_s`, `_Pa`, `_m`, `_rad_per_s`); `unit` strings are the server's. */
export type LogFormat = "mf4" | "csv" | "parquet";

/** One channel of an uploaded log. `min`/`max` are null for a channel without finite samples. */
export interface LogChannel {
  name: string;
  unit: string;
  samples: number;
  rate_hz: number;
  start_s: number;
  end_s: number;
  min: number | null;
  max: number | null;
}

/** POST /api/cycle-imports?filename=NAME (201), GET /api/cycle-imports/{id}. */
export interface LogUpload {
  id: string;
  filename: string;
  format: LogFormat;
  size_bytes: number;
  sha256: string;
  duration_s: number;
  channels: LogChannel[];
}

/** The four inputs a duty cycle drives (the cycle file's columns). */
export const CYCLE_INPUTS = ["boom_pilot_Pa", "arm_pilot_Pa", "bucket_pilot_Pa", "motor_speed_target_rad_per_s"] as const;
export type CycleInput = (typeof CYCLE_INPUTS)[number];

/** Model signals an engineer usually maps a measured channel to (others may be typed). */
export const OUTPUT_SIGNALS = [
  "boom_stroke_m",
  "arm_stroke_m",
  "bucket_stroke_m",
  "swing_angle_rad",
  "motor_speed_rad_per_s",
  "shaft_torque_Nm",
] as const;

export interface InputMapping {
  channel?: string;
  unit?: string;
  scale?: number;
  offset?: number;
  minus_channel?: string;
  constant?: number;
  at?: "motor" | "upper_structure"; // motor_speed_target_rad_per_s only
}

export interface OutputMapping {
  channel: string;
  unit?: string;
  scale?: number;
  offset?: number;
}

/** The mapping of a log onto a cycle (the same structure as the mapping TOML file). */
export interface Mapping {
  source: { time_channel?: string; time_unit?: "s" | "ms" | "us" | "min"; start_s?: number; end_s?: number };
  resample: { sample_period_s?: number; gaps?: "refuse" | "bridge"; max_gap_s?: number; max_bridge_s?: number };
  machine: { name?: string };
  inputs: Partial<Record<CycleInput, InputMapping>>;
  outputs: Record<string, OutputMapping>;
}

/** POST /api/cycle-imports/{id}/preview -> 200. */
export interface ImportPreview {
  duration_s: number;
  sample_period_s: number;
  rows: number;
  cycle: { time_s: number[]; columns: Record<string, number[]> };
  reference: { time_s: number[]; columns: Record<string, (number | null)[]>; units: Record<string, string> };
  bridged_gaps: { channel: string; start_s: number; end_s: number }[];
  warnings: string[];
}

/** `provenance` of GET /api/cycles/{name} (null for a shipped, not measured, cycle). */
export interface CycleProvenance {
  source_file: string;
  source_sha256: string;
  source_format: string;
  imported_at: string;
  imported_by: string;
  mapping: string; // the mapping as TOML
  reference_signals: string[];
}

/** GET /api/cycles/{name}/reference -> 200 (404: the cycle has no measured reference). */
export interface CycleReference {
  cycle: string;
  source_file: string;
  time_s: number[];
  columns: Record<string, (number | null)[]>;
  units: Record<string, string>;
}

export interface MeasuredSignalDifference {
  signal: string;
  unit: string;
  column: string;
  rms_difference: number;
  max_abs_difference: number;
  mean_difference: number;
  reference_range: number;
  rms_pct_of_range: number | null;
  max_pct_of_range: number | null;
}

/** GET /api/runs/{run_id}/measured?signals=a,b&max_points=N -> 200 (422 at `run_id`: no reference). */
export interface MeasuredComparison {
  run_id: string;
  cycle: string;
  source_file: string;
  delay_s: number;
  delay_signal: string;
  window_s: [number, number];
  signals: MeasuredSignalDifference[];
  time_s: number[];
  run: Record<string, (number | null)[]>;
  measured: Record<string, (number | null)[]>;
}

/** GET /api/calibration-parameters?machine=NAME -> one per calibratable parameter. */
export interface CalibrationParameterInfo {
  key: string;
  unit: string;
  description: string;
  min: number | null;
  max: number | null;
  value: number;
}

export type CalibrationMethod = "least_squares" | "differential_evolution";
export type CalibrationStatus = "queued" | "running" | "done" | "failed" | "cancelled" | "interrupted";

/** The body's `document` of POST /api/calibrations. */
export interface CalibrationDocument {
  calibration: {
    name: string;
    machine: string;
    cycle: string;
    window_s?: [number, number];
    dt_s?: number;
    method?: CalibrationMethod;
    max_evaluations?: number;
    delay?: "estimate" | number;
  };
  parameters: { key: string; min?: number; max?: number; initial?: number }[];
  signals: { name: string; weight?: number }[];
}

/** GET /api/calibrations -> one per calibration. */
export interface CalibrationSummary {
  id: number | string; // opaque: only ever put back into a path
  name: string;
  machine: string;
  cycle: string;
  status: CalibrationStatus;
  created_by: string;
  created_at: string;
  ended_at: string | null;
}

export interface CalibrationProgress {
  evaluations: number;
  max_evaluations: number;
  iteration: number;
  cost: number | null;
  best_cost: number | null;
  elapsed_s: number;
}

export interface FittedParameter {
  key: string;
  unit: string;
  initial: number;
  fitted: number;
  std: number | null;
  ci_low: number | null; // the 95 % confidence interval
  ci_high: number | null;
  at_bound: boolean;
}

export interface SignalResidual {
  signal: string;
  unit: string;
  weight: number;
  rms_before_pct: number;
  rms_after_pct: number;
}

export interface CalibrationResult {
  parameters: FittedParameter[];
  signals: SignalResidual[];
  cost_before: number;
  cost_after: number;
  evaluations: number;
  delay_s: number;
  machine_written: string | null;
  correlation: (number | null)[][];
}

/** POST /api/calibrations (202), GET /api/calibrations/{id}. */
export interface Calibration {
  id: number | string; // opaque: only ever put back into a path
  name: string;
  machine: string;
  cycle: string;
  status: CalibrationStatus;
  document: CalibrationDocument;
  error: string | null;
  created_by: string;
  created_at: string;
  started_at: string | null;
  ended_at: string | null;
  progress: CalibrationProgress;
  result: CalibrationResult | null;
}

/** GET /api/calibrations/{id}/overlay?max_points=N -> 200 (409 before the calibration is done). */
export interface CalibrationOverlay {
  time_s: number[];
  units: Record<string, string>;
  measured: Record<string, (number | null)[]>;
  before: Record<string, (number | null)[]>;
  after: Record<string, (number | null)[]>;
}
