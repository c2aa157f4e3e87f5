/**
 * The test sequence of the campaign form: `[sequence]`, `[[steps]]` and `[[assessments]]` of the
 * campaign document (docs/test-sequences.md) as an editable model of texts, and back.
 *
 * The keys and rules are the server's (backend/hils/realtime/sequence_steps.py KIND_KEYS,
 * backend/hils/realtime/assessment_spec.py KIND_KEYS): the form only parses numbers and leaves
 * empty optional keys out (the server's defaults apply); every other check is the server's, whose
 * 422 names `steps[i].key`, `steps[i].points[j][k]`, `assessments[i].key`, `sequence.settable`.
 * A campaign without steps and assessments sends neither (its cycle is played as before).
 */
import {
  ASSESSMENT_COMMON,
  ASSESSMENT_KEYS,
  ASSESSMENT_KINDS,
  type AssessmentKind,
  BOUNDED,
  type KeySpec,
  LIMIT_NAMES,
  STEP_KEYS,
  STEP_KINDS,
  type StepKind,
} from "./sequenceSpec";

export * from "./sequenceSpec";

export interface StepModel {
  uid: number;
  kind: StepKind;
  name: string;
  fields: Record<string, string>; // key -> text ("true"/"false" for bools)
  points: [string, string][]; // speed_profile: [t_s, rad/s]
  extra: Record<string, unknown>; // keys the form does not know (kept, the server names them)
}

export interface AssessmentModel {
  uid: number;
  kind: AssessmentKind;
  step: string; // a step name, "" the whole run
  fields: Record<string, string>; // common + kind keys + min, max, limit, window_t0, window_t1
  extra: Record<string, unknown>;
}

export interface SequenceModel {
  settable: string[];
  steps: StepModel[];
  assessments: AssessmentModel[];
}

let nextUid = 1;
const uid = () => nextUid++;

const text = (v: unknown): string => (v === undefined || v === null ? "" : typeof v === "boolean" ? String(v) : String(v));

function isKind<T extends string>(list: readonly T[], v: unknown): v is T {
  return typeof v === "string" && (list as readonly string[]).includes(v);
}

export const stepKeys = (kind: StepKind): string[] => [...STEP_KEYS[kind].map((k) => k.key), ...(kind === "speed_profile" ? ["points"] : [])];
const ASSESS_BOUND_KEYS = ["min", "max", "limit"];
export const assessmentKeys = (kind: AssessmentKind): string[] => [
  ...ASSESSMENT_COMMON.map((k) => k.key),
  "step",
  "window_s",
  ...ASSESSMENT_KEYS[kind].map((k) => k.key),
  ...(BOUNDED[kind].bounds ? (BOUNDED[kind].limit ? ASSESS_BOUND_KEYS : ["min", "max"]) : []),
];

/** A new step of a kind, with the values a test usually starts from. */
export function newStep(kind: StepKind, existing: readonly StepModel[]): StepModel {
  const names = new Set(existing.map((s) => s.name));
  let n = existing.length + 1;
  while (names.has(`${kind.replace("_", " ")} ${n}`)) n++;
  const fields: Record<string, string> = {};
  if (kind === "hold") Object.assign(fields, { duration_s: "1.0", speed_rad_per_s: "0" });
  if (kind === "wait") Object.assign(fields, { signal: "motor_speed_rad_per_s", op: "<", level: "0.5", abs: "true", hold_s: "0.2", timeout_s: "3.0" });
  if (kind === "fault") Object.assign(fields, { fault: "feedback_loss", duration_s: "0.5" });
  if (kind === "cycle") Object.assign(fields, { repetitions: "1" });
  return {
    uid: uid(),
    kind,
    name: `${kind.replace("_", " ")} ${n}`,
    fields,
    points: kind === "speed_profile" ? [["0", "0"], ["1", "100"], ["2", "0"]] : [],
    extra: {},
  };
}

