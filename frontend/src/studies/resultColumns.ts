/**
 * The results table's columns and cells: a header that says what a column is and its unit
 * ("p:reducer.torsional_stiffness_N_m_per_rad" -> "reducer.torsional_stiffness_N_m_per_rad
 * [N m/rad]"), numbers at a readable precision, and which columns the plots may use.
 */
import type { ResultColumn, ResultRow } from "../api/types";

const PREFIX: Record<string, string> = { "p:": "parameter", "f:": "figure", "a:": "assessment", "r:": "result" };

/** The column's name without its kind prefix ("p:solver.dt_s" -> "solver.dt_s"). */
export function columnLabel(name: string): string {
  const pre = name.slice(0, 2);
  return pre in PREFIX ? name.slice(2) : name;
}

/** The header text: the label and the unit in brackets (none when it has no unit). */
export function columnHeader(c: ResultColumn): string {
  const unit = c.unit && c.unit !== "1" && c.unit !== "-" ? ` [${c.unit}]` : "";
  return `${columnLabel(c.name)}${unit}`;
}

/** What the header's tooltip says the column is. */
export function columnKindText(c: ResultColumn): string {
  return PREFIX[c.name.slice(0, 2)] ?? c.kind;
}

/** A number at 4 significant digits (exponent form when very large or small); text as is. */
export function formatCell(v: unknown): string {
  if (v === null || v === undefined || v === "") return "–";
  if (typeof v === "boolean") return v ? "yes" : "no";
  if (typeof v === "string") return v;
  if (typeof v !== "number") return String(v);
  if (!Number.isFinite(v)) return String(v);
  if (Number.isInteger(v) && Math.abs(v) < 1e6) return String(v);
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e6)) return v.toExponential(3);
  return String(Number(v.toPrecision(4)));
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
