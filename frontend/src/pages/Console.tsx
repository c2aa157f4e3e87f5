/**
 * The operator's console, and (readOnly) the viewers' monitor: campaign choice, start
 * permissives, Start/Stop, notes, the big readouts, the live plots on one time cursor, and the
 * 3D view beside. The info line under Start/Stop is derived from the live state of the run it
 * is about (starting phases with their seconds, running) and goes when that run has ended; a
 * simulation run started here is followed on the REST API until its end.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import type { ApiClient } from "../api/client";
import type { BenchPublic, CampaignPublic, HealthPublic } from "../api/types";
import { Readouts, WallClock } from "../components/Readouts";
import { StepProgress } from "../components/StepProgress";
import { ErrorText } from "../components/ErrorText";
import { NoteBox } from "../components/NoteBox";
import { Permissives, permissivesOf } from "../components/Permissives";
import type { LiveStore } from "../live/store";
import { useObservable } from "../observable";
import { TimeCursor, TimeViewSync } from "../plots/cursor";
import { LivePlots } from "../plots/LivePlots";
import type { Session } from "../session";
import { ViewerFrame } from "../components/ViewerFrame";
import { FINAL_STATUSES } from "../api/runStatus";

interface Props {
  session: Session;
  store: LiveStore;
  readOnly: boolean;
}

const WINDOW_S = 20;

export function ConsolePage({ session, store, readOnly }: Props) {
  useObservable(store);
  const api = session.api;
  const cursor = useMemo(() => new TimeCursor(), []);
  const view = useMemo(() => new TimeViewSync(WINDOW_S), []);
  const [live, setLive] = useState(true);
  const [cursorT, setCursorT] = useState<number | null>(null);
  const [campaigns, setCampaigns] = useState<CampaignPublic[]>([]);
  const [benches, setBenches] = useState<BenchPublic[]>([]);
  const [health, setHealth] = useState<HealthPublic | null>(null);
  const [chosen, setChosen] = useState<number | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [info, setInfo] = useState(""); // the answer to the last Stop, while its run lasts
  const [busy, setBusy] = useState(false);
  const [started, setStarted] = useState<{ id: string; mode: string } | null>(null);
  const canOperate = !readOnly && session.can("operator");
  const canEngineer = !readOnly && session.can("engineer");

  useEffect(() => view.listen((v) => setLive(v.mode === "live")), [view]);
  useEffect(() => cursor.listen((t) => setCursorT(t)), [cursor]);

  useEffect(() => {
    if (readOnly) return;
    let stop = false;
    void (async () => {
      try {
        const [c, b] = await Promise.all([api.get("/api/campaigns"), api.get("/api/benches")]);
        if (stop) return;
        setCampaigns(c);
        setBenches(b);
        const pick = c.find((x) => x.mode === "hils") ?? c[0];
        setChosen((cur) => cur ?? pick?.id ?? null);
      } catch (e) {
        if (!stop) setError(e);
      }
    })();
    return () => {
      stop = true;
    };
  }, [api, readOnly]);

  useEffect(() => {
    let stop = false;
    const poll = async () => {
      try {
        const h = await api.get("/api/health");
        if (!stop) setHealth(h);
      } catch {
        if (!stop) setHealth(null);
      }
    };
    void poll();
    const id = setInterval(poll, 5000);
    return () => {
      stop = true;
      clearInterval(id);
    };
  }, [api]);

  // space toggles live/paused (not while typing)
  useEffect(() => {
    const onKey = (ev: KeyboardEvent) => {
      const t = ev.target as HTMLElement | null;
      if (ev.key !== " " || (t && /^(INPUT|TEXTAREA|SELECT|BUTTON)$/.test(t.tagName))) return;
      ev.preventDefault();
      view.toggle(store.newestT() ?? 0);
    };
    window.addEventListener("keydown", onKey);
    return () => window.removeEventListener("keydown", onKey);
  }, [view, store]);

  const campaign = campaigns.find((c) => c.id === chosen) ?? null;
  const bench = benches.find((b) => b.name === (campaign?.document as { bench?: { name?: string } })?.bench?.name) ?? benches[0] ?? null;
  const checks = permissivesOf({ campaign, bench, health, store });
  const allGreen = checks.every((c) => c.ok);
  const needsOperator = campaign?.mode === "hils";
  const mayStart = needsOperator ? canOperate : canEngineer;
  const status = store.status();
  const hilsBusy = store.active || status.starting !== null;
  const sim = useSimulationStatus(api, started?.mode === "simulation" ? started.id : null);
  const simActive = sim !== null && !sim.final;
  const activeId = store.run?.run_id ?? status.starting?.runId ?? (simActive ? started!.id : null);
  const infoText = started ? infoFor(started, store, status, sim) : null;
  useEffect(() => {
    if (started && infoText === null) setInfo(""); // its run ended: no leftovers
  }, [started, infoText]);

  const start = async () => {
    if (!campaign) return;
    setBusy(true);
    setError(null);
    setInfo("");
    try {
      const run = await api.post("/api/campaigns/{campaign_id}/runs", { path: { campaign_id: campaign.id } });
      setStarted({ id: run.id, mode: run.mode });
      view.backToLive();
    } catch (e) {
      setError(e);
    } finally {
      setBusy(false);
    }
  };

  const stop = async () => {
    const id = activeId ?? started?.id;
    if (!id) return;
    setBusy(true);
    setError(null);
    try {
      const r = await api.post("/api/runs/{run_id}/stop", { path: { run_id: id } });
      setInfo(`${r.message} (run ${r.run_id}): torque ramps to zero, then the drives are disabled.`);
    } catch (e) {
      setError(e);
    } finally {
      setBusy(false);
    }
  };

  return (
    <div class={`console ${readOnly ? "monitor" : ""}`}>
      <aside class="controls" aria-label={readOnly ? "Run information" : "Run controls"}>
        {readOnly ? (
          <MonitorInfo store={store} />
        ) : (
          <>
            <label class="field">
              <span>Campaign</span>
              <select
                value={chosen ?? ""}
                onChange={(e) => setChosen(Number((e.target as HTMLSelectElement).value) || null)}
                data-testid="campaign-select"
              >
                {campaigns.map((c) => (
                  <option value={c.id} key={c.id}>
                    {c.name} ({c.mode})
                  </option>
                ))}
              </select>
            </label>
            <Permissives checks={checks} />
            <div class="buttons">
              {mayStart ? (
                <button
                  type="button"
                  class="primary"
                  disabled={busy || !campaign || !allGreen || (needsOperator && hilsBusy)}
                  onClick={start}
                  data-testid="start"
                  title={allGreen ? "Start a run of this campaign" : "Start needs every permissive green"}
                >
                  Start
                </button>
              ) : (
                <p class="hint" data-testid="start-hidden">
                  {needsOperator ? "Starting a HILS run needs the operator role." : "Starting runs needs the engineer role."}
                </p>
              )}
              {canEngineer ? (
                <button
                  type="button"
                  disabled={busy || !activeId}
                  onClick={stop}
                  data-testid="stop"
                  title="Controlled stop: torque ramps to zero, then the drives are disabled"
                >
                  Stop
                </button>
              ) : null}
            </div>
            {started && (infoText || info) ? (
              <p class="info" role="status" data-testid="console-info">
                {info || infoText}
                {started ? (
                  <>
                    {" "}
                    <a href={`/runs/${encodeURIComponent(started.id)}`}>Open run {started.id}</a>
                  </>
                ) : null}
              </p>
            ) : null}
            <ErrorText error={error} />
            {canEngineer && store.run ? <NoteBox api={api} runId={store.run.run_id} onAdded={(ev) => store.addNote(ev)} /> : null}
          </>
        )}
      </aside>
      <main class="plots-area" aria-label="Live plots">
        <Readouts store={store} />
        <StepProgress store={store} />
        <div class="toolbar">
          <button
            type="button"
            onClick={() => (live ? view.pause(store.newestT() ?? 0) : view.backToLive())}
            data-testid="live-toggle"
            aria-pressed={!live}
          >
            {live ? "Pause" : "Back to live"}
          </button>
          <span class={`mode ${live ? "ok" : "warn"}`} data-testid="view-mode">
            {live ? `LIVE · last ${WINDOW_S} s` : "PAUSED (zoomed or paused: live data keeps recording)"}
          </span>
          <span class="cursor-readout" aria-live="off" title="drag on a plot to zoom · space bar: pause / back to live">
            {cursorT !== null ? `cursor t = ${cursorT.toFixed(3)} s` : "drag: zoom · space: pause/live"}
          </span>
          <span class="legend-key" title="every plot: a target or command is orange and dashed, a measured value blue and solid">
            <span class="swatch target" aria-hidden="true" />
            target
            <span class="swatch" aria-hidden="true" />
            measured
          </span>
          <WallClock />
        </div>
        {!store.run && !store.newestT() && !status.starting ? (
          <p class="empty" data-testid="no-live-run">
            No HILS run is live. {readOnly ? "The plots fill when an operator starts one." : "Choose a campaign and press Start."}
          </p>
        ) : null}
        <LivePlots store={store} cursor={cursor} view={view} />
      </main>
      <ViewerFrame />
    </div>
  );
}

interface SimStatus {
  status: string;
  final: boolean;
  elapsedS: number | null;
  progress: number | null; // fraction of the planned plant time computed (the server's)
}

const SIM_FINAL = FINAL_STATUSES;

/** A simulation run's status from the REST API, every 2 s until it is final (null: none). */
function useSimulationStatus(api: ApiClient, runId: string | null): SimStatus | null {
  const [st, setSt] = useState<SimStatus | null>(null);
  useEffect(() => {
    setSt(null);
    if (!runId) return;
    let stop = false;
    let timer: ReturnType<typeof setTimeout> | null = null;
    const t0 = Date.now();
    const poll = async () => {
      try {
        const r = await api.get("/api/runs/{run_id}", { path: { run_id: runId } });
        if (stop) return;
        const final = SIM_FINAL.has(r.status);
        setSt({ status: r.status, final, elapsedS: (Date.now() - t0) / 1000, progress: r.live?.progress ?? null });
        if (final) return;
      } catch {
        if (stop) return;
      }
      timer = setTimeout(poll, 2000);
    };
    void poll();
    return () => {
      stop = true;
      if (timer) clearTimeout(timer);
    };
  }, [api, runId]);
  return st;
}

