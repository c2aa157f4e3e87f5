/**
 * The field-data types: measured-log import (routes /api/cycle-imports), a run against the
 * measurement (/api/runs/{run_id}/measured) and calibration (/api/calibration-parameters,
 * /api/calibrations).
 *
 * What the server answers is declared once, as its pydantic models (hils.app.schemas); these
 * are aliases of the types generated from its OpenAPI document (src/api/schema.d.ts,
 * `npm run gen:api`), like api/types.ts. Declared here by hand are only the two documents the
 * server takes as a free `dict` (and checks itself): the mapping (hils.fielddata.mapping) and
 * the calibration document (hils.fielddata.calibration), which the forms build field by field.
 *
 * Units: SI in the names (`_s`, `_Pa`, `_m`, `_rad_per_s`); `unit` strings are the server's.
 */
import type { components } from "../api/schema";

type S = components["schemas"];

// ---------------------------------------------------------------- import of a measured log
/** POST /api/cycle-imports?filename=NAME (201), GET /api/cycle-imports/{id}. */
export type LogUpload = S["LogUpload"];
/** One channel of an uploaded log. `min`/`max` are null for a channel without finite samples. */
export type LogChannel = S["LogChannel"];
/** POST /api/cycle-imports/{id}/preview -> 200. */
export type ImportPreview = S["ImportPreview"];
/** `provenance` of GET /api/cycles/{name} (null for a shipped, not measured, cycle). */
export type CycleProvenance = S["CycleProvenance"];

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

export type InputMapping = {
  channel?: string;
  unit?: string;
  scale?: number;
  offset?: number;
  minus_channel?: string;
  constant?: number;
  at?: "motor" | "upper_structure"; // motor_speed_target_rad_per_s only
};

export type OutputMapping = {
  channel: string;
  unit?: string;
  scale?: number;
  offset?: number;
};

/**
 * The mapping of a log onto a cycle (the same structure as the mapping TOML file): `mapping` of
 * the preview and save bodies, a `dict` in the server's schema. A type, not an interface, so it
 * is assignable to that `{[key: string]: unknown}`.
 */
export type Mapping = {
  source: { time_channel?: string; time_unit?: "s" | "ms" | "us" | "min"; start_s?: number; end_s?: number };
  resample: { sample_period_s?: number; gaps?: "refuse" | "bridge"; max_gap_s?: number; max_bridge_s?: number };
  machine: { name?: string };
  inputs: Partial<Record<CycleInput, InputMapping>>;
  outputs: Record<string, OutputMapping>;
};

// ---------------------------------------------------------------- a run against the measurement
/** GET /api/runs/{run_id}/measured?signals=a,b&max_points=N -> 200 (422 at `run_id`: no reference). */
export type MeasuredComparison = S["MeasuredComparison"];
/** One compared signal; its differences are null when the run and the measurement do not overlap. */
export type MeasuredSignal = S["MeasuredSignal"];

// ---------------------------------------------------------------- calibration
/** GET /api/calibration-parameters?machine=NAME -> one per calibratable parameter. */
export type CalibrationParameter = S["CalibrationParameter"];
/** GET /api/calibrations -> one per calibration. */
export type CalibrationSummary = S["CalibrationSummary"];
/** POST /api/calibrations (202), GET /api/calibrations/{calibration_id}. */
export type Calibration = S["Calibration"];
export type CalibrationResult = S["CalibrationResult"];
/** GET /api/calibrations/{calibration_id}/overlay?max_points=N -> 200 (409 before the calibration is done). */
export type CalibrationOverlay = S["CalibrationOverlay"];

export type CalibrationMethod = "least_squares" | "differential_evolution";

/**
 * The calibration document: `document` of POST /api/calibrations (the body is the schema's
 * `CalibrationDocument`, whose `document` is a `dict` the server checks), as the form builds it.
 */
export type CalibrationDocumentBody = {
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
};