export function newAssessment(kind: AssessmentKind, step: string, existing: readonly AssessmentModel[]): AssessmentModel {
  const ids = new Set(existing.map((a) => a.fields.id));
  let n = existing.length + 1;
  while (ids.has(`REQ-${String(n).padStart(2, "0")}`)) n++;
  const fields: Record<string, string> = { id: `REQ-${String(n).padStart(2, "0")}` };
  if (kind === "statistic") Object.assign(fields, { signal: "shaft_torque_Nm", statistic: "max_abs" });
  if (kind === "reference") Object.assign(fields, { signal: "shaft_torque_Nm", max: "2.5" });
  if (kind === "event") Object.assign(fields, { expect: "no_trip" });
  if (kind === "energy") Object.assign(fields, { figure: "swing_energy_recovered_fraction" });
  return { uid: uid(), kind, step, fields, extra: {} };
}

/** The model of a campaign document's `sequence`, `steps` and `assessments`. */
export function sequenceOf(doc: Record<string, unknown>): SequenceModel {
  const seq = (doc.sequence ?? {}) as Record<string, unknown>;
  const settable = Array.isArray(seq.settable) ? seq.settable.map(text) : [];
  const steps: StepModel[] = [];
  for (const raw of Array.isArray(doc.steps) ? doc.steps : []) {
    const t = (raw ?? {}) as Record<string, unknown>;
    const kind: StepKind = isKind(STEP_KINDS, t.kind) ? t.kind : "hold";
    const keys = new Set(["name", "kind", ...stepKeys(kind)]);
    const fields: Record<string, string> = {};
    for (const k of STEP_KEYS[kind]) if (k.key in t) fields[k.key] = text(t[k.key]);
    const points: [string, string][] = Array.isArray(t.points)
      ? t.points.map((p) => (Array.isArray(p) ? [text(p[0]), text(p[1])] : ["", ""]))
      : [];
    const extra = Object.fromEntries(Object.entries(t).filter(([k]) => !keys.has(k)));
    if (!isKind(STEP_KINDS, t.kind)) extra.kind = t.kind;
    steps.push({ uid: uid(), kind, name: text(t.name), fields, points, extra });
  }
  const assessments: AssessmentModel[] = [];
  for (const raw of Array.isArray(doc.assessments) ? doc.assessments : []) {
    const t = (raw ?? {}) as Record<string, unknown>;
    const kind: AssessmentKind = isKind(ASSESSMENT_KINDS, t.kind) ? t.kind : "statistic";
    const keys = new Set(["kind", ...assessmentKeys(kind)]);
    const fields: Record<string, string> = {};
    for (const k of assessmentKeys(kind)) {
      if (k === "step" || k === "window_s" || !(k in t)) continue;
      fields[k] = text(t[k]);
    }
    if (Array.isArray(t.window_s)) {
      fields.window_t0 = text(t.window_s[0]);
      fields.window_t1 = text(t.window_s[1]);
    }
    const extra = Object.fromEntries(Object.entries(t).filter(([k]) => !keys.has(k)));
    if (!isKind(ASSESSMENT_KINDS, t.kind)) extra.kind = t.kind;
    assessments.push({ uid: uid(), kind, step: typeof t.step === "string" ? t.step : "", fields, extra });
  }
  return { settable, steps, assessments };
}

export interface BuiltSequence {
  parts: { sequence?: { settable: string[] }; steps?: Record<string, unknown>[]; assessments?: Record<string, unknown>[] };
  errors: Record<string, string>; // text that is not a number, by the server's field names
}

function parseValue(spec: Pick<KeySpec, "kind">, t: string, at: string, errors: Record<string, string>): unknown {
  if (spec.kind === "bool") return t === "true";
  if (spec.kind === "int") {
    const n = Number(t);
    if (!Number.isInteger(n)) errors[at] = "a whole number";
    return n;
  }
  if (spec.kind === "float") {
    const n = Number(t);
    if (t === "" || !Number.isFinite(n)) errors[at] = "a number (e.g. 0.5 or 5e-1)";
    return n;
  }
  return t;
}