/** The info line about the run started from this console, or null when it has ended. */
function infoFor(
  started: { id: string; mode: string },
  store: LiveStore,
  status: ReturnType<LiveStore["status"]>,
  sim: SimStatus | null,
): string | null {
  if (started.mode === "simulation") {
    if (!sim) return `Simulation run ${started.id} started.`;
    if (sim.final) return `Simulation run ${started.id} ${sim.status}: its trace is on the run page.`;
    const done = sim.progress === null ? "" : `${(100 * sim.progress).toFixed(0)} % computed, `;
    return `Simulation run ${started.id} ${sim.status} (${done}${(sim.elapsedS ?? 0).toFixed(0)} s; the trace comes at its end).`;
  }
  if (status.starting?.runId === started.id) return `HILS run ${started.id} ${status.starting.text}.`;
  if (store.run?.run_id === started.id) return `HILS run ${started.id} is ${status.run.text}.`;
  const s = store.state;
  if (s.run_id === started.id) return null; // the live state says it ended
  return `HILS run ${started.id} starting…`; // accepted; the live state follows within a second
}

function MonitorInfo({ store }: { store: LiveStore }) {
  const [, tick] = useState(0);
  useEffect(() => {
    const id = setInterval(() => tick((n) => n + 1), 500);
    return () => clearInterval(id);
  }, []);
  const st = store.status();
  const age = st.streaming ? store.dataAgeS() : null;
  const lag = store.lagS();
  return (
    <div class="monitor-info" data-testid="monitor-info">
      <h2>Monitor</h2>
      <p>View only: runs are controlled from the operator's console.</p>
      <dl>
        <dt>Live run</dt>
        <dd>{store.run ? `${store.run.run_id} (${store.run.mode})` : store.lastRunId ? `none (last: ${store.lastRunId})` : "none"}</dd>
        <dt>Age of data</dt>
        <dd data-testid="data-age" class={st.link.level}>
          {age === null ? (st.starting ? st.starting.text : "no live data") : `${age.toFixed(1)} s`}
        </dd>
        <dt>Display behind</dt>
        <dd data-testid="display-lag">{`${lag.toFixed(1)} s`}</dd>
        <dt>Server delay</dt>
        <dd>{store.serverLagS === null ? "–" : `${(store.serverLagS * 1000).toFixed(0)} ms`}</dd>
        <dt>Gaps</dt>
        <dd data-testid="gaps">{store.gapsSeen ? `${store.gapsSeen} (shaded on the plots)` : "none"}</dd>
        <dt>Notes</dt>
        <dd>{store.notes.length}</dd>
      </dl>
      {store.run && store.notes.length ? (
        <ul class="notes">
          {store.notes.map((n) => (
            <li key={`${n.t_s}-${n.text}`}>
              t = {n.t_s.toFixed(1)} s: {n.text}
            </li>
          ))}
        </ul>
      ) : null}
    </div>
  );
}

