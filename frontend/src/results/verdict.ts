/**
 * Pure helpers of the test-result views (run page, campaign history, bench queue): the words
 * and colour classes of verdicts and assessment results, measured values and bounds with their
 * units, an assessment's time window, the trend series of one assessment over a campaign's
 * judged runs, and counts per verdict. No DOM here (vitest: test/results.test.ts).
 */
import type { components } from "../api/schema";

type S = components["schemas"];
export type Verdict = "pass" | "fail" | "error";
export type ResultAssessment = S["ResultAssessment"];
export type TestResultDocument = S["TestResultDocument"];
export type CampaignHistory = S["CampaignHistory"];
export type HistoryRun = S["HistoryRun"];
export type AssessmentsSummary = S["AssessmentsSummary"];
export type RunStep = S["RunStep"];

/** The verdict as the badge says it ("judging…" while it is judged, "not judged" otherwise). */
export function verdictText(verdict: string | null | undefined, judging = false): string {
  if (verdict === "pass" || verdict === "fail" || verdict === "error") return verdict.toUpperCase();
  return judging ? "judging…" : "not judged";
}

/** The CSS class of a verdict or result: r-pass, r-fail, r-error, r-warn (a failed warning),
 * r-none (prefixed: the console's `.error` is a message box). */
export function resultClass(result: string | null | undefined, severity?: string): string {
  if (result === "fail" && severity === "warning") return "r-warn";
  if (result === "pass" || result === "fail" || result === "error") return `r-${result}`;
  return "r-none";
}

/** A result in words, a failed warning said as such. */
export function resultText(result: string, severity?: string): string {
  return result === "fail" && severity === "warning" ? "fail (warning)" : result;
}

/** The counts after the verdict: "6 assessments: 5 passed, 1 failed, 0 errors (1 warning)". */
export function summaryText(s: AssessmentsSummary | null | undefined): string {
  if (!s) return "";
  const n = (k: number, one: string, many: string) => `${k} ${k === 1 ? one : many}`;
  const warn = s.warnings ? ` (${n(s.warnings, "warning", "warnings")})` : "";
  return `${n(s.total, "assessment", "assessments")}: ${s.passed} passed, ${s.failed} failed, ${n(s.errors, "error", "errors")}${warn}`;
}

/** A number for a table: 4 significant digits, no exponent for ordinary magnitudes. */
export function num(v: number | null | undefined): string {
  if (v == null || !Number.isFinite(v)) return "–";
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e6 || a < 1e-3) return v.toExponential(3);
  const digits = Math.max(0, 3 - Math.floor(Math.log10(a)));
  return v.toFixed(Math.min(digits, 4)).replace(/(\.\d*?)0+$/, "$1").replace(/\.$/, "");
}

/** A value with its unit ("612.3 N m"; "–" when nothing was measured). */
export function withUnit(v: number | null | undefined, unit: string): string {
  const t = num(v);
  return t === "–" || !unit ? t : `${t} ${unit}`;
}

/** The bound in words: "≤ 700 N m", "≥ 0.2", "−0.5 … 0.5 rad/s", "–" (none). */
export function boundText(min: number | null | undefined, max: number | null | undefined, unit: string): string {
  const u = unit ? ` ${unit}` : "";
  if (min != null && max != null) return `${num(min)} … ${num(max)}${u}`;
  if (max != null) return `≤ ${num(max)}${u}`;
  if (min != null) return `≥ ${num(min)}${u}`;
  return "–";
}

/** The window an assessment judged [s]: its own window_s, else its step's judged times. */
export function assessmentWindow(a: ResultAssessment, steps: ReadonlyArray<{ name: string; start_s?: number | null; end_s?: number | null }>): [number, number] | null {
  const w = a.window_s;
  if (w && w.length === 2 && w[0] != null && w[1] != null && w[1] >= w[0]) return [w[0], w[1]];
  const st = steps.find((s) => s.name === a.step);
  if (st && st.start_s != null && st.end_s != null && st.end_s >= st.start_s) return [st.start_s, st.end_s];
  return null;
}

/** The trace window to fetch around a judged window: a margin each side (20 %, ≥ 0.2 s). */
export function paddedWindow(w: [number, number]): [number, number] {
  const pad = Math.max(0.2, 0.2 * (w[1] - w[0]));
  return [Math.max(0, w[0] - pad), w[1] + pad];
}

/** The horizontal lines of a bound on the signal's plot: both signs for an |x| statistic. */
export interface BoundLine {
  value: number;
  label: string;
  below: boolean; // its label under the line (a lower bound, the negative side of an |x| one)
}

