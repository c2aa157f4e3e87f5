/**
 * The results table's columns and cells: a header that says what a column is and its unit
 * ("p:reducer.torsional_stiffness_N_m_per_rad" with the server's unit token "N_m_per_rad" ->
 * "reducer.torsional_stiffness_N_m_per_rad [N m/rad]"; figures come as "N m", a fraction as
 * "1": no unit shown), numbers at a readable precision, and which columns the plots may use.
 */
import type { ResultColumn, ResultRow } from "../api/types";
import { unitText } from "../forms/bounds";
import { tickLabels } from "../plots/ticks";

const PREFIX: Record<string, string> = { "p:": "parameter", "f:": "figure", "a:": "assessment", "r:": "result" };

/** The column's name without its kind prefix ("p:solver.dt_s" -> "solver.dt_s"). */
export function columnLabel(name: string): string {
  const pre = name.slice(0, 2);
  return pre in PREFIX ? name.slice(2) : name;
}

/** A column's unit as text ("N_m_per_rad" -> "N m/rad"; "" when it has none or is "1"). */
export function columnUnit(c: ResultColumn): string {
  return c.unit && c.unit !== "-" ? unitText(c.unit) : "";
}

/** The header text: the label and the unit in brackets (none when it has no unit). */
export function columnHeader(c: ResultColumn): string {
  const unit = columnUnit(c);
  return `${columnLabel(c.name)}${unit ? ` [${unit}]` : ""}`;
}

/** What the header's tooltip says the column is. */
export function columnKindText(c: ResultColumn): string {
  return PREFIX[c.name.slice(0, 2)] ?? c.kind;
}

const LARGE = 1e6;
const SMALL = 1e-3;

/** `v` in exponent form at `digits` significant digits, no trailing zeros: 5e7, 2.5e7, 2e-5. */
function exponentText(v: number, digits: number): string {
  const [m, e] = v.toExponential(digits - 1).split("e");
  return `${Number(m)}e${Number(e)}`;
}

/**
 * A number at 4 significant digits, in exponent form when very large or small (5e7, 2.5e7,
 * 2e-5; whole numbers below a million as they are; 0.714; 123500): `exponent` forces or
 * forbids that form (a column's numbers read alike).
 */
export function formatNumber(v: number, exponent?: boolean): string {
  if (!Number.isFinite(v)) return String(v);
  const a = Math.abs(v);
  const exp = exponent ?? (a !== 0 && (a < SMALL || a >= LARGE));
  if (exp && a !== 0) return exponentText(v, 4);
  if (Number.isInteger(v) && a < LARGE) return String(v);
  return String(Number(v.toPrecision(4)));
}

/** A cell: a number by formatNumber, text as is, nothing as "–". */
export function formatCell(v: unknown, exponent?: boolean): string {
  if (v === null || v === undefined || v === "") return "–";
  if (typeof v === "boolean") return v ? "yes" : "no";
  if (typeof v === "number") return formatNumber(v, exponent);
  return String(v);
}

/** Whether a column's numbers read best in exponent form (one of them is ≥ 1e6, or all nonzero ones < 1e-3). */
export function exponentColumn(values: readonly unknown[]): boolean {
  const nums = values.filter((v): v is number => typeof v === "number" && Number.isFinite(v) && v !== 0).map(Math.abs);
  if (!nums.length) return false;
  return nums.some((a) => a >= LARGE) || nums.every((a) => a < SMALL);
}

/** An axis' tick labels: exponent form for large or small ticks (3e7, 4e7, not 30000000), else plain with the step's decimals. */
export function axisLabels(ticks: number[]): string[] {
  return exponentColumn(ticks) ? ticks.map((t) => formatNumber(t, true)) : tickLabels(ticks);
}

/** A column's short name for a plot axis: the key's last part ("reducer.torsional_stiffness_N_m_per_rad" -> "torsional_stiffness_N_m_per_rad"). */
export function shortLabel(name: string): string {
  const label = columnLabel(name);
  return label.includes(".") ? label.slice(label.lastIndexOf(".") + 1) : label;
}

/**
 * A label broken into at most `lines` lines of about `width` characters, at "_" or "." (the
 * last line cut with "…" when the text is longer): the parallel plot's axis names.
 */
export function wrapLabel(text: string, width: number, lines: number): string[] {
  const parts = text.split(/(?<=[_.])/);
  const out: string[] = [];
  let cur = "";
  for (const p of parts) {
    if (cur && cur.length + p.length > width) {
      out.push(cur);
      cur = "";
    }
    cur += p;
  }
  if (cur) out.push(cur);
  const wide = out.map((l) => (l.length > width ? `${l.slice(0, width - 1)}…` : l));
  if (wide.length <= lines) return wide;
  const kept = wide.slice(0, lines);
  const last = kept[lines - 1]!;
  kept[lines - 1] = `${last.slice(0, Math.max(1, width - 1))}…`;
  return kept;
}

/** A number as an input's text: full precision, exponent form when large or small (2.5e7, not 25000000). */
export function inputNumber(v: number): string {
  const a = Math.abs(v);
  if (!Number.isFinite(v) || a === 0 || (a >= 1e-4 && a < LARGE)) return String(v);
  return v.toExponential().replace("e+", "e");
}

/** Columns that hold a number per point: what the plots may use. */
export const isNumericColumn = (c: ResultColumn) => c.kind === "parameter" || c.kind === "figure" || c.kind === "assessment" || c.name === "wall_s";

/** The inputs (parameters) and the outputs (figures, assessments' measured values) of a table. */
export function plotColumns(columns: readonly ResultColumn[]): { inputs: ResultColumn[]; outputs: ResultColumn[] } {
  return {
    inputs: columns.filter((c) => c.kind === "parameter"),
    outputs: [
      ...columns.filter((c) => c.kind === "figure"),
      ...columns.filter((c) => c.kind === "assessment"),
      ...columns.filter((c) => c.name === "wall_s"),
    ],
  };
}

/** A row's number in a column (null: missing, text or not finite). */
export function numberAt(row: ResultRow, name: string): number | null {
  const v = row[name];
  return typeof v === "number" && Number.isFinite(v) ? v : null;
}

/** The x/y pairs of a scatter plot (points missing either value are left out) and their ranges. */
export function scatterData(
  rows: readonly ResultRow[],
  x: string,
  y: string,
): { points: { x: number; y: number; index: number }[]; xRange: [number, number]; yRange: [number, number] } {
  const points: { x: number; y: number; index: number }[] = [];
  for (const r of rows) {
    const a = numberAt(r, x);
    const b = numberAt(r, y);
    if (a === null || b === null) continue;
    points.push({ x: a, y: b, index: Number(r.index) });
  }
  return { points, xRange: paddedRange(points.map((p) => p.x)), yRange: paddedRange(points.map((p) => p.y)) };
}

/** [min, max] with 5 % room each side (a single value gets ±1, or ±10 % of itself). */
export function paddedRange(values: readonly number[]): [number, number] {
  if (!values.length) return [0, 1];
  let lo = Math.min(...values);
  let hi = Math.max(...values);
  if (hi === lo) {
    const d = lo === 0 ? 1 : Math.abs(lo) * 0.1;
    return [lo - d, hi + d];
  }
  const pad = (hi - lo) * 0.05;
  lo -= pad;
  hi += pad;
  return [lo, hi];
}
