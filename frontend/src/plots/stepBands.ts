/**
 * The steps of a test run on the plots' time axis, and the console's step progress.
 *
 * The step table is the run record's `sequence.steps` (index, name, kind, nominal_start_s,
 * nominal_s): read as the run detail's `steps` when the API gives it, else `sequence.steps`,
 * else derived from the campaign document's `steps` (names and kinds; the nominal lengths the
 * form's keys give, a cycle step's from the live run's cycle length). Where a step actually
 * began and ended is the trace's (the worker's `step_index` column, -1: none): `stepBands`
 * finds the runs of one index in a (decimated) time series, once per data version; the uPlot
 * plugin only draws them.
 */
import type uPlot from "uplot";

export interface StepInfo {
  index: number;
  name: string;
  kind: string;
  nominal_start_s: number | null;
  nominal_s: number | null;
}

export interface StepBand {
  index: number;
  t0: number;
  t1: number;
  name: string;
}

const num = (x: unknown): number | null => (typeof x === "number" && Number.isFinite(x) ? x : null);

function fromTable(rows: unknown): StepInfo[] | null {
  if (!Array.isArray(rows) || !rows.length) return null;
  return rows.map((r, i) => {
    const o = (r ?? {}) as Record<string, unknown>;
    return {
      index: num(o.index) ?? i,
      name: typeof o.name === "string" ? o.name : `step-${i + 1}`,
      kind: typeof o.kind === "string" ? o.kind : "",
      nominal_start_s: num(o.nominal_start_s) ?? num(o.start_s),
      nominal_s: num(o.nominal_s),
    };
  });
}

/** A step's planned length from its campaign table (null: not known without the cycle). */
function nominalOf(t: Record<string, unknown>, cycleS: number | null): number | null {
  switch (t.kind) {
    case "hold":
    case "fault":
      return num(t.duration_s);
    case "wait":
      return num(t.timeout_s);
    case "set_parameter":
      return 0;
    case "speed_profile": {
      const pts = Array.isArray(t.points) ? t.points : [];
      const last = pts.at(-1);
      return Array.isArray(last) ? num(last[0]) : null;
    }
    case "cycle":
      return cycleS !== null ? cycleS * (num(t.repetitions) ?? 1) : null;
    default:
      return null;
  }
}

/**
 * The step table of a run (GET /api/runs/{id}), read defensively: `steps`, `sequence.steps`,
 * `statistics.sequence.steps`, else the campaign document's `[[steps]]` (a cycle step's length
 * from `cycleDurationS` when it plays the campaign's own cycle). Empty: not a test.
 */
export function stepTableOf(detail: unknown, cycleDurationS: number | null = null): StepInfo[] {
  const d = (detail ?? {}) as Record<string, unknown>;
  const seq = (d.sequence ?? {}) as Record<string, unknown>;
  const stats = ((d.statistics ?? {}) as Record<string, unknown>).sequence as Record<string, unknown> | undefined;
  const table = fromTable(d.steps) ?? fromTable(seq.steps) ?? fromTable(stats?.steps);
  if (table) return table;
  const doc = (d.document ?? {}) as Record<string, unknown>;
  const own = ((doc.campaign ?? {}) as Record<string, unknown>).cycle;
  const steps = Array.isArray(doc.steps) ? (doc.steps as Record<string, unknown>[]) : [];
  let start: number | null = 0;
  return steps.map((t, i) => {
    const cycleS = t.kind === "cycle" && (t.cycle === undefined || t.cycle === "" || t.cycle === own) ? cycleDurationS : null;
    const n = nominalOf(t ?? {}, cycleS);
    const info: StepInfo = {
      index: i,
      name: typeof t?.name === "string" ? t.name : `step-${i + 1}`,
      kind: typeof t?.kind === "string" ? t.kind : "",
      nominal_start_s: start,
      nominal_s: n,
    };
    start = start !== null && n !== null ? start + n : null;
    return info;
  });
}

/**
 * The runs of one step index in `time`/`index` (a trace or the live ring's window; NaN, null
 * and negative indices: no step), each from its first to its last sample, a band ending where
 * the next begins when they touch. Names from `steps` (by index; else "step n").
 */
export function stepBands(
  time: ArrayLike<number | null>,
  index: ArrayLike<number | null>,
  steps: readonly StepInfo[],
): StepBand[] {
  const names = new Map(steps.map((s) => [s.index, s.name]));
  const out: StepBand[] = [];
  let cur: StepBand | null = null;
  const n = Math.min(time.length, index.length);
  for (let i = 0; i < n; i++) {
    const t = time[i];
    const v = index[i];
    if (t == null || !Number.isFinite(t)) continue;
    const k = v == null || !Number.isFinite(v) ? -1 : Math.round(v);
    if (cur && k === cur.index) {
      cur.t1 = t;
      continue;
    }
    if (cur) {
      if (k >= 0) cur.t1 = Math.max(cur.t1, t); // touching: the band ends where the next begins
      out.push(cur);
      cur = null;
    }
    if (k >= 0) cur = { index: k, t0: t, t1: t, name: names.get(k) ?? `step ${k + 1}` };
  }
  if (cur) out.push(cur);
  // a min/max-decimated index flickers at a boundary: merge a band into its neighbour of the
  // same index when only a sliver of another lies between them
  const merged: StepBand[] = [];
  for (const b of out) {
    const prev = merged.at(-1);
    const before = merged.at(-2);
    if (prev && before && before.index === b.index && prev.t1 - prev.t0 <= 0) {
      merged.pop();
      before.t1 = b.t1;
      continue;
    }
    merged.push({ ...b });
  }
  return merged;
}

