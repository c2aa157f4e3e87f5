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
}

interface Props {
  x: number[];
  series: MiniSeries[];
  lines?: MiniLine[];
  shade?: [number, number] | null; // the judged window, shaded
  yRange: [number, number];
  xLabel?: string;
  height?: number;
  testId?: string;
  label: string; // what the chart shows, for a screen reader
  onHover?: (index: number | null) => void;
  xValues?: (u: uPlot, splits: number[]) => string[];
}

export function MiniPlot({ x, series, lines = [], shade = null, yRange, xLabel, height = 150, testId, label, onHover, xValues }: Props) {
  useObservable(themeStore);
  const box = useRef<HTMLDivElement>(null);
  const hover = useRef(onHover);
  hover.current = onHover;
  const extras = useRef({ lines, shade });
  extras.current = { lines, shade };

  useEffect(() => {
    const el = box.current;
    if (!el) return;
    const axis = cssColor("--plot-axis", "#2d3748");
    const grid = cssColor("--plot-grid", "#dde1e6");
    const bad = cssColor("--bad", "#9b1c1c");
    const measured = cssColor("--c-measured", "#0072b2");
    const busy = cssColor("--busy-bg", "#e1ecf7");
    const width = () => Math.max(220, Math.floor(el.clientWidth || 360));
    const draw = (u: uPlot) => {
      const ctx = u.ctx;
      const { left, top, width: w, height: h } = u.bbox;
      ctx.save();
      const s = extras.current.shade;
      if (s) {
        const a = Math.max(left, u.valToPos(s[0], "x", true));
        const b = Math.min(left + w, u.valToPos(s[1], "x", true));
        if (b > a) {
          ctx.fillStyle = busy;
          ctx.globalAlpha = 0.55;
          ctx.fillRect(a, top, b - a, h);
          ctx.globalAlpha = 1;
        }
      }
      ctx.lineWidth = 1.5 * devicePixelRatio;
      ctx.font = `${11 * devicePixelRatio}px system-ui, sans-serif`;
      for (const l of extras.current.lines) {
        const y = u.valToPos(l.value, "y", true);
        if (y < top || y > top + h) continue;
        ctx.strokeStyle = l.kind === "bound" ? bad : measured;
        ctx.setLineDash(l.kind === "bound" ? [6 * devicePixelRatio, 4 * devicePixelRatio] : [2 * devicePixelRatio, 3 * devicePixelRatio]);
        ctx.beginPath();
        ctx.moveTo(left, y);
        ctx.lineTo(left + w, y);
        ctx.stroke();
        ctx.fillStyle = l.kind === "bound" ? bad : measured;
        ctx.textAlign = "right";
        ctx.fillText(l.label, left + w - 4 * devicePixelRatio, y - 3 * devicePixelRatio);
      }
      ctx.restore();
    };
    const opts: uPlot.Options = {
      width: width(),
      height,
      legend: { show: false },
      cursor: { drag: { x: false, y: false }, points: { size: 7 } },
      scales: { x: { time: false }, y: { range: () => yRange } },
      axes: [
        { stroke: axis, grid: { stroke: grid, width: 1 }, ticks: { stroke: grid }, size: 32, label: xLabel, labelSize: xLabel ? 16 : 0, ...(xValues ? { values: xValues } : {}) },
        { stroke: axis, grid: { stroke: grid, width: 1 }, ticks: { stroke: grid }, size: 56 },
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
        draw: [draw],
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
  }, [x, series, yRange[0], yRange[1], height, themeStore.theme, shade?.[0], shade?.[1], lines.map((l) => l.value).join(",")]);

  return <div class="mini-plot" ref={box} data-testid={testId} role="img" aria-label={label} />;
}
