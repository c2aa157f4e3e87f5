/** Runs: the list with filters; tick two or more to compare them. */
import { useEffect, useState } from "preact/hooks";
import type { CampaignPublic, RunPublic } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { onLinkClick } from "../router";
import { seconds } from "../runTimes";
import type { Session } from "../session";
import { RUN_STATUSES, type RunStatus } from "../api/runStatus";
import { CompareButton } from "../components/CompareButton";
import { VerdictBadge } from "../results/TestResult";

const STATUSES = RUN_STATUSES;
type Status = RunStatus;

interface Filters {
  campaign_id: string;
  status: string;
  mode: string;
  since: string; // yyyy-mm-dd
  until: string;
}

function iso(day: string, endOfDay: boolean): string | undefined {
  if (!day) return undefined;
  const d = new Date(`${day}T00:00:00`);
  if (Number.isNaN(d.getTime())) return undefined;
  if (endOfDay) d.setDate(d.getDate() + 1);
  return d.toISOString();
}

export function RunsPage({ session }: { session: Session }) {
  const api = session.api;
  const params = new URLSearchParams(window.location.search);
  const [filters, setFilters] = useState<Filters>({
    campaign_id: params.get("campaign_id") ?? "",
    status: params.get("status") ?? "",
    mode: params.get("mode") ?? "",
    since: params.get("since") ?? "",
    until: params.get("until") ?? "",
  });
  const [rows, setRows] = useState<RunPublic[] | null>(null);
  const [campaigns, setCampaigns] = useState<CampaignPublic[]>([]);
  const [picked, setPicked] = useState<string[]>([]);
  const [error, setError] = useState<unknown>(null);

  useEffect(() => {
    api.get("/api/campaigns").then(setCampaigns).catch(() => {});
  }, []);

  useEffect(() => {
    let stop = false;
    const load = async () => {
      try {
        const list = await api.get("/api/runs", {
          query: {
            campaign_id: filters.campaign_id ? Number(filters.campaign_id) : null,
            status: (filters.status || null) as Status | null,
            mode: (filters.mode || null) as "hils" | "simulation" | null,
            since: iso(filters.since, false) ?? null,
            until: iso(filters.until, true) ?? null,
            limit: 200,
          },
        });
        if (!stop) {
          setRows(list);
          setError(null);
        }
      } catch (e) {
        if (!stop) setError(e);
      }
    };
    void load();
    const id = setInterval(load, 4000);
    return () => {
      stop = true;
      clearInterval(id);
    };
  }, [filters]);

  const set = (k: keyof Filters, v: string) => {
    const next = { ...filters, [k]: v };
    setFilters(next);
    const q = new URLSearchParams(Object.entries(next).filter(([, x]) => x) as [string, string][]).toString();
    window.history.replaceState(null, "", `/runs${q ? `?${q}` : ""}`);
  };
  const toggle = (id: string) => setPicked(picked.includes(id) ? picked.filter((x) => x !== id) : [...picked, id]);

  return (
    <main class="page" aria-labelledby="runs-title">
      <div class="page-head">
        <h1 id="runs-title">Runs</h1>
        <CompareButton picked={picked} testId="compare-selected" />
      </div>
      <form class="filters" onSubmit={(e) => e.preventDefault()} aria-label="Filters">
        <label class="field">
          <span>Campaign</span>
          <select value={filters.campaign_id} onChange={(e) => set("campaign_id", (e.target as HTMLSelectElement).value)}>
            <option value="">any</option>
            {campaigns.map((c) => (
              <option key={c.id} value={c.id}>
                {c.name}
              </option>
            ))}
          </select>
        </label>
        <label class="field">
          <span>Status</span>
          <select value={filters.status} onChange={(e) => set("status", (e.target as HTMLSelectElement).value)}>
            <option value="">any</option>
            {STATUSES.map((s) => (
              <option key={s}>{s}</option>
            ))}
          </select>
        </label>
        <label class="field">
          <span>Mode</span>
          <select value={filters.mode} onChange={(e) => set("mode", (e.target as HTMLSelectElement).value)} data-testid="filter-mode">
            <option value="">any</option>
            <option>hils</option>
            <option>simulation</option>
          </select>
        </label>
        <label class="field">
          <span>Since</span>
          <input type="date" value={filters.since} onChange={(e) => set("since", (e.target as HTMLInputElement).value)} />
        </label>
        <label class="field">
          <span>Until</span>
          <input type="date" value={filters.until} onChange={(e) => set("until", (e.target as HTMLInputElement).value)} />
        </label>
      </form>
      <ErrorText error={error} />
      {rows === null ? (
        <p>Loading…</p>
      ) : rows.length === 0 ? (
        <p>No runs match.</p>
      ) : (
        <table class="list" data-testid="run-list">
          <thead>
            <tr>
              <th scope="col">
                <span class="sr-only">Compare</span>
              </th>
              <th scope="col">Run</th>
              <th scope="col">Campaign</th>
              <th scope="col">Mode</th>
              <th scope="col">Status</th>
              <th scope="col" title="a test run's verdict once judged">Verdict</th>
              <th scope="col">By</th>
              <th scope="col">Started</th>
              <th scope="col" title="plant time the run reached" data-testid="col-simulated">
                Simulated [s]
              </th>
              <th scope="col" title="wall-clock time from the run's start to its end" data-testid="col-wall">
                Wall [s]
              </th>
              <th scope="col">Missed periods</th>
            </tr>
          </thead>
          <tbody>
            {rows.map((r) => (
              <tr key={r.id} data-run={r.id} data-mode={r.mode} data-status={r.status}>
                <td>
                  <input
                    type="checkbox"
                    checked={picked.includes(r.id)}
                    onChange={() => toggle(r.id)}
                    aria-label={`Compare run ${r.id}`}
                  />
                </td>
                <td>
                  <a href={`/runs/${encodeURIComponent(r.id)}`} onClick={onLinkClick}>
                    {r.id}
                  </a>
                </td>
                <td>{r.campaign_name}</td>
                <td>{r.mode}</td>
                <td class={`status ${r.status}`}>
                  {r.status}
                  {r.cause ? <div class="sub">{r.cause}</div> : null}
                </td>
                <td data-testid="run-verdict-cell">
                  {r.verdict || r.live?.judging ? <VerdictBadge verdict={r.verdict} judging={r.live?.judging === true} small /> : "–"}
                </td>
                <td>{r.created_by ?? "–"}</td>
                <td>{r.started_at ? new Date(r.started_at).toLocaleString() : "–"}</td>
                <td class="num" data-testid="simulated-time">{seconds(r.simulated_time_s)}</td>
                <td class="num" data-testid="wall-time">{seconds(r.wall_time_s)}</td>
                <td>{String((r.statistics as { missed_periods?: number } | null)?.missed_periods ?? "–")}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </main>
  );
}
