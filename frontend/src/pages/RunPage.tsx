/**
 * One run: its record, plots of any of its signals over the whole run with zoom (the trace is
 * fetched again, min/max-decimated, for the zoomed window), notes and events on the plots, the
 * 3D replay on the same time cursor, exports, a comparison with another run, and (for a cycle
 * imported from a measured log) the run against the measurement.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import type { RunDetail, RunPublic, SignalsPublic, TracePublic } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { MeasuredPanel } from "../fielddata/MeasuredPanel";
import { NoteBox, noteWhere } from "../components/NoteBox";
import { Replay3D } from "../components/Replay3D";
import { RunRecord } from "../components/RunRecord";
import { StopControl } from "../components/StopControl";
import { isFinalStatus, type LiveStore } from "../live/store";
import type { Marker } from "../plots/chart";
import { TimeCursor } from "../plots/cursor";
import { StaticPlot } from "../plots/StaticPlot";
import { alignedFor, specsByUnit } from "../plots/tracePlots";
import { limitLinesFor } from "../plots/specs";
import { stepBands, stepTableOf } from "../plots/stepBands";
import { navigate, onLinkClick } from "../router";
import { TestResult } from "../results/TestResult";
import { runTimes } from "../runTimes";
import type { Session } from "../session";

const DEFAULTS_HILS = ["speed_request_rad_per_s", "speed_measured_rad_per_s", "torque_command_Nm", "torque_measured_Nm", "boom_stroke_m"];
const DEFAULTS_SIM = ["motor_speed_target_rad_per_s", "motor_speed_rad_per_s", "shaft_torque_Nm", "boom_stroke_m"];
const MAX_SIGNALS = 12;

interface Props {
  session: Session;
  runId: string;
  store: LiveStore;
}

export function RunPage({ session, runId }: Props) {
  const api = session.api;
  const [run, setRun] = useState<RunDetail | null>(null);
  const [signals, setSignals] = useState<SignalsPublic | null>(null);
  const [chosen, setChosen] = useState<string[]>([]);
  const [trace, setTrace] = useState<TracePublic | null>(null);
  const [window_, setWindow] = useState<[number, number] | null>(null);
  const [filter, setFilter] = useState("");
  const [error, setError] = useState<unknown>(null);
  const [others, setOthers] = useState<RunPublic[]>([]);
  const [cursorT, setCursorT] = useState<number | null>(null);
  const cursor = useMemo(() => new TimeCursor(), [runId]);
  useEffect(() => cursor.listen((t) => t !== null && setCursorT(t)), [cursor]);

  // the record (polled until the run is final)
  useEffect(() => {
    let stop = false;
    let timer: ReturnType<typeof setTimeout> | undefined;
    const load = async () => {
      try {
        const r = await api.get("/api/runs/{run_id}", { path: { run_id: runId } });
        if (stop) return;
        setRun(r);
        setError(null);
        if (!isFinalStatus(r.status)) timer = setTimeout(load, 2000);
      } catch (e) {
        if (!stop) {
          setError(e);
          timer = setTimeout(load, 4000);
        }
      }
    };
    void load();
    api.get("/api/runs", { query: { limit: 50 } }).then((l) => !stop && setOthers(l.filter((x) => x.id !== runId))).catch(() => {});
    return () => {
      stop = true;
      if (timer) clearTimeout(timer);
    };
  }, [runId]);

  const final = run ? isFinalStatus(run.status) : false;
  // the signal list (once the trace exists)
  useEffect(() => {
    if (!run || signals) return;
    if (run.status === "created" || run.status === "starting") return;
    api
      .get("/api/runs/{run_id}/signals", { path: { run_id: runId } })
      .then((s) => {
        setSignals(s);
        const names = new Set(s.signals.map((x) => x.name));
        const defaults = (run.mode === "hils" ? DEFAULTS_HILS : DEFAULTS_SIM).filter((n) => names.has(n));
        setChosen(defaults.length ? defaults : s.signals.slice(1, 3).map((x) => x.name));
      })
      .catch(() => {});
  }, [run?.status, signals]);

  // the trace window (with the test's step_index, for the step bands)
  const hasSteps = (signals?.signals ?? []).some((x) => x.name === "step_index");
  const withSteps = hasSteps && !chosen.includes("step_index") ? [...chosen, "step_index"] : chosen;
  useEffect(() => {
    if (!chosen.length) return;
    let stop = false;
    api
      .get("/api/runs/{run_id}/trace", {
        path: { run_id: runId },
        query: { signals: withSteps.join(","), t0: window_?.[0] ?? null, t1: window_?.[1] ?? null, max_points: 1600 },
      })
      .then((t) => !stop && setTrace(t))
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [withSteps.join(","), window_?.[0], window_?.[1], final]);

  const units = useMemo(() => Object.fromEntries((signals?.signals ?? []).map((s) => [s.name, s.unit])), [signals]);
  const specs = useMemo(() => specsByUnit(chosen.map((n) => ({ name: n, unit: units[n] ?? "" })), "run"), [chosen.join(","), units]);
  const markers: Marker[] = useMemo(
    () =>
      (run?.events ?? [])
        .filter((e) => e.t_s != null && (e.kind === "note" || e.kind === "trip" || e.kind === "warning"))
        .map((e) => ({ t: e.t_s!, label: e.kind === "note" ? `note: ${e.text}` : e.text, kind: e.kind })),
    [run?.events],
  );
  const steps = useMemo(() => stepTableOf(run), [run?.id, run?.document]);
  const bands = useMemo(
    () => (trace?.signals.step_index ? stepBands(trace.time_s, trace.signals.step_index, steps) : []),
    [trace, steps],
  );
  const limits = (run?.document as { limits?: Record<string, unknown> } | undefined)?.limits ?? null;
  const limitsBySpec = useMemo(
    () => Object.fromEntries(specs.map((sp) => [sp.id, limitLinesFor(sp.series.map((x) => x.key), limits)])),
    [specs, limits],
  );
  const time = trace?.time_s ?? [];
  const finite = time.filter((v): v is number => v !== null);
  const xRange: [number, number] = window_ ?? [finite[0] ?? 0, finite.at(-1) ?? 1];

  if (!run) {
    return (
      <main class="page">
        <h1>Run {runId}</h1>
        {error ? <ErrorText error={error} /> : <p>Loading…</p>}
      </main>
    );
  }
  const toggle = (n: string) =>
    setChosen(chosen.includes(n) ? chosen.filter((x) => x !== n) : chosen.length >= MAX_SIGNALS ? chosen : [...chosen, n]);
  const list = (signals?.signals ?? []).filter((s) => s.name !== "time_s" && (!filter || s.name.includes(filter.toLowerCase())));
  const exportUrl = (format: "csv" | "parquet" | "mf4") => api.url("/api/runs/{run_id}/export", { path: { run_id: runId }, query: { format } });

  return (
    <main class="page run-page">
      <div class="page-head">
        <h1>
          Run <span data-testid="run-id">{run.id}</span>
        </h1>
        <span class={`badge status ${run.status}`} data-testid="run-status">
          {run.status}
        </span>
        <span>
          {run.mode} · campaign {run.campaign_name} · by {run.created_by ?? "–"} · <span data-testid="run-times">{runTimes(run)}</span>
        </span>
        <a href="/runs" onClick={onLinkClick}>
          All runs
        </a>
      </div>
      {run.live && run.live.progress != null && run.live.progress < 1 ? (
        <p class="info run-progress" data-testid="run-progress">
          <progress value={run.live.progress} max={1} />{" "}
          {(100 * run.live.progress).toFixed(0)} % of the planned {run.live.duration_s?.toFixed(1) ?? "?"} s
          {run.mode === "simulation" ? " computed (the trace comes at its end)" : " played"}
        </p>
      ) : null}
      {run.cause ? <p class="info">Cause: {run.cause}</p> : null}
      <TestResult api={api} run={run} />
      <ErrorText error={error} />
      <div class="run-actions">
        <span>Export the whole trace:</span>
        {(["csv", "parquet", "mf4"] as const).map((f) => (
          <a key={f} class="button small" href={exportUrl(f)} download data-testid={`export-${f}`}>
            {f.toUpperCase()}
          </a>
        ))}
        <a class="button small" href={`/compare?ids=${encodeURIComponent(run.id)}`} onClick={onLinkClick} data-testid="compare-link">
          Compare with…
        </a>
        <label class="inline">
          or straight with{" "}
          <select
            data-testid="compare-with"
            aria-label="Compare with a recent run"
            onChange={(e) => {
              const other = (e.target as HTMLSelectElement).value;
              if (other) navigate(`/compare?ids=${encodeURIComponent(run.id)},${encodeURIComponent(other)}`);
            }}
          >
            <option value="">a recent run…</option>
            {others.map((o) => (
              <option key={o.id} value={o.id}>
                {o.id} ({o.mode}, {o.status})
              </option>
            ))}
          </select>
        </label>
      </div>
      {!final ? <StopControl session={session} run={run} /> : null}
      <div class="run-body">
        <aside class="signal-picker" aria-label="Signals">
          <h2>Signals ({chosen.length}/{MAX_SIGNALS})</h2>
          <input type="search" placeholder="filter…" value={filter} onInput={(e) => setFilter((e.target as HTMLInputElement).value)} aria-label="Filter signals" />
          <ul>
            {list.map((s) => (
              <li key={s.name}>
                <label>
                  <input type="checkbox" checked={chosen.includes(s.name)} onChange={() => toggle(s.name)} /> {s.name}
                </label>
              </li>
            ))}
          </ul>
          {!signals ? <p class="hint">The trace appears when the run records.</p> : null}
        </aside>
        <section class="run-plots" aria-label="Recorded signals">
          <div class="toolbar">
            <button type="button" disabled={!window_} onClick={() => setWindow(null)} data-testid="whole-run">
              Whole run
            </button>
            <span>
              {trace
                ? `${trace.samples_in_window} samples${trace.decimated ? `, min/max of ${trace.bucket_samples} per point` : ""} · t ${xRange[0].toFixed(2)}–${xRange[1].toFixed(2)} s`
                : "…"}
            </span>
            <span class="cursor-readout">{cursorT !== null ? `cursor t = ${cursorT.toFixed(3)} s` : "drag to zoom"}</span>
          </div>
          {trace
            ? specs.map((spec) => (
                <StaticPlot
                  key={spec.id}
                  spec={spec}
                  data={alignedFor(spec, trace.time_s, trace.signals)}
                  xRange={xRange}
                  cursor={cursor}
                  markers={markers}
                  steps={bands}
                  limits={limitsBySpec[spec.id]}
                  onZoom={(a, b) => setWindow([a, b])}
                  height={170}
                />
              ))
            : null}
          {session.can("engineer") ? (
            <NoteBox
              api={api}
              runId={run.id}
              tS={final ? (cursorT ?? null) : null}
              where={noteWhere(
                { final, liveTimeS: run.live?.time_s, endTimeS: run.simulated_time_s },
                final ? cursorT : null,
              )}
              onAdded={(ev) => setRun({ ...run, events: [...run.events, ev] })}
            />
          ) : null}
        </section>
        <Replay3D api={api} runId={run.id} cursor={cursor} />
      </div>
      <MeasuredPanel api={api} runId={run.id} ready={final && signals !== null} />
      <RunRecord run={run} />
    </main>
  );
}
