/**
 * The live plots of the console: one chart per `CONSOLE_PLOTS` entry, fed from the live ring
 * once per animation frame when new data came (or the view, size or markers changed), each
 * window min/max-decimated to about two points per pixel column. Zooming pauses all plots
 * (TimeViewSync); "Back to live" and the space bar resume. Each live draw tells the store the
 * newest sample it shows (the "display behind" of the health strip); while the page is behind
 * the stream, the plots draw at most `BEHIND_DRAW_MS` apart so the page can catch up. The
 * charts are remade on a theme change (their colours come from the theme's CSS variables).
 * The widest plot's width and the live window set what the stream sends this page
 * (`LiveStore.setPlotDemand`: ~2 samples per pixel column over the window, live/sampling.ts).
 */
import { useEffect, useRef, useState } from "preact/hooks";
import { arraySource, minMaxDecimate } from "../live/decimate";
import type { LiveStore } from "../live/store";
import { type Marker, TimeChart } from "./chart";
import type { TimeCursor, TimeViewSync } from "./cursor";
import { CONSOLE_PLOTS, limitLines } from "./specs";
import { stepBands } from "./stepBands";
import { useObservable } from "../observable";
import { themeStore } from "../theme";
import { WARN_S } from "../live/liveStatus";

const BEHIND_DRAW_MS = 250;

export interface PlotPerf {
  redraws: number;
  drawMs: number;
  lastPoints: number;
  yTicks: Record<string, number[]>; // the y-axis ticks each plot drew last (browser tests)
}

declare global {
  interface Window {
    __hilsPlotPerf?: PlotPerf;
  }
}

interface Props {
  store: LiveStore;
  cursor: TimeCursor;
  view: TimeViewSync;
  height?: number;
}

/** Plot height that fits four plots (two rows of two on wide screens) in the window. */
function fitHeight(): number {
  const wide = window.innerWidth >= 1800;
  const rows = wide ? 2 : 4;
  const free = window.innerHeight - 222 - rows * 40; // header, health strip, readouts, toolbar
  return Math.max(76, Math.min(320, Math.floor(free / rows)));
}