/** The document's `sequence`, `steps`, `assessments` (empty ones left out) from the model. */
export function buildSequence(m: SequenceModel): BuiltSequence {
  const errors: Record<string, string> = {};
  const parts: BuiltSequence["parts"] = {};
  const settable = m.settable.map((s) => s.trim()).filter((s) => s !== "");
  if (settable.length) parts.sequence = { settable };
  const steps = m.steps.map((s, i) => {
    const at = `steps[${i}]`;
    const out: Record<string, unknown> = { ...s.extra };
    if (s.name.trim() !== "") out.name = s.name.trim();
    out.kind = s.extra.kind ?? s.kind;
    for (const k of STEP_KEYS[s.kind]) {
      const t = (s.fields[k.key] ?? "").trim();
      if (s.kind === "fault" && k.key === "value" && s.fields.fault !== "speed_offset") continue; // speed_offset only
      if (k.kind === "bool") {
        if (t === "true") out[k.key] = true; // false: the server's default
        continue;
      }
      if (t === "") continue;
      out[k.key] = parseValue(k, t, `${at}.${k.key}`, errors);
    }
    if (s.kind === "speed_profile") {
      out.points = s.points.map((p, j) => p.map((c, k) => parseValue({ kind: "float" }, c.trim(), `${at}.points[${j}][${k}]`, errors)));
    }
    return out;
  });
  if (steps.length) parts.steps = steps;
  const assessments = m.assessments.map((a, i) => {
    const at = `assessments[${i}]`;
    const out: Record<string, unknown> = { ...a.extra };
    const f = a.fields;
    const put = (spec: KeySpec) => {
      const t = (f[spec.key] ?? "").trim();
      if (spec.kind === "bool") {
        if (t === "true") out[spec.key] = true;
        return;
      }
      if (t !== "") out[spec.key] = parseValue(spec, t, `${at}.${spec.key}`, errors);
    };
    put(ASSESSMENT_COMMON[0]!);
    put(ASSESSMENT_COMMON[1]!);
    out.kind = a.extra.kind ?? a.kind;
    if (a.step !== "") out.step = a.step;
    put(ASSESSMENT_COMMON[2]!);
    const w0 = (f.window_t0 ?? "").trim();
    const w1 = (f.window_t1 ?? "").trim();
    if (w0 !== "" || w1 !== "") {
      out.window_s = [parseValue({ kind: "float" }, w0, `${at}.window_s`, errors), parseValue({ kind: "float" }, w1, `${at}.window_s`, errors)];
    }
    for (const spec of ASSESSMENT_KEYS[a.kind]) put(spec);
    if (BOUNDED[a.kind].bounds) {
      const limit = BOUNDED[a.kind].limit ? (f.limit ?? "").trim() : "";
      if (limit === "") {
        put({ key: "min", label: "", kind: "float" });
        put({ key: "max", label: "", kind: "float" });
      } else out.limit = limit; // the bound is the limit's level: min and max do not apply
    }
    return out;
  });
  if (assessments.length) parts.assessments = assessments;
  return { parts, errors };
}

/** The form's field names of the model (the server's: where its messages are placed). */
export function sequenceFieldNames(m: SequenceModel): string[] {
  const out = ["sequence.settable", "steps"];
  m.steps.forEach((s, i) => {
    out.push(`steps[${i}]`, `steps[${i}].name`, `steps[${i}].kind`);
    for (const k of stepKeys(s.kind)) out.push(`steps[${i}].${k}`);
    for (let j = 0; j < s.points.length; j++) out.push(`steps[${i}].points[${j}]`, `steps[${i}].points[${j}][0]`, `steps[${i}].points[${j}][1]`);
  });
  out.push("assessments");
  m.assessments.forEach((a, i) => {
    out.push(`assessments[${i}]`, `assessments[${i}].kind`);
    for (const k of assessmentKeys(a.kind)) out.push(`assessments[${i}].${k}`);
  });
  return out;
}

