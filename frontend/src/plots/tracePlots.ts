/** Recorded traces as plots: signals grouped by unit, one plot per unit. */
import type { PlotSpec } from "./chart";
import { PALETTE } from "./StaticPlot";

const UNIT_SCALE: Record<string, { unit: string; scale: number }> = {
  Pa: { unit: "MPa", scale: 1e-6 },
  W: { unit: "kW", scale: 1e-3 },
  N: { unit: "kN", scale: 1e-3 },
  J: { unit: "kJ", scale: 1e-3 },
};

export function prettyUnit(u: string): string {
  return u.replace(/_per_/g, "/").replace(/^per_/, "1/").replace(/_/g, " ") || "–";
}

/** Plot specs for `signals` (name -> unit), one per unit, colours cycling. */
export function specsByUnit(signals: Array<{ name: string; unit: string }>, prefix: string): PlotSpec[] {
  const groups = new Map<string, string[]>();
  for (const s of signals) {
    const list = groups.get(s.unit) ?? [];
    list.push(s.name);
    groups.set(s.unit, list);
  }
  let colour = 0;
  return [...groups.entries()].map(([unit, names]) => {
    const conv = UNIT_SCALE[unit];
    return {
      id: `${prefix}-${unit || "none"}`,
      title: names.length === 1 ? names[0]! : `${names.length} signals`,
      unit: conv ? conv.unit : prettyUnit(unit),
      yRange: null,
      series: names.map((n) => ({
        key: n,
        label: n,
        color: PALETTE[colour++ % PALETTE.length]!,
        ...(conv ? { scale: conv.scale } : {}),
      })),
    };
  });
}

/** `[time, ...series]` for a spec from a trace's columns (scales applied, NaN kept as null). */
export function alignedFor(
  spec: PlotSpec,
  time: (number | null)[],
  columns: Record<string, (number | null)[]>,
): (number | null)[][] {
  return [
    time,
    ...spec.series.map((s) => {
      const col = columns[s.key] ?? time.map(() => null);
      const k = s.scale;
      return k === undefined ? col : col.map((v) => (v === null ? null : v * k));
    }),
  ];
}
