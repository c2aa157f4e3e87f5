/**
 * "Against measurement" on the run page: when the run's cycle has a measured reference
 * (GET /api/runs/{run_id}/measured answers 200), one overlay per signal (the run, and the
 * measurement shifted by the estimated delay), the table of differences (RMS, max and mean in
 * the signal's unit, RMS and max in % of the measured range), the delay and the signal it was
 * estimated on, and a chooser of the compared signals ("Strokes" is the paper's figure: the
 * cylinder strokes, model vs experiment). A cycle without a reference (422 at `run_id`) shows
 * nothing.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import type { ApiClient } from "../api/client";
import { ErrorText } from "../components/ErrorText";
import { TimeCursor } from "../plots/cursor";
import { StaticPlot } from "../plots/StaticPlot";
import { FieldDataApi, isNoReference } from "./fieldApi";
import { differenceRows, formatDelay, measuredPlots, spanOf } from "./measuredSeries";
import type { MeasuredComparison } from "./types";

const STROKES = ["boom_stroke_m", "arm_stroke_m", "bucket_stroke_m"];
const MAX_POINTS = 1000;

const v3 = (v: number | null) => {
  if (v === null || !Number.isFinite(v)) return "–";
  const a = Math.abs(v);
  return a >= 100 ? v.toFixed(1) : a >= 1 ? v.toFixed(3) : v.toPrecision(3);
};
const pct = (v: number | null) => (v === null ? "–" : `${v.toFixed(2)} %`);

export function MeasuredPanel({ api, runId, ready }: { api: ApiClient; runId: string; ready: boolean }) {
  const fd = useMemo(() => new FieldDataApi(api), [api]);
  const [cmp, setCmp] = useState<MeasuredComparison | null>(null);
  const [available, setAvailable] = useState<string[]>([]);
  const [chosen, setChosen] = useState<string[]>([]); // empty: the server's default choice
  const [none, setNone] = useState(false);
  const [error, setError] = useState<unknown>(null);
  const cursor = useMemo(() => new TimeCursor(), [runId]);

  useEffect(() => {
    if (!ready || none) return;
    const ctl = new AbortController();
    fd.measured(runId, chosen, MAX_POINTS, ctl.signal)
      .then((c) => {
        setCmp(c);
        setError(null);
        if (!available.length) {
          fd.cycle(c.cycle)
            .then((d) => setAvailable(d.reference_signals?.length ? d.reference_signals : c.signals.map((s) => s.signal)))
            .catch(() => setAvailable(c.signals.map((s) => s.signal)));
        }
      })
      .catch((e) => {
        if (e instanceof DOMException && e.name === "AbortError") return;
        if (isNoReference(e)) setNone(true);
        else setError(e);
      });
    return () => ctl.abort();
  }, [runId, ready, chosen.join(",")]);

  const plots = useMemo(() => (cmp ? measuredPlots(cmp) : []), [cmp]);
  const rows = useMemo(() => (cmp ? differenceRows(cmp.signals) : []), [cmp]);
  if (none || (!cmp && !error)) return null;
  const shown = cmp ? cmp.signals.map((s) => s.signal) : chosen;
  const toggle = (s: string) => setChosen(shown.includes(s) ? shown.filter((x) => x !== s) : [...shown, s]);
  const strokes = available.filter((s) => STROKES.includes(s));
  const span: [number, number] = cmp ? (cmp.window_s[1] > cmp.window_s[0] ? cmp.window_s : spanOf(cmp.time_s)) : [0, 1];

  return (
    <section class="measured-panel" aria-labelledby="measured-title" data-testid="measured-panel">
      <h2 id="measured-title">Against measurement</h2>
      <ErrorText error={error} />
      {cmp ? (
        <>
          <p data-testid="measured-facts">
            Measured reference <strong>{cmp.source_file}</strong> of cycle {cmp.cycle} · delay{" "}
            <strong data-testid="measured-delay" data-delay-s={cmp.delay_s}>
              {formatDelay(cmp.delay_s)}
            </strong>{" "}
            estimated on <span data-testid="measured-delay-signal">{cmp.delay_signal}</span> · window {cmp.window_s[0].toFixed(2)}–
            {cmp.window_s[1].toFixed(2)} s
          </p>
          <fieldset class="measured-chooser">
            <legend>Compared signals</legend>
            {strokes.length ? (
              <button type="button" class="small" data-testid="measured-strokes" onClick={() => setChosen(strokes)}>
                Strokes: model vs experiment
              </button>
            ) : null}
            {available.map((s) => (
              <label key={s} class="inline">
                <input type="checkbox" checked={shown.includes(s)} disabled={shown.length === 1 && shown.includes(s)} onChange={() => toggle(s)} /> {s}
              </label>
            ))}
          </fieldset>
          <div class="table-scroll">
            <table class="list compact" data-testid="measured-table">
              <thead>
                <tr>
                  <th scope="col">Signal</th>
                  <th scope="col">Measured channel</th>
                  <th scope="col">Unit</th>
                  <th scope="col">RMS difference</th>
                  <th scope="col">Max |difference|</th>
                  <th scope="col">Mean difference</th>
                  <th scope="col">Measured range</th>
                  <th scope="col">RMS [% of range]</th>
                  <th scope="col">Max [% of range]</th>
                </tr>
              </thead>
              <tbody>
                {rows.map((r) => (
                  <tr key={r.signal} data-signal={r.signal}>
                    <td>{r.signal}</td>
                    <td>{r.column}</td>
                    <td>{r.unit}</td>
                    <td class="num">{v3(r.rms)}</td>
                    <td class="num">{v3(r.maxAbs)}</td>
                    <td class="num">{v3(r.mean)}</td>
                    <td class="num">{v3(r.range)}</td>
                    <td class="num" data-testid="rms-pct">
                      {pct(r.rmsPct)}
                    </td>
                    <td class="num">{pct(r.maxPct)}</td>
                  </tr>
                ))}
              </tbody>
            </table>
          </div>
          {plots.map((p) => (
            <StaticPlot key={p.spec.id} spec={p.spec} data={p.data} xRange={span} cursor={cursor} height={160} />
          ))}
        </>
      ) : null}
    </section>
  );
}
