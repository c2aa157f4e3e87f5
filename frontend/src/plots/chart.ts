/**
 * A time plot on uPlot with what the console needs around it: a fixed y range, limit lines
 * (warning amber, trip red, dashed), shaded gaps, event markers (notes, trips), the shared
 * time cursor and a drag-to-zoom that pauses every plot of the page (TimeViewSync).
 *
 * Data is given already decimated (`[time, ...series]`); `setData` redraws once.
 * Axes get their ticks from `niceTicks` (several labels at every plot size); the legend shows
 * the value under the cursor, and the newest value when the cursor is off the plot (updated
 * at most `LEGEND_HZ` times a second). Colours may name CSS variables ("--c-measured"): they
 * are read from the page's theme when the chart is made (charts are remade on a theme change).
 */
import uPlot from "uplot";
import type { TimeCursor, TimeViewSync } from "./cursor";
import { type StepBand, stepBandsPlugin } from "./stepBands";
import { niceTicks, tickLabels } from "./ticks";

const LEGEND_HZ = 5;

/** A colour, or the value of the CSS variable it names (`--name`) on the page's root. */
export function cssColor(c: string, fallback = "#333"): string {
  if (!c.startsWith("--")) return c;
  if (typeof document === "undefined") return fallback;
  return getComputedStyle(document.documentElement).getPropertyValue(c).trim() || fallback;
}

/** The newest finite value of a series (what the legend shows off the cursor). */
export function newestValue(values: ArrayLike<number | null | undefined> | undefined): number | null {
  if (!values) return null;
  for (let i = values.length - 1; i >= 0; i--) {
    const v = values[i];
    if (v != null && Number.isFinite(v)) return v;
  }
  return null;
}

export interface SeriesSpec {
  key: string; // signal name
  label: string;
  color: string;
  scale?: number; // value shown = raw * scale (Pa -> MPa)
  dash?: number[];
  width?: number;
}

export interface LimitLine {
  value: number; // in the plot's units
  level: "warn" | "trip" | "rating";
  label: string;
  align?: "left" | "right" | "center"; // where the label goes (default: warn left, trip right)
}

export interface Marker {
  t: number;
  label: string;
  kind: string; // note, trip, warning ...
}

export interface PlotSpec {
  id: string;
  title: string;
  unit: string;
  series: SeriesSpec[];
  yRange: [number, number] | null; // null: automatic
}

export interface ChartOptions {
  cursor: TimeCursor;
  view?: TimeViewSync;
  width: number;
  height: number;
  /** a zoom when there is no shared view (review pages fetch the window in detail) */
  onZoom?: (t0: number, t1: number) => void;
}

const LIMIT_COLORS: Record<LimitLine["level"], string> = {
  warn: "#b7791f",
  trip: "#c53030",
  rating: "#4a5568",
};

export class TimeChart {
  readonly plot: uPlot;
  private xRange: [number, number] = [0, 20];
  private limits: LimitLine[] = [];
  private gaps: Array<[number, number]> = [];
  private markers: Marker[] = [];
  private steps: StepBand[] = [];
  private legendAt = -Infinity;
  yTicks: number[] = []; // the y-axis ticks of the last draw
  private readonly ink: string;
  private readonly removeCursor: () => void;

