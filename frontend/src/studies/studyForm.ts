/**
 * The study form's model: the inputs' text for a study document (POST/PUT /api/studies), the
 * fields each design needs, the design's point count as the server computes it and the dotted
 * field names the server's 422s name (`parameters[1].min`), so every message lands at its
 * input. The document built from it, with the browser's checks: `studyBuild.ts`.
 */
import { fieldErrorsOf } from "../api/errors";
import type { StudyDocumentBody, StudyParameterInfo } from "../api/types";
import { unitText } from "../forms/bounds";
import { formatNumber, inputNumber } from "./resultColumns";
import { boolOf, numberOf, numbersOf, parametersOf, tableOf, textOf, textsOf } from "./studyDocument";

/*
 * The server's schema does not describe the document (`dict[str, Any]`), so its vocabulary is
 * the form's own: hils.studies.study_spec's DESIGNS, SCALES and DISTRIBUTIONS, which parse_study
 * checks (an unknown one is a 422 at its field).
 */
export const DESIGN_NAMES = ["grid", "list", "random", "lhs", "sobol", "montecarlo", "saltelli", "morris"] as const;
export type StudyDesign = (typeof DESIGN_NAMES)[number];
export const SCALES = ["linear", "log"] as const;
export type StudyScale = (typeof SCALES)[number];
export const DISTRIBUTIONS = ["uniform", "normal", "lognormal", "triangular"] as const;
export type StudyDistribution = (typeof DISTRIBUTIONS)[number];

const oneOf = <T extends string>(choices: readonly T[], v: string | undefined, fallback: T): T =>
  choices.includes(v as T) ? (v as T) : fallback;

export const DESIGNS: { value: StudyDesign; label: string }[] = [
  { value: "grid", label: "Grid (full factorial)" },
  { value: "list", label: "List (given points)" },
  { value: "random", label: "Random (uniform)" },
  { value: "lhs", label: "Latin hypercube" },
  { value: "sobol", label: "Sobol sequence" },
  { value: "montecarlo", label: "Monte Carlo (distributions)" },
  { value: "saltelli", label: "Saltelli (Sobol indices)" },
  { value: "morris", label: "Morris (elementary effects)" },
];

/** The figures a study may record (hils.studies: one number per point). */
export const FIGURES = [
  "duration_s",
  "shaft_torque_peak_Nm",
  "shaft_torque_rms_Nm",
  "swing_energy_in_J",
  "swing_energy_recovered_J",
  "swing_energy_recovered_fraction",
  "electrical_energy_drawn_J",
  "electrical_energy_regenerated_J",
  "boom_stroke_max_m",
  "boom_stroke_min_m",
  "arm_stroke_max_m",
  "arm_stroke_min_m",
  "bucket_stroke_max_m",
  "bucket_stroke_min_m",
];

/** Designs that draw `samples` points (the others enumerate them). */
export function isSampled(design: StudyDesign): boolean {
  return design !== "grid" && design !== "list";
}

/** What `samples` means for a design (its label on the form). */
export function samplesLabel(design: StudyDesign): string {
  if (design === "saltelli") return "Base samples N (points: N × (D + 2))";
  if (design === "morris") return "Trajectories r (points: r × (D + 1))";
  return "Samples";
}

/** One parameter row's inputs (text as typed). */
export interface ParamRow {
  key: string;
  useValues: boolean; // grid: a list of values instead of min/max/levels
  values: string; // comma or space separated
  min: string;
  max: string;
  levels: string;
  scale: StudyScale;
  distribution: StudyDistribution;
  mean: string;
  std: string;
  median: string;
  sigma: string;
  mode: string;
}

export interface StudyForm {
  name: string;
  description: string;
  campaign: string;
  design: StudyDesign;
  samples: string;
  seed: string;
  params: ParamRow[];
  figures: string[];
  assessments: boolean;
  traceSignals: string; // comma or space separated
  traceEvery: string;
  pointsPerTask: string;
}

export function newParamRow(key = ""): ParamRow {
  return {
    key,
    useValues: false,
    values: "",
    min: "",
    max: "",
    levels: "3",
    scale: "linear",
    distribution: "uniform",
    mean: "",
    std: "",
    median: "",
    sigma: "",
    mode: "",
  };
}

export function newForm(campaign: string): StudyForm {
  return {
    name: "",
    description: "",
    campaign,
    design: "grid",
    samples: "32",
    seed: "0",
    params: [],
    // the server's defaults (studies/study_spec.py DEFAULT_FIGURES) and the recovered fraction
    figures: [
      "shaft_torque_peak_Nm",
      "shaft_torque_rms_Nm",
      "swing_energy_in_J",
      "swing_energy_recovered_J",
      "swing_energy_recovered_fraction",
      "electrical_energy_drawn_J",
      "electrical_energy_regenerated_J",
    ],
    assessments: true,
    traceSignals: "",
    traceEvery: "0.05",
    pointsPerTask: "0", // automatic: about 8 tasks per worker
  };
}

