/**
 * A small uPlot chart of the result views: one signal over an assessment's window (the window
 * shaded, the bound lines dashed red, the measured value dotted), or one assessment's trend
 * over runs (points coloured by result). Given data only; the chart is made again on a theme
 * change (its colours come from the page's CSS variables) and on a new spec.
 */
import { useEffect, useRef } from "preact/hooks";
import uPlot from "uplot";
import { useObservable } from "../observable";
import { cssColor } from "../plots/chart";
import { themeStore } from "../theme";

export interface MiniSeries {
  label: string;
  color: string; // a colour or a CSS variable ("--c-measured")
  values: (number | null)[];
  points?: boolean; // points only (a trend), no line
  width?: number;
}

export interface MiniLine {
  value: number;
  label: string;
  kind: "bound" | "measured";
  below?: boolean; // label under the line where there is room (default: above)
}

interface Props {
  x: number[];
  series: MiniSeries[];
  lines?: MiniLine[];
  shade?: [number, number] | null; // the judged window, shaded
  marks?: Array<{ x: number; label: string }>; // vertical marks (a campaign version changed)
  yRange: [number, number];
  xRange?: [number, number]; // default: the data's
  xIncr?: number; // tick spacing on x (1: one tick per run)
  xLabel?: string;
  height?: number;
  testId?: string;
  label: string; // what the chart shows, for a screen reader
  onHover?: (index: number | null) => void;
  xValues?: (u: uPlot, splits: number[]) => string[];
}

export function MiniPlot({ x, series, lines = [], shade = null, marks = [], yRange, xRange, xIncr, xLabel, height = 150, testId, label, onHover, xValues }: Props) {
  useObservable(themeStore);
  const box = useRef<HTMLDivElement>(null);
  const hover = useRef(onHover);
  hover.current = onHover;
  const extras = useRef({ lines, shade, marks });
  extras.current = { lines, shade, marks };

  useEffect(() => {
    const el = box.current;
    if (!el) return;
    const axis = cssColor("--plot-axis", "#2d3748");
    const grid = cssColor("--plot-grid", "#dde1e6");
    const bad = cssColor("--bad", "#9b1c1c");
    const measured = cssColor("--c-measured", "#0072b2");
    const busy = cssColor("--busy-bg", "#e1ecf7");
    const width = () => Math.max(220, Math.floor(el.clientWidth || 360));
    const shadeWindow = (u: uPlot) => {
      const sh = extras.current.shade;
      if (!sh) return;
      const { left, top, width: w, height: h } = u.bbox;
      const a = Math.max(left, u.valToPos(sh[0], "x", true));
      const b = Math.min(left + w, u.valToPos(sh[1], "x", true));
      if (b <= a) return;
      u.ctx.save();
      u.ctx.fillStyle = busy;
      u.ctx.fillRect(a, top, b - a, h);
      u.ctx.restore();
    };
    const draw = (u: uPlot) => {
      const ctx = u.ctx;
      const { left, top, width: w, height: h } = u.bbox;
      const px = devicePixelRatio;
      ctx.save();
      ctx.lineWidth = 1.5 * px;
      ctx.font = `${11 * px}px system-ui, sans-serif`;
      for (const l of extras.current.lines) {
        const y = u.valToPos(l.value, "y", true);
        if (y < top || y > top + h) continue;
        const bound = l.kind === "bound";
        ctx.strokeStyle = bound ? bad : measured;
        ctx.setLineDash(bound ? [6 * px, 4 * px] : [2 * px, 3 * px]);
        ctx.beginPath();
        ctx.moveTo(left, y);
        ctx.lineTo(left + w, y);
        ctx.stroke();
        // bounds labelled at the left, the measured value at the right: they never overlap
        ctx.fillStyle = bound ? bad : measured;
        ctx.textAlign = bound ? "left" : "right";
        const room = 14 * px;
        const below = l.below ? top + h - y >= room : y - top < room; // where it is wanted, if it fits
        ctx.textBaseline = below ? "top" : "bottom"; // uPlot leaves its axes' baseline set
        ctx.fillText(l.label, bound ? left + 4 * px : left + w - 4 * px, below ? y + 3 * px : y - 3 * px);
      }
      ctx.restore();
    };
    const drawMarks = (u: uPlot) => {
      const ctx = u.ctx;
      const { left, top, width: w, height: h } = u.bbox;
      const px = devicePixelRatio;
      ctx.save();
      ctx.strokeStyle = axis;
      ctx.fillStyle = axis;
      ctx.font = `${11 * px}px system-ui, sans-serif`;
      ctx.lineWidth = 1 * px;
      ctx.setLineDash([3 * px, 3 * px]);
      ctx.textAlign = "left";
      ctx.textBaseline = "top";
      for (const m of extras.current.marks) {
        const xp = u.valToPos(m.x, "x", true);
        if (xp < left || xp > left + w) continue;
        ctx.beginPath();
        ctx.moveTo(xp, top);
        ctx.lineTo(xp, top + h);
        ctx.stroke();
        ctx.fillText(m.label, xp + 3 * px, top + 2 * px);
      }
      ctx.restore();
    };
    const opts: uPlot.Options = {
      width: width(),
      height,
      legend: { show: false },
      cursor: { drag: { x: false, y: false }, points: { size: 7 } },
      scales: { x: xRange ? { time: false, range: () => xRange } : { time: false }, y: { range: () => yRange } },
      axes: [
        { stroke: axis, grid: { stroke: grid, width: 1 }, ticks: { stroke: grid }, size: 32, label: xLabel, labelSize: xLabel ? 16 : 0, ...(xValues ? { values: xValues } : {}), ...(xIncr ? { incrs: [xIncr, 2 * xIncr, 5 * xIncr, 10 * xIncr, 20 * xIncr, 50 * xIncr] } : {}) },
        { stroke: axis, grid: { stroke: grid, width: 1 }, ticks: { stroke: grid }, size: 56, space: 22 }, // a label every ~22 px: a few on a small plot
      ],
      series: [
        {},
        ...series.map((s) => ({
          label: s.label,
          stroke: cssColor(s.color, "#0072b2"),
          width: s.points ? 0 : (s.width ?? 1.5),
          spanGaps: false,
          ...(s.points
            ? { paths: () => null, points: { show: true, size: 9, fill: cssColor(s.color, "#0072b2"), stroke: cssColor(s.color, "#0072b2") } }
            : { points: { show: false } }),
        })),
      ],
      hooks: {
        drawAxes: [shadeWindow],
        draw: [draw, drawMarks],
        setCursor: [(u: uPlot) => hover.current?.(u.cursor.idx ?? null)],
      },
    };
    const data = [x, ...series.map((s) => s.values)] as uPlot.AlignedData;
    const plot = new uPlot(opts, data, el);
    const ro = new ResizeObserver(() => plot.setSize({ width: width(), height }));
    ro.observe(el);
    el.addEventListener("mouseleave", () => hover.current?.(null));
    return () => {
      ro.disconnect();
      plot.destroy();
    };
  }, [x, series, yRange[0], yRange[1], height, themeStore.theme, xRange?.[0], xRange?.[1], shade?.[0], shade?.[1], lines.map((l) => l.value).join(","), marks.map((m) => m.x).join(",")]);

  return <div class="mini-plot" ref={box} data-testid={testId} role="img" aria-label={label} />;
}