  constructor(
    readonly el: HTMLElement,
    readonly spec: PlotSpec,
    private readonly opts: ChartOptions,
  ) {
    const yRange = spec.yRange;
    const axisInk = cssColor("--plot-axis", "#333");
    this.ink = axisInk;
    const grid = { stroke: cssColor("--plot-grid", "#ddd"), width: 1 };
    const font = "11px system-ui, sans-serif";
    const splits = (minSpacePx: number, vertical: boolean) => (u: uPlot, _i: number, lo: number, hi: number) => {
      const ticks = niceTicks(lo, hi, (vertical ? u.bbox.height : u.bbox.width) / devicePixelRatio, minSpacePx);
      if (vertical) this.yTicks = ticks;
      return ticks;
    };
    const labels = (_u: uPlot, values: number[]) => tickLabels(values);
    const options: uPlot.Options = {
      width: opts.width,
      height: opts.height,
      pxAlign: 0,
      plugins: [stepBandsPlugin(() => this.steps, axisInk)],
      legend: { show: true, live: true },
      cursor: {
        drag: { x: true, y: false, setScale: false },
        points: { show: false },
        focus: { prox: -1 },
      },
      select: { show: true, left: 0, top: 0, width: 0, height: 0 },
      scales: {
        x: { time: false, auto: false, range: () => this.xRange },
        y: yRange
          ? { auto: false, range: () => yRange }
          : { auto: true, range: (_u, lo, hi) => padRange(...this.withLimits(lo, hi)) },
      },
      axes: [
        { size: 26, stroke: axisInk, font, grid, ticks: { size: 4, stroke: grid.stroke }, splits: splits(60, false), values: labels },
        { size: 50, stroke: axisInk, font, grid, ticks: { size: 4, stroke: grid.stroke }, splits: splits(22, true), values: labels },
      ],
      series: [
        {
          label: "t [s]",
          value: (u: uPlot, v: number | null, _s: number, idx: number | null) => {
            const t = idx == null ? newestValue(u.data[0]) : v;
            return t == null ? "–" : t.toFixed(idx == null ? 1 : 3) + (idx == null ? " (newest)" : "");
          },
        },
        ...spec.series.map((s) => ({
          label: s.label,
          stroke: cssColor(s.color),
          width: s.width ?? 1.5,
          dash: s.dash,
          spanGaps: false,
          value: (u: uPlot, v: number | null, sidx: number, idx: number | null) => {
            const x = idx == null ? newestValue(u.data[sidx]) : v;
            return x == null ? "–" : formatValue(x);
          },
        })),
      ],
      hooks: {
        draw: [(u) => this.drawOverlays(u)],
        setCursor: [
          (u) => {
            const left = u.cursor.left;
            if (left === undefined || left < 0) opts.cursor.set(null, spec.id);
            else opts.cursor.set(u.posToVal(left, "x"), spec.id);
          },
        ],
        setSelect: [
          (u) => {
            const { left, width } = u.select;
            if (width > 4) {
              const t0 = u.posToVal(left, "x");
              const t1 = u.posToVal(left + width, "x");
              if (opts.view) opts.view.zoom(t0, t1);
              else opts.onZoom?.(t0, t1);
            }
            u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
          },
        ],
      },
    };
    const empty: uPlot.AlignedData = [[], ...spec.series.map(() => [])];
    this.plot = new uPlot(options, empty, el);
    this.removeCursor = opts.cursor.add({ id: spec.id, showTime: (t) => this.showTime(t) });
  }

  private showTime(t: number | null): void {
    const u = this.plot;
    if (t === null || t < this.xRange[0] || t > this.xRange[1]) {
      u.setCursor({ left: -10, top: -10 }, false);
      return;
    }
    const top = u.cursor.top !== undefined && u.cursor.top >= 0 ? u.cursor.top : u.bbox.height / devicePixelRatio / 2;
    u.setCursor({ left: u.valToPos(t, "x"), top }, false);
  }

  /** Move the cursor from the keyboard by a fraction of the window. */
  stepCursor(direction: -1 | 1): void {
    const [t0, t1] = this.xRange;
    const cur = this.opts.cursor.time ?? (t0 + t1) / 2;
    const t = Math.min(t1, Math.max(t0, cur + direction * (t1 - t0) * 0.01));
    this.opts.cursor.set(t, null);
  }

  get range(): [number, number] {
    return this.xRange;
  }

  setData(data: (number | null)[][], xRange: [number, number], gaps: Array<[number, number]> = []): void {
    this.xRange = xRange;
    this.gaps = gaps;
    this.plot.setData(data as uPlot.AlignedData, true);
    const u = this.plot;
    const now = performance.now();
    if (u.cursor.idx == null && now - this.legendAt >= 1000 / LEGEND_HZ) {
      this.legendAt = now; // off the cursor: the legend follows the newest values
      u.setLegend({ idx: null as unknown as number }, false);
    }
  }

  /** An automatic y range widened to the limit lines (a recorded plot shows its margin). */
  private withLimits(lo: number | null, hi: number | null): [number | null, number | null] {
    if (!this.limits.length || lo === null || hi === null) return [lo, hi];
    const v = this.limits.map((l) => l.value);
    return [Math.min(lo, ...v), Math.max(hi, ...v)];
  }

