/**
 * Parallel coordinates (SVG): one axis per parameter and output, each scaled to its data, a
 * polyline per point coloured by the chosen output (blue low, orange high); a line opens its point.
 */
import type { ResultColumn, ResultRow } from "../api/types";
import { columnLabel, formatCell } from "./resultColumns";
import { parallelLayout, rampColor } from "./parallelCoordinates";

interface Props {
  rows: ResultRow[];
  columns: ResultColumn[]; // the axes, left to right
  colorBy: string | null;
  selected: number | null;
  onOpen: (index: number) => void;
}

const H = 300;
const M = { top: 48, bottom: 28, side: 90 };
const STEP = 150;
const LABEL_CHARS = 24;

export function ParallelPlot({ rows, columns, colorBy, selected, onOpen }: Props) {
  const { axes, lines } = parallelLayout(rows, columns, colorBy);
  const W = Math.max(360, M.side * 2 + STEP * Math.max(1, axes.length - 1));
  const ph = H - M.top - M.bottom;
  const ax = (i: number) => (axes.length === 1 ? W / 2 : M.side + ((W - 2 * M.side) * i) / (axes.length - 1));
  const ay = (t: number) => M.top + ph - t * ph;
  const path = (ys: (number | null)[]) => {
    let d = "";
    let pen = false;
    ys.forEach((t, i) => {
      if (t === null) {
        pen = false;
        return;
      }
      d += `${pen ? "L" : "M"}${ax(i).toFixed(1)},${ay(t).toFixed(1)}`;
      pen = true;
    });
    return d;
  };
  return (
    <figure class="study-plot" data-testid="parallel-plot" data-lines={lines.length}>
      <figcaption>
        Parallel coordinates ({lines.length} points{colorBy ? `, coloured by ${columnLabel(colorBy)}` : ""})
      </figcaption>
      <div class="plot-scroll">
        <svg viewBox={`0 0 ${W} ${H}`} width={W} height={H} role="img" aria-label={`Parallel coordinates of ${axes.map((a) => a.label).join(", ")}`}>
          {lines.map((l) => (
            // biome-ignore lint/a11y/useSemanticElements: an SVG mark cannot be a <button>; it opens its point
            <path
              key={l.index}
              class={`pline ${selected === l.index ? "selected" : ""}`}
              d={path(l.ys)}
              stroke={rampColor(l.colorT)}
              role="button"
              tabIndex={-1}
              aria-label={`Open point ${l.index}`}
              onClick={() => onOpen(l.index)}
              onKeyDown={(e) => e.key === "Enter" && onOpen(l.index)}
              data-index={l.index}
            >
              <title>point {l.index}</title>
            </path>
          ))}
          {axes.map((a, i) => (
            <g key={a.name} class="paxis">
              <line x1={ax(i)} x2={ax(i)} y1={M.top} y2={M.top + ph} />
              <text class="axis-label" x={ax(i)} y={M.top - (i % 2 ? 20 : 34)} text-anchor="middle">
                {a.label.length > LABEL_CHARS ? `…${a.label.slice(-(LABEL_CHARS - 1))}` : a.label}
                <title>{a.label}</title>
              </text>
              <text class="tick" x={ax(i)} y={M.top - 6} text-anchor="middle">
                {formatCell(a.max)}
              </text>
              <text class="tick" x={ax(i)} y={M.top + ph + 14} text-anchor="middle">
                {formatCell(a.min)}
              </text>
            </g>
          ))}
        </svg>
      </div>
    </figure>
  );
}
