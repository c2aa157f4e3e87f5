/**
 * Parallel coordinates (SVG): one axis per parameter and output, each scaled to its data, a
 * polyline per point coloured by the chosen output (blue low, orange high); a line opens its
 * point. Dragging along an axis brushes a range of it: the points inside every brush keep
 * their colour, the others fade; a click on an axis (no drag) removes its brush.
 */
import { useState } from "preact/hooks";
import type { ResultColumn, ResultRow } from "../api/types";
import { columnLabel, formatCell, formatNumber, shortLabel, wrapLabel } from "./resultColumns";
import { type Brush, type Brushes, brushOf, brushedIndices, parallelLayout, rampColor, scaleTo } from "./parallelCoordinates";

interface Props {
  rows: ResultRow[];
  columns: ResultColumn[]; // the axes, left to right
  colorBy: string | null;
  selected: number | null;
  onOpen: (index: number) => void;
  brushes: Brushes;
  onBrush: (column: string, brush: Brush | null) => void;
}

const MIN_DRAG = 0.01; // of the axis: less is a click (removes the axis' brush)
const HIT = 24; // the width of an axis' drag area [px]

const H = 320;
const M = { top: 66, bottom: 28, side: 80 };
const STEP = 150;
const LABEL_CHARS = 22; // per line, at the step between axes
const LINE = 12;

export function ParallelPlot({ rows, columns, colorBy, selected, onOpen, brushes, onBrush }: Props) {
  const { axes, lines } = parallelLayout(rows, columns, colorBy);
  const [drag, setDrag] = useState<{ axis: number; t0: number; t1: number } | null>(null);
  const kept = brushedIndices(rows, brushes);
  const W = Math.max(360, M.side * 2 + STEP * Math.max(1, axes.length - 1));
  const ph = H - M.top - M.bottom;
  const ax = (i: number) => (axes.length === 1 ? W / 2 : M.side + ((W - 2 * M.side) * i) / (axes.length - 1));
  const ay = (t: number) => M.top + ph - t * ph;
  /** 0..1 up the axis at the pointer's height. */
  const tAt = (e: PointerEvent) => {
    const svg = (e.currentTarget as SVGElement).ownerSVGElement;
    const m = svg?.getScreenCTM();
    if (!svg || !m) return 0;
    const p = new DOMPoint(e.clientX, e.clientY).matrixTransform(m.inverse());
    return Math.min(1, Math.max(0, (M.top + ph - p.y) / ph));
  };
  const end = (e: PointerEvent) => {
    if (!drag) return;
    const a = axes[drag.axis];
    const t1 = tAt(e);
    setDrag(null);
    if (!a) return;
    onBrush(a.name, Math.abs(t1 - drag.t0) < MIN_DRAG ? null : brushOf(a, drag.t0, t1));
  };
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
    <figure class="study-plot" data-testid="parallel-plot" data-lines={lines.length} data-brushed={kept ? kept.size : undefined}>
      <figcaption>
        Parallel coordinates ({kept ? `${kept.size} of ${lines.length}` : lines.length} points{colorBy ? `, coloured by ${columnLabel(colorBy)}` : ""})
        <span class="sub"> · drag along an axis to filter, click it to clear</span>
      </figcaption>
      <div class="plot-scroll">
        <svg viewBox={`0 0 ${W} ${H}`} width={W} height={H} role="img" aria-label={`Parallel coordinates of ${axes.map((a) => a.label).join(", ")}`}>
          {(kept ? [...lines].sort((a, b) => Number(kept.has(a.index)) - Number(kept.has(b.index))) : lines).map((l) => (
            // biome-ignore lint/a11y/useSemanticElements: an SVG mark cannot be a <button>; it opens its point
            <path
              key={l.index}
              class={`pline ${selected === l.index ? "selected" : ""} ${kept && !kept.has(l.index) ? "faded" : ""}`}
              d={path(l.ys)}
              stroke={kept && !kept.has(l.index) ? undefined : rampColor(l.colorT)}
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
            const b = brushes[a.name];
            // the brush drawn: the one being dragged, else the stored one (in the axis' 0..1)
            const band: [number, number] | null =
              drag?.axis === i
                ? [Math.min(drag.t0, drag.t1), Math.max(drag.t0, drag.t1)]
                : b
                  ? [scaleTo(b[0], a.min, a.max), scaleTo(b[1], a.min, a.max)]
                  : null;
            return (
            <g key={a.name} class="paxis" data-column={a.name} data-brush={b ? `${b[0]},${b[1]}` : undefined}>
              <line x1={ax(i)} x2={ax(i)} y1={M.top} y2={M.top + ph} />
              {band ? (
                <rect class="pbrush" x={ax(i) - 7} width={14} y={ay(band[1])} height={Math.max(2, ay(band[0]) - ay(band[1]))}>
                  {b ? <title>{`${formatNumber(b[0])} … ${formatNumber(b[1])}`}</title> : null}
                </rect>
              ) : null}
              <rect
                class="pbrush-hit"
                x={ax(i) - HIT / 2}
                width={HIT}
                y={M.top - 4}
                height={ph + 8}
                data-testid="parallel-axis"
                onPointerDown={(e) => {
                  (e.currentTarget as SVGElement).setPointerCapture?.(e.pointerId);
                  const t = tAt(e);
                  setDrag({ axis: i, t0: t, t1: t });
                  e.preventDefault();
                }}
                onPointerMove={(e) => {
                  if (drag?.axis === i) setDrag({ ...drag, t1: tAt(e) });
                }}
                onPointerUp={end}
                onPointerCancel={() => setDrag(null)}
              />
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
