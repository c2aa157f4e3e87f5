/**
 * The campaign form's model: the fields of a campaign document (the body of POST/PUT
 * /api/campaigns), their kinds, and the conversion between the document and the inputs' text.
 * Machine parameter overrides are built from GET /api/machines/{name} (see CampaignEditor).
 */
import type { CampaignDocument } from "../api/types";

export type Kind = "text" | "textarea" | "int" | "float" | "bool" | "select";

export interface FieldSpec {
  path: string;
  label: string;
  kind: Kind;
  unit?: string;
  hint?: string;
  options?: string[]; // select: fixed options (dynamic ones are given by the page)
  optional?: boolean; // empty: left out (the server's default applies)
  hilsOnly?: boolean;
}

export const MAIN_FIELDS: FieldSpec[] = [
  { path: "campaign.name", label: "Name", kind: "text", hint: "letters, digits, . - _ ; unique" },
  { path: "campaign.description", label: "Description", kind: "textarea", optional: true },
  { path: "campaign.mode", label: "Mode", kind: "select", options: ["hils", "simulation"] },
  { path: "campaign.machine", label: "Machine", kind: "select" },
  { path: "campaign.cycle", label: "Cycle", kind: "select" },
  { path: "campaign.repetitions", label: "Repetitions", kind: "int", hint: "cycles back to back" },
  { path: "solver.dt_s", label: "Step dt", kind: "float", unit: "s", hint: "hils: the bench period" },
  { path: "solver.scheme", label: "Scheme", kind: "select", options: ["monolithic", "cosim"] },
  { path: "bench.name", label: "Bench", kind: "select", hilsOnly: true },
  { path: "bench.start_virtual", label: "Start the virtual bench", kind: "bool", hilsOnly: true },
  { path: "bench.inertia_compensation", label: "Inertia compensation", kind: "bool", hilsOnly: true },
  { path: "bench.delay_compensation_s", label: "Delay compensation", kind: "float", unit: "s", hilsOnly: true },
  { path: "realtime.cpu", label: "Worker CPU", kind: "int", hilsOnly: true },
  { path: "realtime.fifo_priority", label: "SCHED_FIFO priority", kind: "int", hilsOnly: true },
  { path: "realtime.lock_memory", label: "Lock memory", kind: "bool", hilsOnly: true },
];

const LEVEL = (name: string, unit: string, suffix: string, what: string): FieldSpec[] => [
  { path: `limits.${name}.warn_${suffix}`, label: `${what}: warning`, kind: "float", unit, optional: true, hilsOnly: true },
  { path: `limits.${name}.trip_${suffix}`, label: `${what}: trip`, kind: "float", unit, optional: true, hilsOnly: true },
  { path: `limits.${name}.persistence_s`, label: `${what}: persistence`, kind: "float", unit: "s", optional: true, hilsOnly: true },
  { path: `limits.${name}.hysteresis_${suffix}`, label: `${what}: hysteresis`, kind: "float", unit, optional: true, hilsOnly: true, hint: "a warning clears this far below its level" },
];

/** hils.realtime.safety_config's [limits] keys; empty inputs take the supervisor's defaults. */
export const LIMIT_FIELDS: FieldSpec[] = [
  ...LEVEL("motor_speed", "rad/s", "rad_per_s", "Motor speed"),
  ...LEVEL("shaft_torque", "N m", "Nm", "Shaft torque"),
  ...LEVEL("torque_command", "N m", "Nm", "Torque command"),
  ...LEVEL("speed_error", "rad/s", "rad_per_s", "Speed error"),
  { path: "limits.torque_slew_Nm_per_s", label: "Torque slew", kind: "float", unit: "N m/s", optional: true, hilsOnly: true },
  { path: "limits.speed_slew_rad_per_s2", label: "Speed slew", kind: "float", unit: "rad/s²", optional: true, hilsOnly: true },
  { path: "limits.stop_ramp_Nm_per_s", label: "Stop ramp", kind: "float", unit: "N m/s", optional: true, hilsOnly: true },
  { path: "limits.torque_limit_Nm", label: "Torque clamp", kind: "float", unit: "N m", optional: true, hilsOnly: true },
  { path: "limits.speed_limit_rad_per_s", label: "Speed clamp", kind: "float", unit: "rad/s", optional: true, hilsOnly: true },
];

