/**
 * The parallel-coordinates plot's layout: one vertical axis per parameter and output, each
 * scaled to its own data's range (0 at the bottom, 1 at the top; an axis whose values are all
 * equal puts them in the middle), one polyline per point, coloured by a chosen output; brushes
 * (a range dragged on an axis) pick the points inside every one of them.
 */
import type { ResultColumn, ResultRow } from "../api/types";
import { columnHeader, columnUnit, formatNumber, numberAt, shortLabel } from "./resultColumns";

export interface ParallelAxis {
  name: string;
  label: string;
  unit: string;
  min: number;
  max: number;
}

export interface ParallelLine {
  index: number;
  ys: (number | null)[]; // 0..1 per axis (null: the point has no value there)
  colorT: number | null; // 0..1 along the colour scale (null: no value of the colour column)
}

/** Where `v` falls between min and max (0..1; 0.5 when the axis has one value). */
export function scaleTo(v: number, min: number, max: number): number {
  if (!(max > min)) return 0.5;
  return Math.min(1, Math.max(0, (v - min) / (max - min)));
}

export function parallelLayout(
  rows: readonly ResultRow[],
  columns: readonly ResultColumn[],
  colorBy: string | null,
): { axes: ParallelAxis[]; lines: ParallelLine[] } {
  const axes: ParallelAxis[] = columns.map((c) => {
    const vals = rows.map((r) => numberAt(r, c.name)).filter((v): v is number => v !== null);
    return {
      name: c.name,
      label: columnHeader(c),
      unit: columnUnit(c),
      min: vals.length ? Math.min(...vals) : 0,
      max: vals.length ? Math.max(...vals) : 1,
    };
  });
  const colorVals = colorBy ? rows.map((r) => numberAt(r, colorBy)).filter((v): v is number => v !== null) : [];
  const cmin = colorVals.length ? Math.min(...colorVals) : 0;
  const cmax = colorVals.length ? Math.max(...colorVals) : 1;
  const lines = rows.map((r) => {
    const c = colorBy ? numberAt(r, colorBy) : null;
    return {
      index: Number(r.index),
      ys: axes.map((a) => {
        const v = numberAt(r, a.name);
        return v === null ? null : scaleTo(v, a.min, a.max);
      }),
      colorT: c === null ? null : scaleTo(c, cmin, cmax),
    };
  });
  return { axes, lines };
}

/** A colour along a blue -> orange scale (colour-blind safe ends) for t in 0..1. */
export function rampColor(t: number | null): string {
  if (t === null) return "#8c939d";
  const a = [0, 114, 178]; // #0072b2
  const b = [213, 94, 0]; // #d55e00
  const mix = a.map((x, i) => Math.round(x + (b[i]! - x) * t));
  return `rgb(${mix[0]}, ${mix[1]}, ${mix[2]})`;
}

/** A brush on an axis: the range [lo, hi] of the column's values it keeps (the column's unit). */
export type Brush = [number, number];
/** The brushes of the plot, by column name: a point is highlighted when it is inside every one. */
export type Brushes = Record<string, Brush>;

/** The range a drag from t0 to t1 (0..1 up the axis, either direction) covers on `axis`. */
export function brushOf(axis: Pick<ParallelAxis, "min" | "max">, t0: number, t1: number): Brush {
  const clamp = (t: number) => Math.min(1, Math.max(0, t));
  const a = clamp(Math.min(t0, t1));
  const b = clamp(Math.max(t0, t1));
  if (!(axis.max > axis.min)) return [axis.min, axis.max]; // one value: the brush keeps it
  const span = axis.max - axis.min;
  return [a === 0 ? axis.min : axis.min + a * span, b === 1 ? axis.max : axis.min + b * span];
}

/** The brushes with `name`'s set to `brush` (null: removed). */
export function withBrush(brushes: Brushes, name: string, brush: Brush | null): Brushes {
  const out = { ...brushes };
  if (brush) out[name] = brush;
  else delete out[name];
  return out;
}

/** Whether a row is inside every brush (a row without a value on a brushed axis is not). */
export function inBrushes(row: ResultRow, brushes: Brushes): boolean {
  for (const [name, [lo, hi]] of Object.entries(brushes)) {
    const v = numberAt(row, name);
    if (v === null || v < lo || v > hi) return false;
  }
  return true;
}

/** The indices of the rows inside every brush; null when nothing is brushed (every point counts). */
export function brushedIndices(rows: readonly ResultRow[], brushes: Brushes): Set<number> | null {
  if (!Object.keys(brushes).length) return null;
  return new Set(rows.filter((r) => inBrushes(r, brushes)).map((r) => Number(r.index)));
}

/** The brushes in words: "torsional_stiffness_N_m_per_rad 3e7 … 6e7 N m/rad", in the columns' order. */
export function brushText(brushes: Brushes, columns: readonly ResultColumn[]): string[] {
  return columns
    .filter((c) => brushes[c.name])
    .map((c) => {
      const [lo, hi] = brushes[c.name]!;
      const unit = columnUnit(c);
      return `${shortLabel(c.name)} ${formatNumber(lo)} … ${formatNumber(hi)}${unit ? ` ${unit}` : ""}`;
    });
}
