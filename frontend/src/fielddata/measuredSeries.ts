/**
 * Plot series and table rows of field data: a run against its measured reference (one overlay
 * plot per signal: the model's run solid, the measurement dashed, both on the comparison's time
 * axis, where the server has already shifted the measurement by the estimated delay), a
 * calibration's overlay (measured / before / after), and an import preview's columns.
 */
import type { PlotSpec } from "../plots/chart";
import { PALETTE } from "../plots/StaticPlot";
import { prettyUnit } from "../plots/tracePlots";
import type { CalibrationOverlay, ImportPreview, MeasuredComparison, MeasuredSignal } from "./types";

/** How a SI unit is shown: value shown = SI value * scale. */
const DISPLAY: Record<string, { unit: string; scale: number }> = {
  Pa: { unit: "MPa", scale: 1e-6 },
  N: { unit: "kN", scale: 1e-3 },
  W: { unit: "kW", scale: 1e-3 },
  m: { unit: "mm", scale: 1e3 }, // cylinder strokes read in mm (the paper's figure)
  rad: { unit: "deg", scale: 180 / Math.PI },
};

export function displayOf(unit: string): { unit: string; scale: number } {
  return DISPLAY[unit] ?? { unit: prettyUnit(unit), scale: 1 };
}

const scaled = (col: (number | null)[] | undefined, n: number, k: number): (number | null)[] =>
  col ? col.map((v) => (v === null || !Number.isFinite(v) ? null : v * k)) : new Array<number | null>(n).fill(null);

export interface SeriesPlot {
  spec: PlotSpec;
  data: (number | null)[][];
}

/** One overlay per compared signal: `[time_s, run, measured]` in the display unit. */
export function measuredPlots(cmp: MeasuredComparison): SeriesPlot[] {
  const n = cmp.time_s.length;
  return cmp.signals.map((s) => {
    const d = displayOf(s.unit);
    return {
      spec: {
        id: `measured-${s.signal}`,
        title: `${s.signal}: model vs measured`,
        unit: d.unit,
        yRange: null,
        series: [
          { key: `run:${s.signal}`, label: "model (this run)", color: "--c-measured" },
          { key: `measured:${s.signal}`, label: `measured (${s.column}, shifted ${formatDelay(cmp.delay_s)})`, color: "--c-target", dash: [6, 4] },
        ],
      },
      data: [cmp.time_s, scaled(cmp.run[s.signal], n, d.scale), scaled(cmp.measured[s.signal], n, d.scale)],
    };
  });
}

export function formatDelay(delay_s: number): string {
  return `${delay_s >= 0 ? "+" : ""}${(delay_s * 1e3).toFixed(0)} ms`;
}

export interface DifferenceRow {
  signal: string;
  column: string;
  unit: string; // the display unit
  rms: number | null; // null: the run and the measurement do not overlap
  maxAbs: number | null;
  mean: number | null;
  range: number | null;
  rmsPct: number | null;
  maxPct: number | null;
}

/** The table of differences in the display units (the percentages of the measured range as given; null stays null). */
export function differenceRows(signals: MeasuredSignal[]): DifferenceRow[] {
  return signals.map((s) => {
    const d = displayOf(s.unit);
    const k = (v: number | null) => (v === null ? null : v * d.scale);
    return {
      signal: s.signal,
      column: s.column,
      unit: d.unit,
      rms: k(s.rms_difference),
      maxAbs: k(s.max_abs_difference),
      mean: k(s.mean_difference),
      range: k(s.reference_range),
      rmsPct: s.rms_pct_of_range,
      maxPct: s.max_pct_of_range,
    };
  });
}

/** One plot per calibrated signal: measured, the model before and after the calibration. */
export function overlayPlots(o: CalibrationOverlay): SeriesPlot[] {
  const n = o.time_s.length;
  const names = Object.keys(o.measured);
  return names.map((sig) => {
    const d = displayOf(o.units[sig] ?? "");
    return {
      spec: {
        id: `overlay-${sig}`,
        title: sig,
        unit: d.unit,
        yRange: null,
        series: [
          { key: `measured:${sig}`, label: "measured", color: "--c-measured", width: 2 },
          { key: `before:${sig}`, label: "model before", color: "--c-vermillion", dash: [3, 3] },
          { key: `after:${sig}`, label: "model after", color: "--c-green" },
        ],
      },
      data: [o.time_s, scaled(o.measured[sig], n, d.scale), scaled(o.before[sig], n, d.scale), scaled(o.after[sig], n, d.scale)],
    };
  });
}

const CYCLE_UNITS: Record<string, string> = {
  boom_pilot_Pa: "Pa",
  arm_pilot_Pa: "Pa",
  bucket_pilot_Pa: "Pa",
  motor_speed_target_rad_per_s: "rad_per_s",
};

/** The preview's cycle columns (pilots in one plot, the speed target in another) and its reference outputs (one plot per unit). */
export function previewPlots(p: ImportPreview): SeriesPlot[] {
  const out: SeriesPlot[] = [];
  const t = p.cycle.time_s;
  const cols = Object.keys(p.cycle.columns);
  const groups = new Map<string, string[]>();
  for (const c of cols) {
    const u = CYCLE_UNITS[c] ?? (c.endsWith("_Pa") ? "Pa" : "");
    groups.set(u, [...(groups.get(u) ?? []), c]);
  }
  let colour = 0;
  for (const [u, names] of groups) {
    const d = displayOf(u);
    out.push({
      spec: {
        id: `preview-cycle-${u || "none"}`,
        title: u === "Pa" ? "Cycle: pilot pressures" : names.length === 1 ? `Cycle: ${names[0]}` : "Cycle",
        unit: d.unit,
        yRange: null,
        series: names.map((n) => ({ key: n, label: n, color: PALETTE[colour++ % PALETTE.length]! })),
      },
      data: [t, ...names.map((n) => scaled(p.cycle.columns[n], t.length, d.scale))],
    });
  }
  const rt = p.reference.time_s;
  const refGroups = new Map<string, string[]>();
  for (const c of Object.keys(p.reference.columns)) {
    const u = p.reference.units[c] ?? "";
    refGroups.set(u, [...(refGroups.get(u) ?? []), c]);
  }
  for (const [u, names] of refGroups) {
    const d = displayOf(u);
    out.push({
      spec: {
        id: `preview-reference-${u || "none"}`,
        title: `Measured reference: ${names.join(", ")}`,
        unit: d.unit,
        yRange: null,
        series: names.map((n) => ({ key: n, label: n, color: PALETTE[colour++ % PALETTE.length]! })),
      },
      data: [rt, ...names.map((n) => scaled(p.reference.columns[n], rt.length, d.scale))],
    });
  }
  return out;
}

/** The time span of a time axis (0..1 when empty). */
export function spanOf(time_s: number[]): [number, number] {
  const a = time_s[0] ?? 0;
  const b = time_s.at(-1) ?? a + 1;
  return b > a ? [a, b] : [a, a + 1];
}
