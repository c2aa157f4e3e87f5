/**
 * The sensitivity bars of one output: per parameter, Sobol's S1 and ST with their confidence
 * half-widths as whiskers, or Morris's mu* (with its confidence) and sigma; sorted by the
 * total effect (ST or mu*), largest first; the scale's top from the largest bar or whisker.
 */
import type { SensitivityEntry, StudySensitivity } from "../api/studies";

export interface SensitivityBar {
  label: string; // "S1", "ST", "mu*", "sigma"
  value: number;
  lo: number | null; // whisker ends (null: no confidence given)
  hi: number | null;
}

export interface SensitivityGroup {
  parameter: string;
  bars: SensitivityBar[];
}

export interface SensitivityChart {
  groups: SensitivityGroup[];
  max: number; // the value axis' top (> 0)
  min: number; // its bottom (0, or below when an index is negative: Sobol estimates can be)
  series: string[];
}

const fin = (v: number | null | undefined): v is number => typeof v === "number" && Number.isFinite(v);

function bar(label: string, v: number | null | undefined, conf?: number | null): SensitivityBar | null {
  if (!fin(v)) return null;
  return { label, value: v, lo: fin(conf) ? v - conf : null, hi: fin(conf) ? v + conf : null };
}

export function sensitivityChart(method: string, entries: readonly SensitivityEntry[]): SensitivityChart {
  const morris = method === "morris";
  const series = morris ? ["mu*", "sigma"] : ["S1", "ST"];
  const groups: SensitivityGroup[] = entries.map((e) => ({
    parameter: e.parameter,
    bars: (morris
      ? [bar("mu*", e.mu_star, e.mu_star_conf), bar("sigma", e.sigma)]
      : [bar("S1", e.S1, e.S1_conf), bar("ST", e.ST, e.ST_conf)]
    ).filter((b): b is SensitivityBar => b !== null),
  }));
  const total = (g: SensitivityGroup) => g.bars.find((b) => b.label === (morris ? "mu*" : "ST"))?.value ?? -Infinity;
  groups.sort((a, b) => total(b) - total(a));
  const ends = groups.flatMap((g) => g.bars.flatMap((b) => [b.value, b.hi ?? b.value, b.lo ?? b.value]));
  const max = Math.max(morris ? 0 : 1e-9, ...ends);
  const min = Math.min(0, ...ends);
  return { groups, max: max > min ? max : min + 1, min, series };
}

/** The outputs that have indices, and whether the design gives any at all. */
export function sensitivityOutputs(s: StudySensitivity | null): string[] {
  if (!s || s.method === "none") return [];
  return Object.entries(s.outputs)
    .filter(([, e]) => e.length > 0)
    .map(([k]) => k);
}
