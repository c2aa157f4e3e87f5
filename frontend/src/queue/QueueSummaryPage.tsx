/**
 * The morning summary of the bench queue (GET /api/queue/summary?since=...): every run the
 * queue made since a time (default: 24 h ago), with its campaign, mode, status, cause, verdict,
 * who acknowledged its trip and its times, and the runs counted per verdict and per status.
 */
import { useEffect, useState } from "preact/hooks";
import type { QueueSummary } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import type { LiveStore } from "../live/store";
import { useObservable } from "../observable";
import { onLinkClick } from "../router";
import { seconds } from "../runTimes";
import type { Session } from "../session";
import { VerdictBadge } from "../results/TestResult";
import { verdictCounts } from "../results/verdict";
import { QueueTabs } from "./QueuePage";
import { liveQueueKey } from "./queueKey";
import "../results/results.css";

/** A datetime-local value (local time, minutes) of a Date. */
export function localInput(d: Date): string {
  const p = (n: number) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${p(d.getMonth() + 1)}-${p(d.getDate())}T${p(d.getHours())}:${p(d.getMinutes())}`;
}

function when(iso: string | null | undefined): string {
  return iso ? new Date(iso).toLocaleString() : "–";
}

function duration(a: string | null | undefined, b: string | null | undefined): string {
  if (!a || !b) return "–";
  return seconds((new Date(b).getTime() - new Date(a).getTime()) / 1000);
}

export function QueueSummaryPage({ session, store }: { session: Session; store: LiveStore }) {
  useObservable(store);
  const api = session.api;
  const [since, setSince] = useState(() => localInput(new Date(Date.now() - 24 * 3600 * 1000)));
  const [summary, setSummary] = useState<QueueSummary | null>(null);
  const [error, setError] = useState<unknown>(null);
  const key = liveQueueKey(store);

  useEffect(() => {
    const d = new Date(since);
    if (Number.isNaN(d.getTime())) return;
    let stop = false;
    api
      .get("/api/queue/summary", { query: { since: d.toISOString() } })
      .then((s) => {
        if (stop) return;
        setSummary(s);
        setError(null);
      })
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [since, key]);

  return (
    <main class="page" aria-labelledby="summary-title">
      <div class="page-head">
        <h1 id="summary-title">Morning summary</h1>
        <QueueTabs here="summary" />
        <label class="inline">
          runs of the queue since{" "}
          <input type="datetime-local" value={since} onChange={(e) => setSince((e.target as HTMLInputElement).value)} data-testid="summary-since" />
        </label>
      </div>
      <ErrorText error={error} />
      {summary ? (
        <>
          <div class="counts-row" data-testid="summary-counts">
            <span>
              {summary.runs.length} run{summary.runs.length === 1 ? "" : "s"} from {when(summary.since)} to {when(summary.until)}:
            </span>
            {verdictCounts(summary.verdicts).map(([k, n]) => (
              <span key={k} class="count-chip" data-verdict={k}>
                <VerdictBadge verdict={k === "none" ? null : k} small /> <b>{n}</b>
              </span>
            ))}
            <span class="sub">
              {Object.entries(summary.statuses)
                .map(([k, n]) => `${n} ${k}`)
                .join(" · ")}
            </span>
          </div>
          {summary.runs.length === 0 ? (
            <p class="empty" data-testid="summary-empty">
              The queue made no runs in this time.
            </p>
          ) : (
            <table class="list" data-testid="summary-runs">
              <thead>
                <tr>
                  <th scope="col">Run</th>
                  <th scope="col">Campaign</th>
                  <th scope="col">Item · repetition</th>
                  <th scope="col">Mode</th>
                  <th scope="col">Status</th>
                  <th scope="col">Cause</th>
                  <th scope="col">Verdict</th>
                  <th scope="col">Trip acknowledged by</th>
                  <th scope="col">Started</th>
                  <th scope="col" class="num">Wall [s]</th>
                </tr>
              </thead>
              <tbody>
                {summary.runs.map((r) => (
                  <tr key={r.run_id} data-run={r.run_id}>
                    <td class="nowrap">
                      <a href={`/runs/${encodeURIComponent(r.run_id)}`} onClick={onLinkClick}>
                        {r.run_id}
                      </a>
                    </td>
                    <td class="nowrap">{r.campaign_name}</td>
                    <td>
                      {r.item_id} · {r.repetition}
                    </td>
                    <td>{r.mode}</td>
                    <td class={`status ${r.status}`}>{r.status}</td>
                    <td>{r.cause || "–"}</td>
                    <td>
                      <VerdictBadge verdict={r.verdict} small />
                    </td>
                    <td>{r.acknowledged_by ?? "–"}</td>
                    <td class="nowrap">{when(r.started_at)}</td>
                    <td class="num">{duration(r.started_at, r.ended_at)}</td>
                  </tr>
                ))}
              </tbody>
            </table>
          )}
        </>
      ) : error ? null : (
        <p>Loading…</p>
      )}
    </main>
  );
}