export const ALL_FIELDS = [...MAIN_FIELDS, ...LIMIT_FIELDS];

export type Values = Record<string, string>;

export function newDocument(machine: string, cycle: string, bench: string): CampaignDocument {
  return {
    campaign: { name: "", description: "", mode: "simulation", machine, cycle, repetitions: 1 },
    machine_overrides: {},
    solver: { dt_s: 0.001, scheme: "monolithic" },
    bench: { name: bench, start_virtual: true, inertia_compensation: true, delay_compensation_s: 0.002 },
    realtime: { cpu: 1, fifo_priority: 80, lock_memory: true },
    limits: {},
  };
}

function getPath(obj: unknown, path: string): unknown {
  let cur = obj;
  for (const part of path.split(".")) {
    if (cur === null || typeof cur !== "object") return undefined;
    cur = (cur as Record<string, unknown>)[part];
  }
  return cur;
}

function setPath(obj: Record<string, unknown>, path: string, value: unknown): void {
  const parts = path.split(".");
  let cur = obj;
  for (const part of parts.slice(0, -1)) {
    if (typeof cur[part] !== "object" || cur[part] === null) cur[part] = {};
    cur = cur[part] as Record<string, unknown>;
  }
  cur[parts.at(-1)!] = value;
}

/** The inputs' text for a document. */
export function valuesOf(doc: CampaignDocument): Values {
  const out: Values = {};
  for (const f of ALL_FIELDS) {
    const v = getPath(doc, f.path);
    if (v === undefined || v === null) out[f.path] = "";
    else out[f.path] = String(v);
  }
  return out;
}

/** Limit keys of the document that the form has no input for (kept as they are). */
export function extraLimits(doc: CampaignDocument): Record<string, unknown> {
  const known = new Set(LIMIT_FIELDS.map((f) => f.path.split(".")[1]!));
  const out: Record<string, unknown> = {};
  for (const [k, v] of Object.entries(doc.limits ?? {})) if (!known.has(k)) out[k] = v;
  return out;
}

export interface Built {
  doc: CampaignDocument | null;
  errors: Record<string, string>; // client-side: text that is not a number
}

/** A document from the inputs (numbers parsed; empty optional fields left out). */
export function buildDocument(
  values: Values,
  overrides: Values,
  extra: Record<string, unknown>,
): Built {
  const errors: Record<string, string> = {};
  const doc: Record<string, unknown> = { limits: { ...extra }, machine_overrides: {} };
  for (const f of ALL_FIELDS) {
    const text = (values[f.path] ?? "").trim();
    if (f.kind === "bool") {
      setPath(doc, f.path, text === "true");
      continue;
    }
    if (text === "") {
      if (f.optional || f.kind === "text" || f.kind === "textarea" || f.kind === "select") {
        if (!f.optional) setPath(doc, f.path, "");
        continue;
      }
      errors[f.path] = "required";
      continue;
    }
    if (f.kind === "int") {
      const n = Number(text);
      if (!Number.isInteger(n)) errors[f.path] = "a whole number";
      else setPath(doc, f.path, n);
    } else if (f.kind === "float") {
      const n = Number(text);
      if (!Number.isFinite(n)) errors[f.path] = "a number (e.g. 0.001 or 1e-3)";
      else setPath(doc, f.path, n);
    } else {
      setPath(doc, f.path, text);
    }
  }
  const mo = doc.machine_overrides as Record<string, number>;
  for (const [key, text] of Object.entries(overrides)) {
    const t = text.trim();
    if (t === "") continue;
    const n = Number(t);
    if (!Number.isFinite(n)) errors[`machine_overrides.${key}`] = "a number";
    else mo[key] = n;
  }
  if (Object.keys(errors).length) return { doc: null, errors };
  return { doc: doc as unknown as CampaignDocument, errors };
}