  setLimits(limits: LimitLine[]): void {
    this.limits = limits;
    if (this.spec.yRange === null) this.plot.setData(this.plot.data, true); // the range follows them
    else this.plot.redraw(false, false);
  }

  /** The test steps as bands on the time axis (computed by the caller once per data version). */
  setSteps(steps: StepBand[], redraw = true): void {
    if (steps === this.steps || (steps.length === 0 && this.steps.length === 0)) return;
    this.steps = steps;
    if (redraw) this.plot.redraw(false, false);
  }

  setMarkers(markers: Marker[]): void {
    this.markers = markers;
    this.plot.redraw(false, false);
  }

  setSize(width: number, height: number): void {
    if (width !== this.plot.width || height !== this.plot.height) this.plot.setSize({ width, height });
  }

  destroy(): void {
    this.removeCursor();
    this.plot.destroy();
  }

  private drawOverlays(u: uPlot): void {
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    ctx.save();
    ctx.beginPath();
    ctx.rect(left, top, width, height);
    ctx.clip();
    ctx.textAlign = "left"; // uPlot leaves its axis text settings on the context
    ctx.textBaseline = "alphabetic";
    const dpr = devicePixelRatio;
    // gaps: hatched band
    for (const [g0, g1] of this.gaps) {
      const x0 = u.valToPos(g0, "x", true);
      const x1 = u.valToPos(g1, "x", true);
      if (x1 < left || x0 > left + width) continue;
      ctx.fillStyle = "rgba(120,120,120,0.18)";
      ctx.fillRect(x0, top, Math.max(2 * dpr, x1 - x0), height);
      ctx.fillStyle = this.ink;
      ctx.font = `${11 * dpr}px sans-serif`;
      ctx.fillText("gap", x0 + 2 * dpr, top + 12 * dpr);
    }
    // limit lines
    ctx.lineWidth = 1 * dpr;
    ctx.font = `${10 * dpr}px sans-serif`;
    for (const lim of this.limits) {
      const y = u.valToPos(lim.value, "y", true);
      if (y < top || y > top + height) continue;
      ctx.strokeStyle = LIMIT_COLORS[lim.level];
      ctx.setLineDash(lim.level === "trip" ? [6 * dpr, 3 * dpr] : [2 * dpr, 3 * dpr]);
      ctx.beginPath();
      ctx.moveTo(left, y);
      ctx.lineTo(left + width, y);
      ctx.stroke();
      ctx.fillStyle = LIMIT_COLORS[lim.level];
      // labels toward zero (inside the band), so a line near the edge keeps its label
      const ty = lim.value > 0 ? y + 11 * dpr : y - 3 * dpr;
      const align = lim.align ?? (lim.level === "trip" ? "right" : "left");
      const w = ctx.measureText(lim.label).width;
      const tx = align === "right" ? left + width - w - 4 * dpr : align === "center" ? left + (width - w) / 2 : left + 4 * dpr;
      ctx.fillText(lim.label, tx, ty);
    }
    ctx.setLineDash([]);
    // event markers
    for (const m of this.markers) {
      const x = u.valToPos(m.t, "x", true);
      if (x < left || x > left + width) continue;
      ctx.strokeStyle = m.kind === "trip" ? "#c53030" : m.kind === "note" ? "#2b6cb0" : "#718096";
      ctx.lineWidth = 1.5 * dpr;
      ctx.beginPath();
      ctx.moveTo(x, top);
      ctx.lineTo(x, top + height);
      ctx.stroke();
      ctx.fillStyle = ctx.strokeStyle;
      const text = m.label.length > 40 ? `${m.label.slice(0, 39)}…` : m.label;
      ctx.fillText(text, x + 3 * dpr, top + height - 4 * dpr);
    }
    ctx.restore();
  }
}

function padRange(lo: number | null, hi: number | null): [number, number] {
  if (lo === null || hi === null || !Number.isFinite(lo) || !Number.isFinite(hi)) return [0, 1];
  if (lo === hi) return [lo - 1, hi + 1];
  const pad = (hi - lo) * 0.05;
  return [lo - pad, hi + pad];
}

export function formatValue(v: number): string {
  const a = Math.abs(v);
  if (a >= 1000) return v.toFixed(0);
  if (a >= 100) return v.toFixed(1);
  if (a >= 1) return v.toFixed(2);
  return v.toFixed(3);
}