const str = (v: number | undefined | null): string => (v === undefined || v === null ? "" : inputNumber(v));

/** The inputs' text for a stored document (read field by field: its type is the server's `dict`). */
export function formOf(doc: StudyDocumentBody): StudyForm {
  const head = tableOf(doc, "study");
  const space = tableOf(doc, "space");
  const outputs = tableOf(doc, "outputs");
  const execution = tableOf(doc, "execution");
  const defaults = newForm(textOf(head, "campaign") ?? "");
  return {
    name: textOf(head, "name") ?? "",
    description: textOf(head, "description") ?? "",
    campaign: defaults.campaign,
    design: oneOf(DESIGN_NAMES, textOf(space, "design"), "grid"),
    samples: str(numberOf(space, "samples")),
    seed: str(numberOf(space, "seed") ?? 0),
    params: parametersOf(doc).map((p) => {
      const values = numbersOf(p, "values");
      return {
        key: textOf(p, "key") ?? "",
        useValues: values !== undefined,
        values: (values ?? []).map(inputNumber).join(", "),
        min: str(numberOf(p, "min")),
        max: str(numberOf(p, "max")),
        levels: str(numberOf(p, "levels")),
        scale: oneOf(SCALES, textOf(p, "scale"), "linear"),
        distribution: oneOf(DISTRIBUTIONS, textOf(p, "distribution"), "uniform"),
        mean: str(numberOf(p, "mean")),
        std: str(numberOf(p, "std")),
        median: str(numberOf(p, "median")),
        sigma: str(numberOf(p, "sigma")),
        mode: str(numberOf(p, "mode")),
      };
    }),
    // absent: the server's defaults (study_spec.StudyOutputs)
    figures: textsOf(outputs, "figures") ?? defaults.figures.filter((f) => f !== "swing_energy_recovered_fraction"),
    assessments: boolOf(outputs, "assessments") ?? true,
    traceSignals: (textsOf(outputs, "trace_signals") ?? []).join(", "),
    traceEvery: str(numberOf(outputs, "trace_every_s") ?? 0.05),
    pointsPerTask: str(numberOf(execution, "points_per_task") ?? 0),
  };
}

export const listOf = (text: string): string[] =>
  text
    .split(/[\s,;]+/)
    .map((t) => t.trim())
    .filter(Boolean);

/** Which inputs a row shows for a design (and sends). */
export function rowFields(design: StudyDesign, row: ParamRow): (keyof ParamRow)[] {
  if (design === "list") return ["values"];
  if (design === "grid") return row.useValues ? ["values"] : ["min", "max", "levels", "scale"];
  if (design === "montecarlo") {
    if (row.distribution === "normal") return ["distribution", "mean", "std"];
    if (row.distribution === "lognormal") return ["distribution", "median", "sigma"];
    if (row.distribution === "triangular") return ["distribution", "min", "mode", "max"];
    return ["distribution", "min", "max"];
  }
  return ["min", "max", "scale"];
}

export const NUMERIC: (keyof ParamRow)[] = ["min", "max", "mean", "std", "median", "sigma", "mode"];

/** The dotted field of a row's input (what the server's 422 names). */
export const paramField = (i: number, name: string) => `parameters[${i}].${name}`;

const FIELD_TITLES: Record<string, string> = {
  "study.name": "Name",
  "study.description": "Description",
  "study.campaign": "Campaign",
  "space.design": "Design",
  "space.samples": "Samples",
  "space.seed": "Seed",
  parameters: "Parameters",
  "outputs.figures": "Figures",
  "outputs.assessments": "Assessments",
  "outputs.trace_signals": "Trace signals",
  "outputs.trace_every_s": "Trace every [s]",
  "execution.points_per_task": "Points per task",
};
const PARAM_TITLES: Record<string, string> = {
  key: "parameter",
  values: "values",
  min: "min",
  max: "max",
  levels: "levels",
  scale: "scale",
  distribution: "distribution",
  mean: "mean",
  std: "std dev",
  median: "median",
  sigma: "sigma",
  mode: "mode",
};

/** A field as the form's labels name it ("parameters[0].min" -> "torsional_stiffness_N_m_per_rad: min"; "space.samples" -> "Samples"). */
export function fieldTitle(field: string, form: Pick<StudyForm, "params">): string {
  const m = /^parameters\[(\d+)\]\.(\w+)$/.exec(field);
  if (m) {
    const key = form.params[Number(m[1])]?.key ?? "";
    const who = key ? key.slice(key.lastIndexOf(".") + 1) : `parameter ${Number(m[1]) + 1}`;
    return `${who}: ${PARAM_TITLES[m[2]!] ?? m[2]}`;
  }
  return FIELD_TITLES[field] ?? field;
}

