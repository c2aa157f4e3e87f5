/**
 * The sensitivity bars of one output: per parameter, Sobol's S1 and ST with their confidence
 * half-widths as whiskers, Morris's mu* (with its confidence) and sigma, or (lhs, random, sobol
 * and montecarlo designs) RBD-FAST's first-order S1 with its confidence; sorted by the ranking
 * index (ST, mu* or S1), largest first; the scale's top from the largest bar
 * or whisker. The entries are `{"parameter": key, index: number | null, ...}` as
 * hils.studies.sensitivity gives them (`dict[str, Any]` in the server's schema).
 */
import type { SensitivityEntry, StudySensitivity } from "../api/types";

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

const fin = (v: unknown): v is number => typeof v === "number" && Number.isFinite(v);

function bar(label: string, v: unknown, conf?: unknown): SensitivityBar | null {
  if (!fin(v)) return null;
  return { label, value: v, lo: fin(conf) ? v - conf : null, hi: fin(conf) ? v + conf : null };
}

/** Per method: the bars drawn (label, index key, confidence key), top to bottom, and the one that ranks. */
const METHODS: Record<string, { bars: [string, string, string | null][]; rank: string }> = {
  sobol: {
    bars: [
      ["S1", "S1", "S1_conf"],
      ["ST", "ST", "ST_conf"],
    ],
    rank: "ST",
  },
  morris: {
    bars: [
      ["mu*", "mu_star", "mu_star_conf"],
      ["sigma", "sigma", null],
    ],
    rank: "mu*",
  },
  rbd_fast: {
    bars: [["S1", "S1", "S1_conf"]],
    rank: "S1",
  },
};

export function sensitivityChart(method: string, entries: readonly SensitivityEntry[]): SensitivityChart {
  const spec = METHODS[method] ?? METHODS.sobol!;
  const groups: SensitivityGroup[] = entries.map((e) => ({
    parameter: typeof e.parameter === "string" ? e.parameter : "?",
    bars: spec.bars.map(([label, key, conf]) => bar(label, e[key], conf ? e[conf] : null)).filter((b): b is SensitivityBar => b !== null),
  }));
  const total = (g: SensitivityGroup) => g.bars.find((b) => b.label === spec.rank)?.value ?? -Infinity;
  groups.sort((a, b) => total(b) - total(a));
  const ends = groups.flatMap((g) => g.bars.flatMap((b) => [b.value, b.hi ?? b.value, b.lo ?? b.value]));
  const max = Math.max(method === "morris" ? 0 : 1e-9, ...ends);
  const min = Math.min(0, ...ends);
  return { groups, max: max > min ? max : min + 1, min, series: spec.bars.map(([l]) => l) };
}

/**
 * The server's note split for reading: its head, and the outputs without indices grouped by
 * the reason ("...; no indices for f:a: 6 finite points: RBD-FAST needs at least 20; f:b: ...").
 */
export function sensitivityNote(note: string): { head: string; missing: { reason: string; outputs: string[] }[] } {
  const at = note.indexOf("; no indices for ");
  if (at < 0) return { head: note, missing: [] };
  const groups = new Map<string, string[]>();
  for (const item of note.slice(at + "; no indices for ".length).split("; ")) {
    const m = /^([fa]:[^:]+): (.*)$/.exec(item);
    const [output, reason] = m ? [m[1]!, m[2]!] : ["", item];
    const list = groups.get(reason) ?? [];
    if (output) list.push(output);
    groups.set(reason, list);
  }
  return { head: note.slice(0, at), missing: [...groups].map(([reason, outputs]) => ({ reason, outputs })) };
}

/** The outputs that have indices, and whether the design gives any at all. */
export function sensitivityOutputs(s: StudySensitivity | null): string[] {
  if (!s || s.method === "none") return [];
  return Object.entries(s.outputs)
    .filter(([, e]) => e.length > 0)
    .map(([k]) => k);
}