/** The model as `{field: text}` (to tell which field changed since a save: its message goes). */
export function flatSequence(m: SequenceModel): Record<string, string> {
  const out: Record<string, string> = { "sequence.settable": m.settable.join("\n") };
  m.steps.forEach((s, i) => {
    out[`steps[${i}]`] = `${s.uid}`;
    out[`steps[${i}].name`] = s.name;
    out[`steps[${i}].kind`] = s.kind;
    for (const [k, v] of Object.entries(s.fields)) out[`steps[${i}].${k}`] = v;
    out[`steps[${i}].points`] = s.points.map((p) => p.join(",")).join(";");
    s.points.forEach((p, j) => {
      out[`steps[${i}].points[${j}][0]`] = p[0];
      out[`steps[${i}].points[${j}][1]`] = p[1];
    });
  });
  m.assessments.forEach((a, i) => {
    out[`assessments[${i}]`] = `${a.uid}`;
    out[`assessments[${i}].kind`] = a.kind;
    out[`assessments[${i}].step`] = a.step;
    for (const [k, v] of Object.entries(a.fields)) out[`assessments[${i}].${k}`] = v;
    out[`assessments[${i}].window_s`] = `${a.fields.window_t0 ?? ""},${a.fields.window_t1 ?? ""}`;
  });
  return out;
}

/** Move item `i` of a list by `by` (-1 up, +1 down); the list unchanged at its ends. */
export function move<T>(list: readonly T[], i: number, by: -1 | 1): T[] {
  const j = i + by;
  if (i < 0 || i >= list.length || j < 0 || j >= list.length) return [...list];
  const out = [...list];
  [out[i], out[j]] = [out[j]!, out[i]!];
  return out;
}

/**
 * Rename a step: the assessments judged on it follow (they name it by its name). Removing a
 * step leaves its assessments naming it (the server then says the step is unknown) unless
 * `dropAssessments`.
 */
export function renameStep(m: SequenceModel, i: number, name: string): SequenceModel {
  const old = m.steps[i]?.name;
  return {
    ...m,
    steps: m.steps.map((s, k) => (k === i ? { ...s, name } : s)),
    assessments: m.assessments.map((a) => (old !== undefined && a.step === old && old !== "" ? { ...a, step: name } : a)),
  };
}

export function removeStep(m: SequenceModel, i: number, dropAssessments: boolean): SequenceModel {
  const name = m.steps[i]?.name;
  return {
    ...m,
    steps: m.steps.filter((_, k) => k !== i),
    assessments: dropAssessments ? m.assessments.filter((a) => a.step !== name) : m.assessments,
  };
}

/** The assessments grouped by step name in step order, then "" (the whole run), then names
 * of no step (kept, the server names them); each with its index in the document. */
export function assessmentGroups(m: SequenceModel): { step: string; known: boolean; items: { a: AssessmentModel; index: number }[] }[] {
  const groups = new Map<string, { a: AssessmentModel; index: number }[]>();
  for (const s of m.steps) groups.set(s.name, []);
  groups.set("", []);
  m.assessments.forEach((a, index) => {
    const list = groups.get(a.step) ?? [];
    list.push({ a, index });
    groups.set(a.step, list);
  });
  const names = new Set(m.steps.map((s) => s.name));
  return [...groups.entries()].map(([step, items]) => ({ step, known: step === "" || names.has(step), items }));
}

/**
 * The level a `limit` resolves to: the campaign's value of `limits.<name>.<warn|trip>_<unit>`
 * (the form's text), else the bench's default; null when neither is known.
 */
export function resolveLimit(
  limit: string,
  values: Record<string, string>,
  defaults: Record<string, number | null | undefined>,
): { value: number; unit: string; from: "campaign" | "bench default"; path: string } | null {
  const [name, level] = limit.split(".");
  const l = LIMIT_NAMES.find((x) => x.name === name);
  if (!l || (level !== "warn" && level !== "trip")) return null;
  const path = `limits.${name}.${level}_${l.suffix}`;
  const t = (values[path] ?? "").trim();
  if (t !== "" && Number.isFinite(Number(t))) return { value: Number(t), unit: l.unit, from: "campaign", path };
  const d = defaults[path];
  if (d != null) return { value: d, unit: l.unit, from: "bench default", path };
  return null;
}