export interface StepProgress {
  n: number; // 1-based
  m: number;
  name: string;
  kind: string;
  t: number; // s since the step began
  nominal: number | null;
  leftS: number | null; // the sequence's remaining nominal time (waits at their timeout)
  fraction: number | null; // of the step
  text: string;
}

const fmt = (x: number) => (x >= 100 ? x.toFixed(0) : x.toFixed(1));

/** "step n of m: <name> (<kind>) — t / nominal s, about X s left" (null: no step playing). */
export function stepProgress(steps: readonly StepInfo[], index: number | null, stepTimeS: number | null): StepProgress | null {
  if (index === null || !Number.isFinite(index) || index < 0) return null;
  const k = Math.round(index);
  const pos = steps.findIndex((s) => s.index === k);
  const s = pos >= 0 ? steps[pos]! : { index: k, name: `step ${k + 1}`, kind: "", nominal_start_s: null, nominal_s: null };
  const m = Math.max(steps.length, k + 1);
  const t = stepTimeS !== null && Number.isFinite(stepTimeS) ? Math.max(0, stepTimeS) : 0;
  let leftS: number | null = s.nominal_s !== null ? Math.max(0, s.nominal_s - t) : null;
  for (const later of pos >= 0 ? steps.slice(pos + 1) : []) {
    leftS = leftS !== null && later.nominal_s !== null ? leftS + later.nominal_s : null;
  }
  const fraction = s.nominal_s ? Math.min(1, t / s.nominal_s) : null;
  const length = s.nominal_s !== null ? `${fmt(t)} / ${fmt(s.nominal_s)} s` : `${fmt(t)} s`;
  const left = leftS !== null ? `, about ${fmt(leftS)} s left` : "";
  const text = `step ${k + 1} of ${m}: ${s.name}${s.kind ? ` (${s.kind})` : ""} — ${length}${left}`;
  return { n: k + 1, m, name: s.name, kind: s.kind, t, nominal: s.nominal_s, leftS, fraction, text };
}

const BAND_FILLS = ["rgba(43,108,176,0.07)", "rgba(120,120,120,0.10)"];

/**
 * uPlot plugin: alternating light bands per step beneath the series (drawClear) and each
 * step's name at the top of its band (draw). `bands()` is read at each draw (computed by the
 * caller once per data version, never here).
 */
export function stepBandsPlugin(bands: () => readonly StepBand[], ink: string): uPlot.Plugin {
  const visible = (u: uPlot, b: StepBand) => {
    const { left, width } = u.bbox;
    const x0 = Math.max(left, u.valToPos(b.t0, "x", true));
    const x1 = Math.min(left + width, u.valToPos(b.t1, "x", true));
    return x1 > x0 ? ([x0, x1] as const) : null;
  };
  return {
    hooks: {
      drawClear: [
        (u) => {
          const list = bands();
          if (!list.length) return;
          const { top, height } = u.bbox;
          const ctx = u.ctx;
          ctx.save();
          list.forEach((b, i) => {
            const x = visible(u, b);
            if (!x) return;
            ctx.fillStyle = BAND_FILLS[i % 2]!; // alternating by position: a step of no time leaves no twin
            ctx.fillRect(x[0], top, x[1] - x[0], height);
          });
          ctx.restore();
        },
      ],
      draw: [
        (u) => {
          const list = bands();
          if (!list.length) return;
          const { top } = u.bbox;
          const ctx = u.ctx;
          const dpr = devicePixelRatio;
          ctx.save();
          ctx.font = `${10 * dpr}px system-ui, sans-serif`;
          ctx.textAlign = "left";
          ctx.textBaseline = "top";
          ctx.fillStyle = ink;
          ctx.strokeStyle = "rgba(90,100,115,0.45)";
          ctx.lineWidth = dpr;
          for (const b of list) {
            const x = visible(u, b);
            if (!x) continue;
            const bx = u.valToPos(b.t0, "x", true);
            if (bx >= x[0]) {
              ctx.beginPath(); // the step's start
              ctx.moveTo(bx, top);
              ctx.lineTo(bx, top + u.bbox.height);
              ctx.stroke();
            }
            const room = x[1] - x[0] - 6 * dpr;
            if (room < 14 * dpr) continue;
            let label = `${b.index + 1} ${b.name}`;
            while (label.length > 2 && ctx.measureText(label).width > room) label = `${label.slice(0, -2)}…`;
            ctx.fillText(label, x[0] + 3 * dpr, top + 2 * dpr);
          }
          ctx.restore();
        },
      ],
    },
  };
}
