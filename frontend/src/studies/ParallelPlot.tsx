/**
 * Parallel coordinates (SVG): one axis per parameter and output, each scaled to its data, a
 * polyline per point coloured by the chosen output (blue low, orange high); a line opens its point.
 */
import type { ResultColumn, ResultRow } from "../api/types";
import { columnLabel, formatCell, shortLabel, wrapLabel } from "./resultColumns";
import { parallelLayout, rampColor } from "./parallelCoordinates";

interface Props {
  rows: ResultRow[];
  columns: ResultColumn[]; // the axes, left to right
  colorBy: string | null;
  selected: number | null;
  onOpen: (index: number) => void;
}

const H = 320;
const M = { top: 66, bottom: 28, side: 80 };
const STEP = 150;
const LABEL_CHARS = 22; // per line, at the step between axes
const LINE = 12;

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
          {axes.map((a, i) => {
            const name = wrapLabel(shortLabel(a.name), LABEL_CHARS, 2);
            const lines = name.length + (a.unit ? 1 : 0);
            return (
            <g key={a.name} class="paxis">
              <line x1={ax(i)} x2={ax(i)} y1={M.top} y2={M.top + ph} />
              <text class="axis-label" x={ax(i)} y={M.top - 20 - (lines - 1) * LINE} text-anchor="middle">
                <title>{a.label}</title>
                {name.map((line, k) => (
                  <tspan key={line} x={ax(i)} dy={k === 0 ? 0 : LINE}>
                    {line}
                  </tspan>
                ))}
                {a.unit ? (
                  <tspan class="axis-unit" x={ax(i)} dy={LINE}>
                    [{a.unit}]
                  </tspan>
                ) : null}
              </text>
              <text class="tick" x={ax(i)} y={M.top - 6} text-anchor="middle">
                {formatCell(a.max)}
              </text>
              <text class="tick" x={ax(i)} y={M.top + ph + 14} text-anchor="middle">
                {formatCell(a.min)}
              </text>
            </g>
            );
          })}
        </svg>
      </div>
    </figure>
  );
}
