/**
 * The parallel-coordinates plot's layout: one vertical axis per parameter and output, each
 * scaled to its own data's range (0 at the bottom, 1 at the top; an axis whose values are all
 * equal puts them in the middle), one polyline per point, coloured by a chosen output.
 */
import type { ResultColumn, ResultRow } from "../api/types";
import { columnHeader, columnUnit, numberAt } from "./resultColumns";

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