export function boundLines(a: Pick<ResultAssessment, "bound" | "statistic">): BoundLine[] {
  const out: BoundLine[] = [];
  const abs = (a.statistic ?? "").includes("abs");
  const add = (v: number | null | undefined, label: string) => {
    if (v == null || !Number.isFinite(v)) return;
    const text = abs ? `|x| ${label} ${num(v)}` : `${label} ${num(v)}`;
    out.push({ value: v, label: text, below: abs ? v < 0 : label === "min" });
    if (abs && v !== 0) out.push({ value: -v, label: text, below: -v < 0 });
  };
  add(a.bound.max, "max");
  add(a.bound.min, "min");
  return out;
}

/** One assessment's trend over a campaign's judged runs, oldest first (x = run order, 1..n). */
export interface Trend {
  id: string;
  title: string;
  unit: string;
  boundMin: number | null;
  boundMax: number | null;
  x: number[];
  measured: (number | null)[];
  results: string[]; // pass, fail, error; "" where the run did not have this assessment
  runIds: string[];
  modes: string[];
  createdAt: string[];
  verdicts: string[];
  versions: (number | null)[]; // the campaign version each run ran (null: before versions)
}

export function trendOf(history: CampaignHistory, id: string): Trend {
  const info = history.assessments.find((a) => a.id === id);
  const runs = [...history.runs].reverse(); // the API gives newest first
  const t: Trend = {
    id,
    title: info?.title ?? id,
    unit: info?.unit ?? "",
    boundMin: info?.bound_min ?? null,
    boundMax: info?.bound_max ?? null,
    x: [],
    measured: [],
    results: [],
    runIds: [],
    modes: [],
    createdAt: [],
    verdicts: [],
    versions: [],
  };
  runs.forEach((r, i) => {
    const a = r.assessments.find((x) => x.id === id);
    t.x.push(i + 1);
    t.measured.push(a && a.measured != null && Number.isFinite(a.measured) ? a.measured : null);
    t.results.push(a?.result ?? "");
    t.runIds.push(r.run_id);
    t.modes.push(r.mode);
    t.createdAt.push(r.created_at);
    t.verdicts.push(r.verdict);
    t.versions.push(r.campaign_version ?? null);
  });
  return t;
}

/** Where the campaign's version changes between two runs of a trend: a mark between them
 * (x = i + 0.5) named after the new version. */
export function versionChanges(t: Pick<Trend, "x" | "versions">): Array<{ x: number; label: string }> {
  const out: Array<{ x: number; label: string }> = [];
  for (let i = 1; i < t.versions.length; i++) {
    const v = t.versions[i];
    if (v !== t.versions[i - 1] && v != null) out.push({ x: (t.x[i] ?? i + 1) - 0.5, label: `v${v}` });
  }
  return out;
}

/** The values of one result only (null elsewhere): a series of points in that colour. */
export function pointsOf(t: Trend, result: string): (number | null)[] {
  return t.measured.map((v, i) => (t.results[i] === result ? v : null));
}

/** A y range that shows the data and the bound lines, with a margin. */
export function rangeWith(values: ReadonlyArray<number | null | undefined>, lines: ReadonlyArray<number>): [number, number] {
  let lo = Number.POSITIVE_INFINITY;
  let hi = Number.NEGATIVE_INFINITY;
  for (const v of [...values, ...lines]) {
    if (v == null || !Number.isFinite(v)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (lo === Number.POSITIVE_INFINITY) return [0, 1];
  if (lo === hi) {
    const d = Math.abs(lo) * 0.1 || 1;
    return [lo - d, hi + d];
  }
  const pad = 0.22 * (hi - lo); // a line at the edge keeps ~18 px for its label (a 130 px plot)
  return [lo - pad, hi + pad];
}

/** Counts per verdict in a fixed order (pass, fail, error, then "none" and any other). */
export function verdictCounts(counts: Record<string, number>): Array<[string, number]> {
  const order = ["pass", "fail", "error", "none"];
  const keys = [...order.filter((k) => k in counts), ...Object.keys(counts).filter((k) => !order.includes(k)).sort()];
  return keys.map((k) => [k, counts[k] ?? 0]);
}

/** The verdicts of a queue item's runs: "pass 2 · fail 1" (null: "not judged"). */
export function verdictTally(verdicts: ReadonlyArray<string | null>): string {
  const c: Record<string, number> = {};
  for (const v of verdicts) c[v ?? "none"] = (c[v ?? "none"] ?? 0) + 1;
  return verdictCounts(c)
    .map(([k, n]) => `${k === "none" ? "not judged" : k} ${n}`)
    .join(" · ");
}