/** Every input's dotted field (to place the server's messages). */
export function knownFields(form: StudyForm): string[] {
  const out = [
    "study.name",
    "study.description",
    "study.campaign",
    "space.design",
    "space.samples",
    "space.seed",
    "parameters",
    "outputs.figures",
    "outputs.assessments",
    "outputs.trace_signals",
    "outputs.trace_every_s",
    "execution.points_per_task",
  ];
  form.params.forEach((row, i) => {
    out.push(paramField(i, "key"));
    for (const f of rowFields(form.design, row)) out.push(paramField(i, f));
  });
  return out;
}

/** The form's values as one map of dotted fields (to tell what changed since a save). */
export function flatForm(form: StudyForm): Record<string, string> {
  const out: Record<string, string> = {
    "study.name": form.name,
    "study.description": form.description,
    "study.campaign": form.campaign,
    "space.design": form.design,
    "space.samples": form.samples,
    "space.seed": form.seed,
    parameters: form.params.map((p) => p.key).join(","),
    "outputs.figures": form.figures.join(","),
    "outputs.assessments": String(form.assessments),
    "outputs.trace_signals": form.traceSignals,
    "outputs.trace_every_s": form.traceEvery,
    "execution.points_per_task": form.pointsPerTask,
  };
  form.params.forEach((row, i) => {
    for (const [k, v] of Object.entries(row)) out[paramField(i, k)] = String(v);
  });
  return out;
}

/**
 * A server 422's field (after "document") as the form names it: `loc` ["body", "document",
 * "parameters[1]", "min"] -> "parameters[1].min"; a numeric segment ("parameters", 1) reads the same.
 */
export function studyField(field: string): string {
  return field
    .replace(/^document\./, "")
    .replace(/^document$/, "form")
    .replace(/\.(\d+)(?=\.|$)/g, "[$1]");
}

/** `{field: message}` of a 422 body, in the form's field names. */
export function studyFieldErrors(body: unknown): Record<string, string> {
  const out: Record<string, string> = {};
  for (const [f, m] of Object.entries(fieldErrorsOf(body))) {
    const k = studyField(f);
    out[k] = out[k] ? `${out[k]}; ${m}` : m;
  }
  return out;
}

/** The same for an ApiError's fieldErrors (already `{dotted: message}`). */
export function renameStudyErrors(errors: Record<string, string>): Record<string, string> {
  const out: Record<string, string> = {};
  for (const [f, m] of Object.entries(errors)) {
    const k = studyField(f);
    out[k] = out[k] ? `${out[k]}; ${m}` : m;
  }
  return out;
}

function countOf(design: StudyDesign, row: ParamRow): number | null {
  if (design === "list" || (design === "grid" && row.useValues)) return listOf(row.values).length;
  const n = Number(row.levels);
  return Number.isInteger(n) && n > 0 ? n : null;
}

/**
 * The design's number of points, as the server counts it: grid = the product of each
 * parameter's levels (or values), list = the values' length, saltelli = N × (D + 2), morris =
 * r × (D + 1), the other designs = samples. Null while the inputs do not tell.
 */
export function pointCount(form: Pick<StudyForm, "design" | "samples" | "params">): number | null {
  const d = form.params.length;
  if (form.design === "grid") {
    if (d === 0) return null;
    let n = 1;
    for (const row of form.params) {
      const c = countOf("grid", row);
      if (c === null) return null;
      n *= c;
    }
    return n;
  }
  if (form.design === "list") {
    if (d === 0) return null;
    return Math.max(...form.params.map((row) => listOf(row.values).length));
  }
  const s = Number(form.samples);
  if (!Number.isInteger(s) || s < 1) return null;
  if (form.design === "saltelli") return s * (d + 2);
  if (form.design === "morris") return s * (d + 1);
  return s;
}

export function groupParameters(infos: readonly StudyParameterInfo[], search: string): [string, StudyParameterInfo[]][] {
  const q = search.trim().toLowerCase();
  const groups = new Map<string, StudyParameterInfo[]>();
  for (const p of infos) {
    if (q && !p.key.toLowerCase().includes(q) && !p.description.toLowerCase().includes(q)) continue;
    const table = p.key.includes(".") ? p.key.slice(0, p.key.lastIndexOf(".")) : "(top level)";
    const list = groups.get(table) ?? [];
    list.push(p);
    groups.set(table, list);
  }
  return [...groups.entries()].sort(([a], [b]) => a.localeCompare(b));
}

/** "range > 0 … 1e10 N m/rad · campaign: 5e7 N m/rad" for a parameter (empty: not declared). */
export function declaredRange(info: StudyParameterInfo | undefined): string {
  if (!info) return "";
  const n = (v: number) => formatNumber(v);
  const lo = info.minimum !== null ? (info.positive && info.minimum <= 0 ? "> 0" : n(info.minimum)) : info.positive ? "> 0" : "−∞";
  const hi = info.maximum !== null ? n(info.maximum) : "∞";
  const u = unitText(info.unit);
  const unit = u ? ` ${u}` : "";
  const val = info.value !== null ? ` · campaign: ${n(info.value)}${unit}` : info.default !== null ? ` · default: ${n(info.default)}${unit}` : "";
  return `range ${lo} … ${hi}${unit}${val}`;
}
