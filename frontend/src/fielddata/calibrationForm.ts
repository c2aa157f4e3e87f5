/**
 * The new-calibration form: the texts typed, named by the document's fields
 * (`calibration.cycle`, `parameters[0].min`, `signals[1].weight`), and the document it sends
 * (POST /api/calibrations {document}). A parameter row is prefilled from its declaration
 * (GET /api/calibration-parameters: min, max, and the machine file's value as the initial).
 */
import { placeFieldErrors } from "../api/errors";
import type { CalibrationDocumentBody, CalibrationMethod, CalibrationParameter } from "./types";

export interface ParameterRow {
  key: string;
  min: string;
  max: string;
  initial: string;
}

export interface SignalRow {
  name: string;
  use: boolean;
  weight: string;
}

export interface CalibrationForm {
  name: string;
  machine: string;
  cycle: string;
  window_start_s: string;
  window_end_s: string;
  dt_s: string;
  method: "" | CalibrationMethod;
  max_evaluations: string;
  delay: "estimate" | "fixed";
  delay_s: string;
  parameters: ParameterRow[];
  signals: SignalRow[];
}

export function newCalibrationForm(machine = "", cycle = ""): CalibrationForm {
  return {
    name: "",
    machine,
    cycle,
    window_start_s: "",
    window_end_s: "",
    dt_s: "",
    method: "",
    max_evaluations: "",
    delay: "estimate",
    delay_s: "",
    parameters: [],
    signals: [],
  };
}

const text = (v: number | null | undefined) => (v === null || v === undefined ? "" : String(v));

/** A parameter row as declared: its range and the machine file's value as the start. */
export function parameterRowOf(info: CalibrationParameter): ParameterRow {
  return { key: info.key, min: text(info.min), max: text(info.max), initial: text(info.value) };
}

/** Signal rows of a cycle's measured reference signals, all used, default weights. */
export function signalRowsOf(referenceSignals: string[]): SignalRow[] {
  return referenceSignals.map((name) => ({ name, use: true, weight: "" }));
}

/** The index of each used signal row in the document's `signals` (null: not sent). */
export function signalIndexes(rows: SignalRow[]): (number | null)[] {
  let k = 0;
  return rows.map((r) => (r.use ? k++ : null));
}

export function calibrationFieldNames(form: CalibrationForm): string[] {
  const names = [
    "calibration.name",
    "calibration.machine",
    "calibration.cycle",
    "calibration.window_s[0]",
    "calibration.window_s[1]",
    "calibration.dt_s",
    "calibration.method",
    "calibration.max_evaluations",
    "calibration.delay",
  ];
  form.parameters.forEach((_, i) => {
    names.push(`parameters[${i}].key`, `parameters[${i}].min`, `parameters[${i}].max`, `parameters[${i}].initial`);
  });
  for (const k of signalIndexes(form.signals)) if (k !== null) names.push(`signals[${k}].name`, `signals[${k}].weight`);
  return names;
}

function num(t: string, field: string, errors: Record<string, string>, integer = false): number | undefined {
  const s = t.trim();
  if (!s) return undefined;
  const v = Number(s);
  if (!Number.isFinite(v) || (integer && !Number.isInteger(v))) {
    errors[field] = `"${s}" is not ${integer ? "a whole number" : "a number"}`;
    return undefined;
  }
  return v;
}

/** The document of the form (empty fields left out: the server's defaults) and the form's own errors. */
export function calibrationDocumentOf(form: CalibrationForm): { document: CalibrationDocumentBody; errors: Record<string, string> } {
  const errors: Record<string, string> = {};
  const c: CalibrationDocumentBody["calibration"] = { name: form.name.trim(), machine: form.machine, cycle: form.cycle };
  const w0 = num(form.window_start_s, "calibration.window_s[0]", errors);
  const w1 = num(form.window_end_s, "calibration.window_s[1]", errors);
  if ((w0 === undefined) !== (w1 === undefined) && !errors["calibration.window_s[0]"] && !errors["calibration.window_s[1]"]) {
    errors[w0 === undefined ? "calibration.window_s[0]" : "calibration.window_s[1]"] = "a window needs its start and its end";
  } else if (w0 !== undefined && w1 !== undefined) {
    c.window_s = [w0, w1];
  }
  const dt = num(form.dt_s, "calibration.dt_s", errors);
  if (dt !== undefined) c.dt_s = dt;
  if (form.method) c.method = form.method;
  const maxEval = num(form.max_evaluations, "calibration.max_evaluations", errors, true);
  if (maxEval !== undefined) c.max_evaluations = maxEval;
  if (form.delay === "estimate") c.delay = "estimate";
  else {
    const d = num(form.delay_s, "calibration.delay", errors);
    if (d === undefined && !errors["calibration.delay"]) errors["calibration.delay"] = "a fixed delay needs its value in s";
    if (d !== undefined) c.delay = d;
  }
  const parameters = form.parameters.map((p, i) => {
    const out: CalibrationDocumentBody["parameters"][number] = { key: p.key };
    const min = num(p.min, `parameters[${i}].min`, errors);
    const max = num(p.max, `parameters[${i}].max`, errors);
    const initial = num(p.initial, `parameters[${i}].initial`, errors);
    if (min !== undefined) out.min = min;
    if (max !== undefined) out.max = max;
    if (initial !== undefined) out.initial = initial;
    return out;
  });
  const signals: CalibrationDocumentBody["signals"] = [];
  for (const s of form.signals) {
    if (!s.use) continue;
    const out: CalibrationDocumentBody["signals"][number] = { name: s.name };
    const w = num(s.weight, `signals[${signals.length}].weight`, errors);
    if (w !== undefined) out.weight = w;
    signals.push(out);
  }
  return { document: { calibration: c, parameters, signals }, errors };
}

/**
 * placeFieldErrors for this form, which also puts an error naming a list or a pair
 * (`signals`, `calibration.window_s`) at its first element's input.
 */
export function placeCalibrationErrors(errors: Record<string, string>, known: readonly string[]) {
  const remapped: Record<string, string> = {};
  for (const [f, m] of Object.entries(errors)) {
    const first = known.includes(f) || known.some((k) => k.startsWith(`${f}.`)) ? undefined : known.find((k) => k.startsWith(`${f}[`));
    const to = first ?? f;
    remapped[to] = remapped[to] ? `${remapped[to]}; ${m}` : m;
  }
  return placeFieldErrors(remapped, known);
}