export function LivePlots({ store, cursor, view, height: fixedHeight }: Props) {
  const [autoHeight, setAutoHeight] = useState(fitHeight);
  useEffect(() => {
    const onResize = () => setAutoHeight(fitHeight());
    window.addEventListener("resize", onResize);
    return () => window.removeEventListener("resize", onResize);
  }, []);
  const height = fixedHeight ?? autoHeight;
  const theme = useObservable(themeStore).theme;
  const boxes = useRef<(HTMLDivElement | null)[]>([]);
  const wrap = useRef<HTMLDivElement>(null);
  const chartsRef = useRef<TimeChart[]>([]);

  useEffect(() => {
    const perf: PlotPerf = { redraws: 0, drawMs: 0, lastPoints: 0, yTicks: {} };
    window.__hilsPlotPerf = perf;
    const charts: TimeChart[] = [];
    const widthOf = (el: HTMLElement | null | undefined) =>
      Math.max(200, Math.floor(el?.parentElement?.clientWidth ?? wrap.current?.clientWidth ?? 600) - 10);
    CONSOLE_PLOTS.forEach((spec, i) => {
      const el = boxes.current[i];
      if (el) charts.push(new TimeChart(el, spec, { cursor, view, width: widthOf(el), height }));
    });
    chartsRef.current = charts;
    const cols = charts.map((c) => c.spec.series.map((s) => store.names.indexOf(s.key)));
    const stepCol = store.names.indexOf("step_index");
    let dirty = true;
    let limitsFor: unknown ;
    let notesLen = -1;
    let stepsFor = store.steps;
    let frame = 0;
    let drawnAt = 0;
    let demandFor = ""; // the width and window last told to the store
    const tellDemand = () => {
      const widthPx = Math.max(0, ...charts.map((c) => c.plot.bbox.width / devicePixelRatio));
      const key = `${widthPx}|${view.view.windowS}`;
      if (key === demandFor || !(widthPx > 0)) return;
      demandFor = key;
      store.setPlotDemand(widthPx, view.view.windowS);
    };
    const draw = () => {
      frame = 0;
      if (!dirty) return;
      const t0p = performance.now();
      if (store.clock.backlogS > WARN_S && t0p - drawnAt < BEHIND_DRAW_MS) {
        frame = requestAnimationFrame(draw); // behind the stream: give the messages the time
        return;
      }
      dirty = false;
      drawnAt = t0p;
      const ring = store.ring;
      const newest = store.newestT() ?? 0;
      const [x0, x1] = view.range(newest);
      store.markDrawn(view.live ? newest : null);
      const [start, end] = ring.window(x0 - store.samplePeriodS * 2, x1);
      const time = ring.column(0, start, end);
      if (limitsFor !== store.limits) {
        limitsFor = store.limits;
        const lines = limitLines(store.limits);
        for (const c of charts) c.setLimits(lines[c.spec.id] ?? []);
      }
      if (notesLen !== store.notes.length) {
        notesLen = store.notes.length;
        const markers: Marker[] = store.notes.map((n) => ({ t: n.t_s, label: n.text, kind: n.kind }));
        for (const c of charts) c.setMarkers(markers);
      }
      // a test's steps: bands from the window's step_index, once per draw for every plot
      const bands = stepCol >= 0 ? stepBands(time, ring.column(stepCol, start, end), store.steps) : [];
      let points = 0;
      charts.forEach((c, k) => {
        c.setSteps(bands, false); // drawn by setData below
        const ys = cols[k]!.map((ci, s) => {
          const col = ci >= 0 ? ring.column(ci, start, end) : new Float64Array(time.length).fill(NaN);
          const scale = c.spec.series[s]!.scale;
          if (scale !== undefined) for (let j = 0; j < col.length; j++) col[j]! *= scale;
          return col;
        });
        const buckets = Math.max(50, Math.floor(c.plot.bbox.width / devicePixelRatio) || 500);
        const d = minMaxDecimate(arraySource(time, ys), ys.length, buckets, store.gapThresholdS);
        points += d.points;
        c.setData(d.data, [x0, x1], d.gaps);
        perf.yTicks[c.spec.id] = c.yTicks;
      });
      tellDemand();
      perf.redraws++;
      perf.lastPoints = points;
      perf.drawMs += performance.now() - t0p;
    };
    const schedule = () => {
      dirty = true;
      if (!frame) frame = requestAnimationFrame(draw);
    };
    const offData = store.onData(schedule);
    const offView = view.listen(schedule);
    const offStore = store.subscribe(() => {
      if (limitsFor !== store.limits || notesLen !== store.notes.length || stepsFor !== store.steps) {
        stepsFor = store.steps;
        schedule();
      }
    });
    const ro = new ResizeObserver(() => {
      for (const c of charts) c.setSize(widthOf(c.el), height);
      schedule();
    });
    if (wrap.current) ro.observe(wrap.current);
    schedule();
    return () => {
      if (frame) cancelAnimationFrame(frame);
      offData();
      offView();
      offStore();
      ro.disconnect();
      for (const c of charts) c.destroy();
      store.markDrawn(null);
    };
  }, [store, cursor, view, height, theme]);

  return (
    <div class="plots" ref={wrap}>
      {CONSOLE_PLOTS.map((spec, i) => (
        <figure class="plot" key={spec.id} data-plot={spec.id}>
          <figcaption>
            {spec.title} [{spec.unit}]
          </figcaption>
          <div
            class="plot-canvas"
            ref={(el) => {
              boxes.current[i] = el;
            }}
            // biome-ignore lint/a11y/noNoninteractiveTabindex: the arrow keys step the time cursor on this plot, so it must take the focus
            tabIndex={0}
            onKeyDown={(ev) => {
              const chart = chartsRef.current[i];
              if (!chart) return;
              if (ev.key === "ArrowLeft" || ev.key === "ArrowRight") {
                ev.preventDefault();
                chart.stepCursor(ev.key === "ArrowLeft" ? -1 : 1);
              }
            }}
            role="img"
            aria-label={`${spec.title} over time, ${spec.series.map((s) => s.label).join(" and ")}`}
          />
        </figure>
      ))}
    </div>
  );
}
