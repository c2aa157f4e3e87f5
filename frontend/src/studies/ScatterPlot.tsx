/** An output against a parameter, one dot per point (SVG); a dot opens its point. */
import type { ResultColumn, ResultRow } from "../api/types";
import { niceTicks } from "../plots/ticks";
import { axisLabels, columnHeader, formatNumber, scatterData } from "./resultColumns";

interface Props {
  rows: ResultRow[];
  x: ResultColumn;
  y: ResultColumn;
  selected: number | null;
  kept?: Set<number> | null; // the parallel plot's filter: the points outside it faded
  onOpen: (index: number) => void;
}

const W = 520;
const H = 300;
const M = { left: 64, right: 12, top: 10, bottom: 40 };

export function ScatterPlot({ rows, x, y, selected, onOpen, kept = null }: Props) {
  const { points, xRange, yRange } = scatterData(rows, x.name, y.name);
  const pw = W - M.left - M.right;
  const ph = H - M.top - M.bottom;
  const sx = (v: number) => M.left + ((v - xRange[0]) / (xRange[1] - xRange[0])) * pw;
  const sy = (v: number) => M.top + ph - ((v - yRange[0]) / (yRange[1] - yRange[0])) * ph;
  const xt = niceTicks(xRange[0], xRange[1], pw, 60);
  const yt = niceTicks(yRange[0], yRange[1], ph, 28);
  const xl = axisLabels(xt);
  const yl = axisLabels(yt);
  return (
    <figure class="study-plot" data-testid="scatter-plot" data-points={points.length}>
      <figcaption>
        {columnHeader(y)} against {columnHeader(x)} ({points.length} points)
      </figcaption>
      <svg viewBox={`0 0 ${W} ${H}`} role="img" aria-label={`Scatter plot of ${columnHeader(y)} against ${columnHeader(x)}`}>
        <rect class="plot-bg" x={M.left} y={M.top} width={pw} height={ph} />
        {xt.map((t, i) => (
          <g key={`x${t}`}>
            <line class="grid" x1={sx(t)} x2={sx(t)} y1={M.top} y2={M.top + ph} />
            <text class="tick" x={sx(t)} y={M.top + ph + 14} text-anchor="middle">
              {xl[i]}
            </text>
          </g>
        ))}
        {yt.map((t, i) => (
          <g key={`y${t}`}>
            <line class="grid" x1={M.left} x2={M.left + pw} y1={sy(t)} y2={sy(t)} />
            <text class="tick" x={M.left - 4} y={sy(t) + 4} text-anchor="end">
              {yl[i]}
            </text>
          </g>
        ))}
        <text class="axis-label" x={M.left + pw / 2} y={H - 6} text-anchor="middle">
          {columnHeader(x)}
        </text>
        {points.map((p) => (
          // biome-ignore lint/a11y/useSemanticElements: an SVG mark cannot be a <button>; it opens its point
          <circle
            key={p.index}
            class={`dot ${selected === p.index ? "selected" : ""} ${kept && !kept.has(p.index) ? "faded" : ""}`}
            cx={sx(p.x)}
            cy={sy(p.y)}
            r={selected === p.index ? 6 : 4}
            role="button"
            tabIndex={0}
            aria-label={`Open point ${p.index}`}
            onClick={() => onOpen(p.index)}
            onKeyDown={(e) => (e.key === "Enter" || e.key === " ") && onOpen(p.index)}
            data-index={p.index}
          >
            <title>
              point {p.index}: {formatNumber(p.x)} → {formatNumber(p.y)}
            </title>
          </circle>
        ))}
      </svg>
    </figure>
  );
}
