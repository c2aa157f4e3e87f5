/**
 * The study document built from the form (POST/PUT /api/studies): the browser's checks
 * (numbers, min < max, inside the declared range) reported at the dotted fields the server's
 * 422s name, and the document when nothing blocks.
 */
import type { StudyDocumentBody, StudyParameterInfo } from "../api/types";
import {
  NUMERIC,
  type ParamRow,
  type StudyDesign,
  type StudyDistribution,
  type StudyForm,
  type StudyScale,
  isSampled,
  listOf,
  paramField,
  rowFields,
} from "./studyForm";

function num(text: string): number | null {
  const t = text.trim();
  if (t === "") return null;
  const n = Number(t);
  return Number.isFinite(n) ? n : Number.NaN;
}

function rangeCheck(v: number, info: StudyParameterInfo | undefined, log: boolean): string {
  if (!info) return "";
  if (info.minimum !== null && v < info.minimum) return `below the declared minimum ${info.minimum}`;
  if (info.maximum !== null && v > info.maximum) return `above the declared maximum ${info.maximum}`;
  if ((info.positive || log) && v <= 0) return log ? "a log scale needs values above 0" : "must be above 0";
  return "";
}

export interface BuiltStudy {
  doc: StudyDocumentBody | null; // null: some input cannot be sent (text that is not a number)
  errors: Record<string, string>; // the browser's messages, at their fields
}

/**
 * The document from the inputs, with the browser's checks. Text that is not a number stops the
 * save; a value out of its declared range or min >= max is reported but still sent (the server
 * is the authority and reports it with every other mistake).
 */
export function buildStudy(form: StudyForm, infos: readonly StudyParameterInfo[]): BuiltStudy {
  const errors: Record<string, string> = {};
  let blocking = false;
  const bad = (field: string, msg: string, blocks = false) => {
    errors[field] = errors[field] ? `${errors[field]}; ${msg}` : msg;
    if (blocks) blocking = true;
  };
  const int = (field: string, text: string, min: number): number | undefined => {
    const n = num(text);
    if (n === null) {
      bad(field, "required", true);
      return undefined;
    }
    if (!Number.isInteger(n)) {
      bad(field, "a whole number", true);
      return undefined;
    }
    if (n < min) bad(field, `at least ${min}`);
    return n;
  };
  if (!form.name.trim()) bad("study.name", "required");
  if (!form.campaign) bad("study.campaign", "choose a campaign");
  if (!form.params.length) bad("parameters", "add at least one parameter");
  const seed = int("space.seed", form.seed, 0);
  const samples = isSampled(form.design) ? int("space.samples", form.samples, 1) : undefined;
  const seen = new Set<string>();
  const parameters = form.params.map((row, i) => {
    const p = buildParam(form.design, row, i, infos, bad);
    if (p.key && seen.has(p.key)) bad(paramField(i, "key"), "already varied in another row");
    seen.add(p.key);
    return p;
  });
  if (form.design === "list" && parameters.length > 1) {
    const lens = new Set(parameters.map((p) => p.values?.length ?? 0));
    if (lens.size > 1) bad("parameters", "every parameter of a list needs as many values");
  }
  const every = num(form.traceEvery);
  if (every === null || Number.isNaN(every) || every <= 0) bad("outputs.trace_every_s", "a time above 0 [s]", every !== null);
  const ppt = int("execution.points_per_task", form.pointsPerTask, 0);
  if (blocking) return { doc: null, errors };
  const doc: StudyDocumentBody = {
    study: { name: form.name.trim(), description: form.description, campaign: form.campaign },
    space: { design: form.design, seed: seed ?? 0, ...(samples !== undefined ? { samples } : {}) },
    parameters,
    outputs: {
      figures: [...form.figures],
      assessments: form.assessments,
      trace_signals: listOf(form.traceSignals),
      trace_every_s: every ?? 0.05,
    },
    execution: { points_per_task: ppt ?? 0 },
  };
  return { doc, errors };
}

type Report = (field: string, msg: string, blocks?: boolean) => void;

/** A `[[parameters]]` table as the form sends it (study_spec.PARAMETER_KEYS; the server checks it). */
type ParameterTable = { key: string; values?: number[]; levels?: number; scale?: StudyScale; distribution?: StudyDistribution } & Partial<
  Record<"min" | "max" | "mean" | "std" | "median" | "sigma" | "mode", number>
>;

const SPREADS = new Set<keyof ParamRow>(["std", "sigma"]);

/** A row's number input (null: empty or not a number, reported). */
function numberInput(text: string, field: string, bad: Report): number | null {
  const v = num(text);
  if (v === null) bad(field, "required");
  else if (Number.isNaN(v)) bad(field, "a number (e.g. 0.5 or 5e-1)", true);
  else return v;
  return null;
}

/** One row's parameter, its checks reported through `bad` (blocks: cannot be sent). */
function buildParam(design: StudyDesign, row: ParamRow, i: number, infos: readonly StudyParameterInfo[], bad: Report): ParameterTable {
  const f = (name: string) => paramField(i, name);
    const info = infos.find((p) => p.key === row.key);
    const p: ParameterTable = { key: row.key.trim() };
    if (!p.key) bad(f("key"), "choose a parameter");
    else if (!info && infos.length) bad(f("key"), "not a parameter of this campaign");
    const fields = rowFields(design, row);
    const log = fields.includes("scale") && row.scale === "log";
    if (fields.includes("values")) {
      const vals = listOf(row.values).map(Number);
      if (!vals.length) bad(f("values"), "give at least one value");
      else if (vals.some((v) => !Number.isFinite(v))) bad(f("values"), "numbers separated by commas", true);
      else {
        const out = vals.map((v) => rangeCheck(v, info, false)).find(Boolean);
        if (out) bad(f("values"), out);
      }
      p.values = vals;
    }
    for (const name of NUMERIC) {
      if (!fields.includes(name)) continue;
      const v = numberInput(row[name] as string, f(name), bad);
      if (v === null) continue;
      p[name as "min"] = v;
      const msg = SPREADS.has(name)
        ? v <= 0
          ? "must be above 0"
          : ""
        : rangeCheck(v, info, log && (name === "min" || name === "max"));
      if (msg) bad(f(name), msg);
    }
    if (p.min !== undefined && p.max !== undefined && !(p.min < p.max)) bad(f("max"), "must be above min");
    if (p.mode !== undefined && p.min !== undefined && p.max !== undefined && (p.mode < p.min || p.mode > p.max)) {
      bad(f("mode"), "must lie between min and max");
    }
    if (fields.includes("levels")) {
      const lv = num(row.levels);
      if (lv === null) bad(f("levels"), "required", true);
      else if (!Number.isInteger(lv)) bad(f("levels"), "a whole number", true);
      else {
        if (lv < 2) bad(f("levels"), "at least 2");
        p.levels = lv;
      }
    }
    if (fields.includes("scale")) p.scale = row.scale;
    if (fields.includes("distribution")) p.distribution = row.distribution;
    return p;
}

/** Parameters grouped by their table (the key's first part) for the picker, filtered by a search. */
