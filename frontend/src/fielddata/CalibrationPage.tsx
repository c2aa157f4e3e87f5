/**
 * One calibration (/calibrations/:id): its status and progress (polled every 1 s while queued or
 * running: evaluations of the budget, iteration, cost and best cost, elapsed time), cancel for
 * engineers, the error of a failed one, and once done the result and the overlay of measured,
 * model before and model after per signal.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import { ErrorText } from "../components/ErrorText";
import { TimeCursor } from "../plots/cursor";
import { StaticPlot } from "../plots/StaticPlot";
import { onLinkClick } from "../router";
import type { Session } from "../session";
import { CalibrationResultView } from "./CalibrationResultView";
import { formatWhen } from "./CycleProvenance";
import { FieldDataApi } from "./fieldApi";
import { overlayPlots, spanOf } from "./measuredSeries";
import type { Calibration, CalibrationOverlay } from "./types";
import "./fielddata.css";

const POLL_MS = 1000;
const ACTIVE = new Set(["queued", "running"]);
const g = (v: number | null) => (v === null || !Number.isFinite(v) ? "–" : Number(v.toPrecision(4)).toString());

export function CalibrationPage({ session, id }: { session: Session; id: number }) {
  const fd = useMemo(() => new FieldDataApi(session.api), [session.api]);
  const [cal, setCal] = useState<Calibration | null>(null);
  const [overlay, setOverlay] = useState<CalibrationOverlay | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [cancelling, setCancelling] = useState(false);
  const [tick, setTick] = useState(0);
  const cursor = useMemo(() => new TimeCursor(), [id]);

  useEffect(() => {
    let stop = false;
    let timer: ReturnType<typeof setTimeout> | undefined;
    const load = async () => {
      try {
        const c = await fd.calibration(id);
        if (stop) return;
        setCal(c);
        setError(null);
        if (ACTIVE.has(c.status)) timer = setTimeout(load, POLL_MS);
      } catch (e) {
        if (stop) return;
        setError(e);
        timer = setTimeout(load, 4 * POLL_MS);
      }
    };
    void load();
    return () => {
      stop = true;
      if (timer) clearTimeout(timer);
    };
  }, [id, tick]);

  const done = cal?.status === "done";
  useEffect(() => {
    if (!done) return;
    let stop = false;
    fd.overlay(id)
      .then((o) => !stop && setOverlay(o))
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [id, done]);
  const plots = useMemo(() => (overlay ? overlayPlots(overlay) : []), [overlay]);

  if (!cal) {
    return (
      <main class="page">
        <h1>Calibration {id}</h1>
        {error ? <ErrorText error={error} /> : <p>Loading…</p>}
      </main>
    );
  }
  const p = cal.progress;
  const active = ACTIVE.has(cal.status);
  const cancel = async () => {
    setCancelling(true);
    try {
      await fd.cancelCalibration(id);
      setTick((t) => t + 1);
    } catch (e) {
      setError(e);
    } finally {
      setCancelling(false);
    }
  };
  return (
    <main class="page calibration-page">
      <div class="page-head">
        <h1>
          Calibration <span data-testid="calibration-name">{cal.name}</span>
        </h1>
        <span class={`badge status ${cal.status}`} data-testid="calibration-status">
          {cal.status}
        </span>
        <span>
          machine {cal.machine} · cycle {cal.cycle} · by {cal.created_by} · {formatWhen(cal.created_at)}
          {cal.ended_at ? ` – ${formatWhen(cal.ended_at)}` : ""}
        </span>
        <a href="/calibrations" onClick={onLinkClick}>
          All calibrations
        </a>
      </div>
      <p class="info" data-testid="calibration-progress">
        <progress value={p.evaluations} max={Math.max(1, p.max_evaluations)} /> {p.evaluations} / {p.max_evaluations} evaluations · iteration{" "}
        {p.iteration} · cost {g(p.cost)} · best {g(p.best_cost)} · {p.elapsed_s.toFixed(1)} s
      </p>
      {active && session.can("engineer") ? (
        <button type="button" data-testid="cancel-calibration" disabled={cancelling} onClick={cancel}>
          {cancelling ? "Cancelling…" : "Cancel"}
        </button>
      ) : null}
      {cal.error ? (
        <p class="error" role="alert" data-testid="calibration-error">
          {cal.error}
        </p>
      ) : null}
      <ErrorText error={error} />
      {cal.result ? <CalibrationResultView result={cal.result} cycle={cal.cycle} /> : null}
      {plots.length ? (
        <section aria-labelledby="overlay-title" data-testid="calibration-overlay">
          <h2 id="overlay-title">Measured, model before and after</h2>
          {plots.map((pl) => (
            <StaticPlot key={pl.spec.id} spec={pl.spec} data={pl.data} xRange={spanOf(overlay!.time_s)} cursor={cursor} height={160} />
          ))}
        </section>
      ) : null}
    </main>
  );
}
