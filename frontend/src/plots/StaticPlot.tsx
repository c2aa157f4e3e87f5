/** A plot of given (already decimated) data: cycle previews, recorded runs, comparisons. */
import { useEffect, useRef } from "preact/hooks";
import { type LimitLine, type Marker, type PlotSpec, TimeChart } from "./chart";
import type { StepBand } from "./stepBands";
import type { TimeCursor } from "./cursor";

interface Props {
  spec: PlotSpec;
  data: (number | null)[][];
  xRange: [number, number];
  cursor: TimeCursor;
  markers?: Marker[];
  limits?: LimitLine[];
  gaps?: Array<[number, number]>;
  steps?: StepBand[];
  onZoom?: (t0: number, t1: number) => void;
  height?: number;
}

export function StaticPlot({ spec, data, xRange, cursor, markers, limits, gaps, steps, onZoom, height = 180 }: Props) {
  const box = useRef<HTMLDivElement>(null);
  const wrap = useRef<HTMLElement>(null);
  const chart = useRef<TimeChart | null>(null);
  const zoomRef = useRef(onZoom);
  zoomRef.current = onZoom;

  useEffect(() => {
    if (!box.current) return;
    const width = () => Math.max(200, Math.floor(wrap.current?.clientWidth ?? 600) - 4);
    const c = new TimeChart(box.current, spec, {
      cursor,
      width: width(),
      height,
      onZoom: (a, b) => zoomRef.current?.(a, b),
    });
    chart.current = c;
    const ro = new ResizeObserver(() => c.setSize(width(), height));
    if (wrap.current) ro.observe(wrap.current);
    return () => {
      ro.disconnect();
      c.destroy();
      chart.current = null;
    };
  }, [spec, cursor, height]);

  useEffect(() => {
    chart.current?.setData(data, xRange, gaps ?? []);
  }, [data, xRange[0], xRange[1], gaps, spec, cursor, height]);
  useEffect(() => {
    chart.current?.setMarkers(markers ?? []);
  }, [markers, spec, cursor, height]);
  useEffect(() => {
    chart.current?.setLimits(limits ?? []);
  }, [limits, spec, cursor, height]);
  useEffect(() => {
    chart.current?.setSteps(steps ?? []);
  }, [steps, spec, cursor, height]);

  return (
    <figure class="plot" ref={wrap} data-plot={spec.id}>
      <figcaption>
        {spec.title}
        {spec.unit ? ` [${spec.unit}]` : ""}
      </figcaption>
      <div
        class="plot-canvas"
        ref={box}
        // biome-ignore lint/a11y/noNoninteractiveTabindex: the arrow keys step the time cursor on this plot, so it must take the focus
        tabIndex={0}
        role="img"
        aria-label={`${spec.title}: ${spec.series.map((s) => s.label).join(", ")}`}
        onKeyDown={(ev) => {
          if (ev.key === "ArrowLeft" || ev.key === "ArrowRight") {
            ev.preventDefault();
            chart.current?.stepCursor(ev.key === "ArrowLeft" ? -1 : 1);
          }
        }}
      />
    </figure>
  );
}

/** Distinct colours for signal lists. */
export const PALETTE = ["#2b6cb0", "#9c4221", "#2f855a", "#6b46c1", "#b7791f", "#c53030", "#2c7a7b", "#97266d", "#4a5568", "#dd6b20"];
